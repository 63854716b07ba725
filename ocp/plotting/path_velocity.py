"""The path velocity of a retimed trajectory against its limit curves:
:func:`plot_path_velocity`."""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from models.errors import InputError
from ocp.plotting.figures import _check_traj, _new_figure, save_figure
from ocp.trajectory import Trajectory

__all__ = ["plot_path_velocity"]


def plot_path_velocity(
    retimed: Trajectory,
    path: str | os.PathLike | None = None,
    *,
    others: Mapping[str, float] | None = None,
    title: str | None = None,
) -> Figure:
    """ṡ(s) of a trajectory made by :func:`ocp.retime`, with the largest path speed that
    the velocity limits allow and that the acceleration and torque limits allow
    (``meta["limit_curves"]``), on a log scale.

    Parameters
    ----------
    retimed : the retimed Trajectory (extra ``s`` and ``sd``, meta ``limit_curves``).
    path : write the figure there as PNG.
    others : constant path speeds to draw for comparison, by label (e.g. a uniform stretch
        by k of the input timing is ṡ = 1/k, the input itself ṡ = 1).
    title : the figure's title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    retimed = _check_traj("plot_path_velocity", retimed)
    curves = retimed.meta.get("limit_curves")
    if not isinstance(curves, dict) or "s" not in retimed.extra or "sd" not in retimed.extra:
        raise InputError.broken(
            "plot_path_velocity: retimed",
            retimed,
            "must be made by ocp.retime (extra 's', 'sd', meta 'limit_curves')",
            got="a trajectory without them",
        )
    fig = _new_figure(7.0, 4.0)
    ax = fig.add_subplot(1, 1, 1)
    s = np.asarray(curves["s"])
    ax.plot(s, curves["velocity"], "--", color="tab:red", label="velocity limits")
    ax.plot(s, curves["dynamics"], "--", color="tab:purple", label="acceleration and torque limits")
    ax.plot(retimed.extra["s"], retimed.extra["sd"], color="tab:blue", lw=2, label="retimed ṡ(s)")
    for k, (label, value) in enumerate((others or {}).items()):
        ax.axhline(value, color=f"C{k + 2}", lw=1.2, label=label)
    top = max(float(np.max(retimed.extra["sd"])), *(others or {1.0: 1.0}).values())
    ax.set_ylim(top * 1e-3, top * 5)
    ax.set_yscale("log")
    ax.set_xlabel("path parameter s [s of the input's timing]")
    ax.set_ylabel("path speed ṡ [1]")
    ax.set_title(title or f"retimed in {retimed.meta.get('duration', retimed.duration):.4g} s")
    ax.legend(loc="lower center", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    if path is not None:
        save_figure(fig, path)
    return fig
