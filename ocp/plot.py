"""The figures, by short name: ``ocp.plot.trajectory(traj, "traj.png")``.

Each function builds a matplotlib Figure (no pyplot state, no display needed), returns
it, and writes a PNG when ``path`` is given. The implementations live in
:mod:`ocp.plotting`; this is their public face.

* :func:`trajectory` -- q, q̇, q̈ and τ against time, with their limits.
* :func:`terms` -- the torque breakdown of a feedforward table (inertia, Coriolis,
  gravity, friction, armature) per joint.
* :func:`arm` -- the arm's motion, a strobe of its poses.
* :func:`sweep` -- a sweep's cost (or another column) against the swept fields.
"""

from __future__ import annotations

from ocp.plotting import plot_arm as arm
from ocp.plotting import plot_sweep as sweep
from ocp.plotting import plot_torque_terms as terms
from ocp.plotting import plot_trajectory as trajectory
from ocp.plotting import png_bytes, save_figure

__all__ = ["arm", "png_bytes", "save_figure", "sweep", "terms", "trajectory"]
