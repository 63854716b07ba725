"""Figures of trajectories and torque breakdowns: :func:`plot_trajectory` (with the joints'
limits as dashed lines) and :func:`plot_torque_terms`."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from models.description import Limits
from models.errors import InputError
from models.units import display_unit, joint_unit
from models.validation import joint_vector
from ocp.plotting.figures import (
    _check_text,
    _check_traj,
    _layout,
    _new_figure,
    _style,
    _titles,
    _x_axis_below,
    save_figure,
)
from ocp.trajectory import FIELDS, Trajectory

if TYPE_CHECKING:
    from models.description import Robot

TERMS = ("tau_inertial", "tau_coriolis", "tau_gravity", "tau_friction", "tau_armature")
_TERM_LABEL = {
    "tau_inertial": "inertial M q̈",
    "tau_coriolis": "Coriolis/centrifugal C q̇",
    "tau_gravity": "gravity g(q)",
    "tau_friction": "friction",
    "tau_armature": "armature I_a q̈",
}
#: Legend text of the limit lines: ±1 in the utilisation panels, each joint's own limit.
LIMIT_LABEL = "limit: ±1 = each joint's own (right panels)"


# ---------------------------------------------------------------------------- limits
def _limits_from(robot, limits: Limits | Mapping | None, n: int, names: Sequence[str]) -> dict:
    """Per-field (lower, upper) arrays (n,): the robot's limits, overridden by ``limits``.

    ``limits`` is a :class:`models.Limits` (e.g. ``solution.problem.limits``), or a dict:
    ``limits`` keys are trajectory fields (``"q"``, ``"qd"``, ``"tau"``, ...) mapped to
    (lower, upper) -- each side an (n,) array, a scalar, or None to keep the robot's -- or
    the keys of :class:`ocp.Problem` limits: ``q_lower``, ``q_upper``, ``velocity`` and
    ``effort`` (symmetric), scalar or (n,). Missing keys keep the robot's limits.
    """
    out: dict = {}
    if robot is not None:
        out = {
            "q": (robot.limits.q_lower, robot.limits.q_upper),
            "qd": (-robot.limits.velocity, robot.limits.velocity),
            "tau": (-robot.limits.effort, robot.limits.effort),
        }
    if isinstance(limits, Limits):
        limits = {k: getattr(limits, k) for k in ("q_lower", "q_upper", "velocity", "effort")}
    if not limits:
        return out
    if not isinstance(limits, Mapping):
        raise InputError.broken(
            "plot_trajectory: limits", limits, "must be a dict", got=type(limits).__name__
        )
    inf = np.full(n, np.inf)

    def vec(key, v):
        return joint_vector(f"plot_trajectory: limits['{key}']", v, n, names=names, allow_inf=True)

    def side(f, k):
        return out[f][k] if f in out else (-inf if k == 0 else inf)

    problem = {
        "q_lower": ("q", 0),
        "q_upper": ("q", 1),
        "velocity": ("qd", 2),
        "effort": ("tau", 2),
    }
    for key, v in limits.items():
        if key in problem:
            f, k = problem[key]
            a = vec(key, v)
            if k == 2:
                out[f] = (-np.abs(a), np.abs(a))
            else:
                pair = [side(f, 0), side(f, 1)]
                pair[k] = a
                out[f] = tuple(pair)
        elif key in FIELDS:
            try:
                lo, up = v
            except (TypeError, ValueError):
                raise InputError.broken(
                    f"plot_trajectory: limits['{key}']", v, "must be a pair (lower, upper)"
                ) from None
            out[key] = (
                side(key, 0) if lo is None else vec(f"{key}'][0", lo),
                side(key, 1) if up is None else vec(f"{key}'][1", up),
            )
        else:
            known = [*FIELDS, *problem]
            raise InputError(
                f"plot_trajectory: unknown limits key '{key}' (known: {known})",
                field="plot_trajectory: limits",
                value=key,
                rule=f"keys must be one of {known}",
            )
    return out


def _utilisation(f: str, x: np.ndarray, lo: np.ndarray, up: np.ndarray):
    """(u, limited): ``x`` (N, n) as a fraction of each joint's own limits, ±1 at them,
    and which joints (n,) have both. Position: 2(q − mid)/(upper − lower), −1 at the lower
    limit and +1 at the upper; a rate or an effort: x / upper when x ≥ 0, x / |lower| else."""
    lo, up = np.asarray(lo, dtype=float), np.asarray(up, dtype=float)
    limited = np.isfinite(lo) & np.isfinite(up) & (up > lo)
    if f != "q":
        limited &= (up > 0) & (lo < 0)
    u = np.full(x.shape, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        if f == "q":
            mid, half = (up + lo) / 2, (up - lo) / 2
            u[:, limited] = ((x - mid) / half)[:, limited]
        else:
            ratio = np.where(x >= 0, x / up, x / -lo)
            u[:, limited] = ratio[:, limited]
    return u, limited


_USE_LABEL = {
    "q": "position in range",
    "qd": "velocity / limit",
    "qdd": "acceleration / limit",
    "tau": "effort / limit",
}

#: Legend texts of the limit (±1 in the utilisation panels) and of samples beyond it.
BEYOND_LABEL = "beyond its limit"


def _draw_utilisation(ax, t, f: str, x, lo, up, styles, names) -> bool:
    """Each limited joint's ``x`` as a fraction of its own limits (±1, dashed, the same for
    every joint: no line can be read as another joint's limit), the region beyond shaded
    and the samples beyond marked. True when a sample is beyond its limit."""
    u, limited = _utilisation(f, x, lo, up)
    beyond = False
    for j in np.flatnonzero(limited):
        color, ls = styles[j]
        ax.plot(t, u[:, j], color=color, ls=ls, lw=1.3)
        over = np.abs(u[:, j]) > 1.0
        if over.any():
            beyond = True
            ax.plot(t[over], u[over, j], ls="none", marker="x", ms=4, color="crimson")
    top = max(1.15, 1.05 * float(np.nanmax(np.abs(u)))) if limited.any() else 1.15
    for sign in (1.0, -1.0):
        ax.axhline(sign, color="k", ls=(0, (3, 3)), lw=1.1)
        ax.axhspan(sign, sign * top * 1.5, color="crimson", alpha=0.08, lw=0)
    ax.set_ylim(-top, top)
    free = [names[j] for j in np.flatnonzero(~limited)]
    if free:
        text = "no limit: " + ", ".join(free) if limited.any() else "no limits"
        ax.set_title(text, loc="right", fontsize="small", color="0.35")  # off the data
    return beyond


# ---------------------------------------------------------------------------- trajectory
def plot_trajectory(
    traj: Trajectory,
    path: str | os.PathLike | None = None,
    *,
    robot: Robot | None = None,
    limits: Limits | Mapping | None = None,
    fields: Sequence[str] = ("q", "qd", "tau"),
    title: str | None = None,
    subtitle: str | None = None,
) -> Figure:
    """Joint positions, velocities and torques against time, one panel per field, and
    beside each field that has limits its utilisation: every joint as a fraction of its
    own limits, so that the limit is ±1 for all of them (one dashed line that no joint can
    misread as another's), the region beyond shaded and the samples beyond marked ×.
    Joints without a limit are named in that panel. The legend of the joints sits under
    the titles, outside the data.

    Parameters
    ----------
    traj : Trajectory
        The motion: ``t`` (N,) [s] and the fields (N, n) in SI units (rad or m per joint).
    path : path-like, optional
        Where to write the figure as PNG.
    robot : models.Robot, optional
        Supplies the limits (n joints, as ``traj``).
    limits : models.Limits or dict, optional
        Overrides some of the robot's limits, the others stay the robot's: a
        :class:`models.Limits` (e.g. ``solution.problem.limits``), or a dict with keys
        ``"q"``, ``"qd"``, ``"tau"`` -> (lower, upper), each side (n,), a scalar or None
        (keep), or the :class:`ocp.Problem` keys ``q_lower``, ``q_upper``, ``velocity``,
        ``effort`` (scalar or (n,), SI units).
    fields : sequence of str
        The fields to plot, from :data:`ocp.trajectory.FIELDS`; missing ones are skipped.
    title : str, optional
        Replaces the default title (model and source).
    subtitle : str, optional
        A second title line, e.g. the case parameters (:func:`case_title`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (also written to ``path`` when given).
    """
    fn = "plot_trajectory"
    traj = _check_traj(fn, traj)
    title, subtitle = _check_text(fn, "title", title), _check_text(fn, "subtitle", subtitle)
    bad = [f for f in fields if f not in FIELDS]
    if isinstance(fields, str) or bad:
        raise InputError.broken("plot_trajectory: fields", fields, f"must be a list from {FIELDS}")
    present = [f for f in fields if getattr(traj, f, None) is not None]
    if not present:
        raise InputError(
            "plot_trajectory: the trajectory has none of the requested fields",
            field="plot_trajectory: fields",
            value=fields,
            rule="must name a field the trajectory has",
        )
    fields = present
    if robot is not None and robot.n_dof != traj.n_dof:
        raise InputError(
            f"plot_trajectory: trajectory has {traj.n_dof} joints, robot {robot.name} {robot.n_dof}",
            field="plot_trajectory: traj",
            value=traj.n_dof,
            rule=f"must have the robot's {robot.n_dof} joints",
        )
    lim = _limits_from(robot, limits, traj.n_dof, traj.joint_names)
    used = [
        f for f in fields if f in lim and _utilisation(f, getattr(traj, f)[:1], *lim[f])[1].any()
    ]
    ncol = 2 if used else 1
    fig = _new_figure(8 * ncol, 2.2 * len(fields))
    axes = []
    for i in range(len(fields)):  # the values first (fig.axes[:len(fields)]), then their use
        axes.append(
            fig.add_subplot(len(fields), ncol, i * ncol + 1, sharex=axes[0] if axes else None)
        )
    names = {"q": "position", "qd": "velocity", "qdd": "acceleration", "tau": "torque / force"}
    styles = [_style(j) for j in range(traj.n_dof)]
    beyond = False
    for ax, f in zip(axes, fields):
        a = getattr(traj, f)
        for j, (color, ls) in enumerate(styles):
            ax.plot(traj.t, a[:, j], color=color, ls=ls, lw=1.5, label=traj.joint_names[j])
        units = sorted({display_unit(joint_unit(f, u)) for u in traj.joint_units})
        name = names.get(f, f)
        if f == "tau" and set(traj.joint_units) == {"rad"}:
            name = "torque"
        elif f == "tau" and set(traj.joint_units) == {"m"}:
            name = "force"
        ax.set_ylabel(f"{name} [{', '.join(units)}]")
        ax.grid(True, alpha=0.3)
        if traj.duration > 0:
            ax.set_xlim(traj.t[0], traj.t[-1])
    use_axes = []
    for i, f in enumerate(fields):
        if f not in used:
            continue
        ax = fig.add_subplot(len(fields), ncol, i * ncol + 2, sharex=axes[0])
        beyond |= _draw_utilisation(
            ax, traj.t, f, getattr(traj, f), *lim[f], styles, traj.joint_names
        )
        ax.set_ylabel(f"{_USE_LABEL.get(f, f)} [1 = limit]")
        ax.grid(True, alpha=0.3)
        use_axes.append(ax)
    for ax in axes[:-1] + [a for a in use_axes if a is not use_axes[-1]]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("time [s]")
    if use_axes:
        use_axes[-1].set_xlabel("time [s]")
    handles = [ln for ln in axes[0].get_lines()[: traj.n_dof]]
    labels = list(traj.joint_names)
    if use_axes:
        handles.append(Line2D([], [], color="k", ls=(0, (3, 3)), lw=1.1))
        labels.append(LIMIT_LABEL)
    if beyond:
        handles.append(Line2D([], [], color="crimson", ls="none", marker="x", ms=5))
        labels.append(BEYOND_LABEL)
    default = (
        f"{traj.meta['model']} ({traj.meta.get('source', '')})" if "model" in traj.meta else None
    )
    _layout(
        fig,
        axes + use_axes,
        nrow=len(axes),
        ncol=ncol,
        fig_w=6.0 * ncol + (2.0 if ncol == 1 else 0.0),
        axes_h=1.9,
        title=_titles(title, default),
        subtitle=subtitle,
        legend=(handles, labels),
        legend_at="top",
        legend_ncol=4 * ncol,
    )
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_torque_terms(
    traj: Trajectory,
    path: str | os.PathLike | None = None,
    *,
    title: str | None = None,
    subtitle: str | None = None,
) -> Figure:
    """Per-joint breakdown of τ into the ``tau_*`` terms of ``traj.extra``: one line per
    term, so that each term's size reads off the axis, and the total τ dashed black.
    Terms that are zero everywhere (no friction, no armature) are left out. One panel per joint (two columns), one legend for all joints, outside the
    panels (in the empty cell of the grid when there is one).

    Parameters
    ----------
    traj : Trajectory
        The motion, carrying some of :data:`TERMS` in ``traj.extra``, each (N, n) [N·m or
        N per joint]; ``traj.tau`` (N, n), if any, is the total.
    path : path-like, optional
        Where to write the figure as PNG.
    title : str, optional
        Replaces the default title ("torque breakdown — <model>").
    subtitle : str, optional
        A second title line, as in :func:`plot_trajectory`.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, as :func:`plot_trajectory` returns it.
    """
    fn = "plot_torque_terms"
    traj = _check_traj(fn, traj)
    title, subtitle = _check_text(fn, "title", title), _check_text(fn, "subtitle", subtitle)
    present = [k for k in TERMS if k in traj.extra]
    if not present:
        raise InputError(
            f"plot_torque_terms: the trajectory carries none of the terms {TERMS}",
            field="plot_torque_terms: traj",
            value=list(traj.extra),
            rule=f"must carry one of the terms {TERMS}",
        )
    # a term that is zero everywhere (no friction, no armature) is left out, legend too
    scale = max((float(np.abs(traj.extra[k]).max()) for k in present), default=0.0)
    terms = [k for k in present if np.abs(traj.extra[k]).max() > 1e-12 * max(scale, 1.0)]
    terms = terms or present[:1]
    n = traj.n_dof
    ncol = 2 if n > 1 else 1
    nrow = int(np.ceil(n / ncol))
    fig = _new_figure(5.5 * ncol, 2.4 * nrow)
    grid = fig.subplots(nrow, ncol, sharex=True, squeeze=False)
    axes = grid.ravel()
    colors = [f"C{TERMS.index(k)}" for k in terms]
    for j in range(n):
        ax = axes[j]
        vals = np.array([traj.extra[k][:, j] for k in terms])
        for k, color, v in zip(terms, colors, vals):  # lines: each term's own size
            ax.plot(traj.t, v, color=color, lw=1.4, label=_TERM_LABEL[k])
        total = traj.tau[:, j] if traj.tau is not None else vals.sum(axis=0)
        ax.plot(traj.t, total, color="k", lw=1.0, ls=(0, (4, 2)), label="total τ")
        ax.axhline(0.0, color="0.6", lw=0.6)
        unit = joint_unit("tau", traj.joint_units[j])
        ax.set_title(traj.joint_names[j], fontsize="medium")
        ax.set_ylabel(f"{'torque' if unit == 'N*m' else 'force'} [{display_unit(unit)}]")
        ax.grid(True, alpha=0.3)
        if traj.duration > 0:
            ax.set_xlim(traj.t[0], traj.t[-1])
    cell = None  # the empty cell the legend goes in, if any
    for ax in axes[n:]:
        ax.set_visible(False)
        cell = ax
    _x_axis_below(axes[:n], ncol, "time [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    default = "torque breakdown" + (f" — {traj.meta['model']}" if "model" in traj.meta else "")
    _layout(
        fig,
        axes[:n],
        nrow=nrow,
        ncol=ncol,
        fig_w=5.5 * ncol,
        axes_h=1.9,
        title=_titles(title, default),
        subtitle=subtitle,
        legend=(handles, labels),
        legend_at="cell" if cell else "top",
        anchor=cell,
        legend_ncol=3,
    )
    if path is not None:
        save_figure(fig, path)
    return fig
