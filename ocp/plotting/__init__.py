"""Figures of trajectories, torque breakdowns, arm motions and sweeps (matplotlib, PNG).

Figures are built with :class:`matplotlib.figure.Figure` and the Agg canvas, so nothing
here touches pyplot's global state or needs a display. Every function returns the Figure
and writes a PNG when ``path`` is given.

* :mod:`ocp.plotting.figures` -- figure creation, PNG bytes and saving, styles, layout.
* :mod:`ocp.plotting.trajectories` -- :func:`plot_trajectory`, :func:`plot_torque_terms`.
* :mod:`ocp.plotting.arm` -- :func:`plot_arm`.
* :mod:`ocp.plotting.labels` -- units and texts of spec fields (:func:`parameter_label`,
  :func:`case_title`).
* :mod:`ocp.plotting.sweeps` -- :func:`plot_sweep`.
* :mod:`ocp.plotting.path_velocity` -- :func:`plot_path_velocity` (a retimed ṡ(s)).
"""

from __future__ import annotations

from models.units import display_unit
from ocp.plotting.arm import plot_arm
from ocp.plotting.figures import _new_figure as _new_figure  # ocp.experiments warms up with it
from ocp.plotting.figures import png_bytes, save_figure
from ocp.plotting.labels import case_title, format_value, parameter_label, parameter_unit
from ocp.plotting.path_velocity import plot_path_velocity
from ocp.plotting.sweeps import FAILED_LABEL, MAX_LINES, plot_sweep
from ocp.plotting.trajectories import (
    BEYOND_LABEL,
    LIMIT_LABEL,
    TERMS,
    plot_torque_terms,
    plot_trajectory,
)

__all__ = [
    "BEYOND_LABEL",
    "FAILED_LABEL",
    "LIMIT_LABEL",
    "MAX_LINES",
    "TERMS",
    "case_title",
    "display_unit",
    "format_value",
    "parameter_label",
    "parameter_unit",
    "plot_arm",
    "plot_path_velocity",
    "plot_sweep",
    "plot_torque_terms",
    "plot_trajectory",
    "png_bytes",
    "save_figure",
]
