"""Feedforward torque tables: τ_ff = ID(q_r, q̇_r, q̈_r) along a reference, with the per-term
breakdown, limit checks, the time stretch that fits them, exports and a closed-loop check.

This module gathers the public names of :mod:`ocp.tables`, which live in

* :mod:`ocp.tables.terms`: the batched evaluation of τ and its terms (:data:`TERMS`,
  :func:`terms_function`, :func:`evaluate_terms`);
* :mod:`ocp.tables.table`: :func:`feedforward` and :class:`TorqueTable` (peaks, margins,
  checks, exports);
* :mod:`ocp.tables.verdicts`: :class:`JointVerdict` and :class:`LimitCheck`;
* :mod:`ocp.tables.stretch`: :class:`TimeStretch` and the time stretch of a table
  (:meth:`TorqueTable.fit_to_limits`);
* :mod:`ocp.tables.tracking`: :func:`track` and :class:`Tracking`.
"""

from __future__ import annotations

from ocp.tables.stretch import TimeStretch
from ocp.tables.table import TorqueTable, feedforward
from ocp.tables.terms import TERMS, UNITS, evaluate_terms, terms_function
from ocp.tables.tracking import CONTROLLERS, Tracking, track
from ocp.tables.verdicts import JointVerdict, LimitCheck

__all__ = [
    "CONTROLLERS",
    "TERMS",
    "UNITS",
    "JointVerdict",
    "LimitCheck",
    "TimeStretch",
    "TorqueTable",
    "Tracking",
    "evaluate_terms",
    "feedforward",
    "terms_function",
    "track",
]
