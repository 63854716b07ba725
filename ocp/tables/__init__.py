"""Feedforward torque tables: :func:`feedforward` makes a :class:`TorqueTable` (τ with its
per-term breakdown, peaks, checks, time stretch and exports); :func:`track` replays one."""

from ocp.tables.torque_table import TERMS, TimeStretch, TorqueTable, feedforward, track

__all__ = ["TERMS", "TimeStretch", "TorqueTable", "feedforward", "track"]
