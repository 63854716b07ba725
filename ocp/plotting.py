"""Figures of trajectories, torque breakdowns, arm motions and sweeps (matplotlib, PNG).

Figures are built with :class:`matplotlib.figure.Figure` and the Agg canvas, so nothing
here touches pyplot's global state or needs a display. Every function returns the Figure
and writes a PNG when ``path`` is given.

Layout is computed once, in inches, from the measured sizes of the tick labels, axis
labels, titles and legend (:func:`_arrange`), instead of by a layout engine: legends sit
outside the data and a figure is drawn once when saved (constrained layout drew it twice).
"""

from __future__ import annotations

import math
import os
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import blended_transform_factory

from models.description import Limits
from models.units import JOINT_UNITS as _UNIT
from models.validation import joint_vector
from ocp.trajectory import FIELDS, Trajectory, atomic_write_bytes

if TYPE_CHECKING:
    from models.description import Robot
    from models.dynamics import Dynamics

TERMS = ("tau_inertial", "tau_coriolis", "tau_gravity", "tau_friction", "tau_armature")
_TERM_LABEL = {
    "tau_inertial": "inertial M q̈",
    "tau_coriolis": "Coriolis/centrifugal C q̇",
    "tau_gravity": "gravity g(q)",
    "tau_friction": "friction",
    "tau_armature": "armature I_a q̈",
}
#: Legend text of the dashed per-joint limit lines.
LIMIT_LABEL = "limit (dashed, joint colour)"
#: Legend text of failed sweep cases.
FAILED_LABEL = "failed"

_DPI = 100
_PAD = 0.1  # figure edge padding [in]


#: ASCII unit spellings of CSV headers (ocp.trajectory) -> their display form in figures.
_DISPLAY = (("*", "·"), ("^2", "²"), ("^3", "³"))


def display_unit(unit: str) -> str:
    """``unit`` as figures show it: ``"N*m"`` -> ``"N·m"``, ``"rad/s^2"`` -> ``"rad/s²"`` (the
    ASCII forms stay in CSV headers)."""
    for ascii_, shown in _DISPLAY:
        unit = unit.replace(ascii_, shown)
    return unit


def _new_figure(w: float, h: float) -> Figure:
    """A ``w`` x ``h`` [in] figure on the Agg canvas, without a layout engine (see
    :func:`_arrange`)."""
    fig = Figure(figsize=(w, h), dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """``fig`` rendered as PNG."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def save_figure(fig: Figure, path: str | os.PathLike) -> Path:
    """Write ``fig`` as PNG atomically."""
    path = Path(path)
    atomic_write_bytes(path, png_bytes(fig))
    return path


def _check_traj(fn: str, traj) -> Trajectory:
    if not isinstance(traj, Trajectory):
        raise ValueError(f"{fn}: traj must be an ocp.Trajectory, got {type(traj).__name__}")
    return traj


def _check_text(fn: str, name: str, v) -> str | None:
    if v is not None and not isinstance(v, str):
        raise ValueError(f"{fn}: {name} must be a string or None, got {type(v).__name__}")
    return v or None


# ---------------------------------------------------------------------------- layout
def _extent(artist, renderer) -> tuple[float, float]:
    """(width, height) [in] of a text or legend artist (0 when empty or hidden)."""
    if not artist.get_visible() or (hasattr(artist, "get_text") and not artist.get_text()):
        return 0.0, 0.0
    bb = artist.get_window_extent(renderer)
    return bb.width / _DPI, bb.height / _DPI


def _needs(ax, renderer) -> dict:
    """Room [in] an axes needs around its box for its tick labels, labels and title."""
    if ax.name == "3d":  # labels live inside the 3-D box
        return dict(left=0.35, right=0.35, below=0.2, above=_extent(ax.title, renderer)[1] + 0.1)
    tick = 7 / 72  # tick length + pad [in]
    yt = [_extent(t, renderer)[0] for t in ax.yaxis.get_majorticklabels()]
    xt = [_extent(t, renderer) for t in ax.xaxis.get_majorticklabels()]
    left = (max(yt) + tick if yt else 0.0) + _extent(ax.yaxis.label, renderer)[0] + 0.06
    below = max(h for _, h in xt) + tick if xt else 0.0
    below += _extent(ax.xaxis.label, renderer)[1] + 0.06
    above = _extent(ax.title, renderer)[1] + (0.1 if ax.title.get_text() else 0.0)
    if ax.yaxis.get_offset_text().get_text():
        above = max(above, _extent(ax.yaxis.get_offset_text(), renderer)[1] + 0.08)
    # the last x tick label overhangs the right end by half its width
    right = max(w for w, _ in xt) / 2 if xt else 0.0
    return dict(left=left, right=right, below=below, above=above)


def _wrap(fig, text: str, width_in: float, size: str, renderer) -> str:
    """``text`` wrapped to fit ``width_in``, between its ", "-separated items if it can."""
    t = fig.text(0, 0, text, fontsize=size)
    w = _extent(t, renderer)[0]
    t.remove()
    if w <= width_in:
        return text
    return _wrap_items(text, max(20, int(len(text) * width_in / w)))


def _wrap_items(text: str, chars: int) -> str:
    """``text`` in lines of at most ``chars`` characters, broken between its ", "-separated
    items (an item longer than a line between words)."""
    lines: list[str] = []
    for item in text.split(", "):
        if lines and len(lines[-1]) + 2 + len(item) <= chars:
            lines[-1] += ", " + item
        else:
            lines += textwrap.wrap(item, chars, break_on_hyphens=False) or [""]
    return "\n".join(lines)


def _arrange(
    fig: Figure,
    grid: Sequence[Sequence[Any]],
    *,
    axes_w: float | None = None,
    axes_h: float,
    fig_w: float | None = None,
    title: str | None = None,
    subtitle: str | None = None,
    legend: tuple[list, list] | None = None,
    legend_at: str = "top",
    legend_ncol: int = 4,
    legend_cell: tuple[int, int] | None = None,
) -> None:
    """Size ``fig`` and place the axes of ``grid`` (rows of axes; None or a hidden axes for
    an empty cell) with room for every label, the titles and the legend (outside the data).

    Either ``axes_w`` (each axes' width [in]) or ``fig_w`` (the figure's width [in]) is
    given. ``legend_at`` is "top" (under the titles), "right" or "cell" (in the empty cell
    ``legend_cell`` = (row, col) of the grid).
    """
    r = fig.canvas.get_renderer()
    grid = [[ax if ax is not None and ax.get_visible() else None for ax in row] for row in grid]
    nrow, ncol = len(grid), len(grid[0])
    need = [[_needs(ax, r) if ax is not None else None for ax in row] for row in grid]
    col_left = [
        max((need[i][j]["left"] for i in range(nrow) if need[i][j]), default=0.0)
        for j in range(ncol)
    ]
    col_right = [
        max((need[i][j]["right"] for i in range(nrow) if need[i][j]), default=0.0)
        for j in range(ncol)
    ]
    row_above = [max((n["above"] for n in need[i] if n), default=0.0) for i in range(nrow)]
    row_below = [max((n["below"] for n in need[i] if n), default=0.0) for i in range(nrow)]
    gap = 0.12
    leg = None
    leg_w = leg_h = 0.0
    if legend is not None and legend[0]:
        handles, labels = legend
        ncols = 1 if legend_at != "top" else max(1, min(legend_ncol, len(labels)))
        leg = _legend(fig, handles, labels, ncols)
        leg_w, leg_h = _extent(leg, r)
    right = _PAD + max(col_right[-1], 0.05) + (leg_w + 0.15 if leg and legend_at == "right" else 0)
    left = _PAD + col_left[0]
    wgaps = [col_right[j - 1] + col_left[j] + 0.25 for j in range(1, ncol)]
    hgaps = [row_below[i - 1] + row_above[i] + gap for i in range(1, nrow)]
    fixed_w = axes_w
    if leg is not None and legend_at == "right":  # a tall legend: taller axes
        axes_h = max(axes_h, (leg_h - sum(hgaps)) / nrow)

    def place(left: float, right: float, top: float) -> tuple[float, float, list, list, float]:
        w = fixed_w if fixed_w is not None else (fig_w - left - right - sum(wgaps)) / ncol
        W = left + ncol * w + sum(wgaps) + right
        H = top + nrow * axes_h + sum(hgaps) + row_below[-1] + _PAD
        fig.set_size_inches(W, H)
        x0 = [left + j * w + sum(wgaps[:j]) for j in range(ncol)]
        y_top = [H - top - i * axes_h - sum(hgaps[:i]) for i in range(nrow)]  # from the bottom
        for i, row in enumerate(grid):
            for j, ax in enumerate(row):
                if ax is not None:
                    ax.set_position([x0[j] / W, (y_top[i] - axes_h) / H, w / W, axes_h / H])
        return W, H, x0, y_top, w

    W, H, x0, y_top, w = place(left, right, _PAD + row_above[0])
    # x tick labels (rotated or wide categorical ones) must not leave the figure
    xs = [
        t.get_window_extent(r)
        for row in grid
        for ax in row
        if ax is not None and ax.name != "3d"
        for t in ax.xaxis.get_majorticklabels()
        if t.get_text()
    ]
    if xs:
        left += max(0.0, _PAD - min(b.x0 for b in xs) / _DPI)
        right += max(0.0, max(b.x1 for b in xs) / _DPI - (W - _PAD))
    if leg is not None and legend_at == "top":  # fewer columns while it is too wide
        while leg_w > W - 2 * _PAD and ncols > 1:
            leg.remove()
            ncols -= 1
            leg = _legend(fig, handles, labels, ncols)
            leg_w, leg_h = _extent(leg, r)
    # titles centred over the axes (over the figure when wider)
    titles = []
    if title:
        titles.append(fig.suptitle(_wrap(fig, title, W - 2 * _PAD, "large", r), va="top"))
    if subtitle:
        sub = _wrap(fig, subtitle, W - 2 * _PAD, "medium", r)
        titles.append(fig.text(0.5, 1.0, sub, ha="center", va="top", color="0.25"))
    title_h = sum(_extent(t, r)[1] + 0.05 for t in titles)
    top = _PAD + title_h + (leg_h + 0.05 if leg and legend_at == "top" else 0.0) + row_above[0]
    W, H, x0, y_top, w = place(left, right, top)
    centre = (left + (W - right)) / 2
    y = H - _PAD
    for t in titles:
        tw = _extent(t, r)[0]
        t.set_x((centre if tw <= ncol * w + sum(wgaps) else W / 2) / W)
        t.set_y(y / H)
        y -= _extent(t, r)[1] + 0.05
    if leg is not None:
        if legend_at == "top":
            anchor, loc = (centre / W, y / H), "upper center"
        elif legend_at == "right":
            anchor, loc = ((W - right + 0.15) / W, y_top[0] / H), "upper left"
        else:
            i, j = legend_cell
            anchor, loc = ((x0[j] + w / 2) / W, y_top[i] / H), "upper center"
        leg.set_loc(loc)
        leg.set_bbox_to_anchor(anchor, transform=fig.transFigure)


def _legend(fig: Figure, handles: list, labels: list, ncols: int):
    return fig.legend(
        handles, labels, ncols=ncols, fontsize="small", frameon=False, borderaxespad=0.0
    )


def _style(i: int) -> tuple[str, str]:
    """Colour and line style of line ``i`` of a panel: the 10 colours of the cycle solid,
    then the same colours dashed, and so on."""
    return f"C{i % 10}", "-" if (i // 10) % 2 == 0 else "--"


def _x_axis_below(panels: Sequence, ncol: int, xlabel: str) -> list:
    """The lowest of ``panels`` (filling a grid of ``ncol`` columns row by row) in each
    column, which show the (shared) x axis: tick labels and ``xlabel``."""
    lowest = list(panels[max(0, len(panels) - ncol) :])
    for ax in lowest:
        ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_xlabel(xlabel)
    return lowest


def _titles(title: str | None, default: str | None) -> str | None:
    return title if title is not None else default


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
        raise ValueError(f"plot_trajectory: limits must be a dict, got {type(limits).__name__}")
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
                raise ValueError(
                    f"plot_trajectory: limits['{key}'] must be a pair (lower, upper), got {v!r}"
                ) from None
            out[key] = (
                side(key, 0) if lo is None else vec(f"{key}'][0", lo),
                side(key, 1) if up is None else vec(f"{key}'][1", up),
            )
        else:
            known = [*FIELDS, *problem]
            raise ValueError(f"plot_trajectory: unknown limits key '{key}' (known: {known})")
    return out


def _draw_limits(ax, lo, up, colors, data_lo: float, data_hi: float) -> bool:
    """Dashed lines at each joint's finite limits, in the joint's colour. Limits of several
    joints that coincide (or lie within 1 % of the y range of each other) alternate their
    colours along the line. Limits further than one data span beyond the data are left
    out. Sets the y range; True when any line was drawn."""
    span = data_hi - data_lo
    if not span > 0:
        span = max(abs(data_hi), 1.0) * 0.2
    shown = sorted(
        (float(v), j)
        for side in (lo, up)
        for j, v in enumerate(side)
        if np.isfinite(v) and data_lo - span <= v <= data_hi + span
    )
    if not shown:
        ax.set_ylim(data_lo - 0.05 * span, data_hi + 0.05 * span)
        return False
    ymin, ymax = min(data_lo, shown[0][0]), max(data_hi, shown[-1][0])
    close = 0.01 * (ymax - ymin)
    clusters = [[shown[0]]]
    for v, j in shown[1:]:
        if v - clusters[-1][-1][0] <= close:
            clusters[-1].append((v, j))
        else:
            clusters.append([(v, j)])
    dash = 3.0
    for members in clusters:
        k = len(members)
        for i, (v, j) in enumerate(members):
            ls = (0, (dash, dash)) if k == 1 else (i * dash, (dash, (k - 1) * dash))
            ax.axhline(v, color=colors[j], ls=ls, lw=1.3)
    pad = 0.05 * (ymax - ymin)
    ax.set_ylim(ymin - pad, ymax + pad)
    return True


# ---------------------------------------------------------------------------- trajectory
def plot_trajectory(
    traj: Trajectory,
    path: str | os.PathLike | None = None,
    *,
    robot: Robot | None = None,
    limits: Mapping | None = None,
    fields: Sequence[str] = ("q", "qd", "tau"),
    title: str | None = None,
    subtitle: str | None = None,
) -> Figure:
    """Joint positions, velocities and torques against time, one panel per field.

    Each joint's limits are dashed lines in the joint's colour (one legend entry). ``robot``
    (a models.Robot) supplies the limits; ``limits`` overrides some of them, the others stay
    the robot's: keys ``"q"``, ``"qd"``, ``"tau"`` -> (lower, upper), each side (n,), a
    scalar or None (keep), or the :class:`ocp.Problem` keys ``q_lower``, ``q_upper``,
    ``velocity``, ``effort`` (scalar or (n,)), e.g. ``limits=solution.problem.limits``.
    ``title`` replaces the default title (model and source); ``subtitle`` is a second line,
    e.g. the case parameters (:func:`case_title`).
    """
    fn = "plot_trajectory"
    traj = _check_traj(fn, traj)
    title, subtitle = _check_text(fn, "title", title), _check_text(fn, "subtitle", subtitle)
    bad = [f for f in fields if f not in FIELDS]
    if isinstance(fields, str) or bad:
        raise ValueError(f"plot_trajectory: fields must be a list from {FIELDS}, got {fields!r}")
    fields = [f for f in fields if getattr(traj, f, None) is not None]
    if not fields:
        raise ValueError("plot_trajectory: the trajectory has none of the requested fields")
    if robot is not None and robot.n_dof != traj.n_dof:
        raise ValueError(
            f"plot_trajectory: trajectory has {traj.n_dof} joints, robot {robot.name} {robot.n_dof}"
        )
    lim = _limits_from(robot, limits, traj.n_dof, traj.joint_names)
    fig = _new_figure(8, 2.2 * len(fields))
    axes = fig.subplots(len(fields), 1, sharex=True, squeeze=False)[:, 0]
    names = {"q": "position", "qd": "velocity", "qdd": "acceleration", "tau": "torque / force"}
    styles = [_style(j) for j in range(traj.n_dof)]
    colors = [c for c, _ in styles]
    any_limit = False
    for ax, f in zip(axes, fields):
        a = getattr(traj, f)
        for j, (color, ls) in enumerate(styles):
            ax.plot(traj.t, a[:, j], color=color, ls=ls, lw=1.5, label=traj.joint_names[j])
        units = sorted({display_unit(_UNIT[u][f]) for u in traj.joint_units})
        ax.set_ylabel(f"{names.get(f, f)} [{', '.join(units)}]")
        if f in lim:
            lo, up = lim[f]
            any_limit |= _draw_limits(ax, lo, up, colors, float(a.min()), float(a.max()))
        ax.grid(True, alpha=0.3)
        if traj.duration > 0:
            ax.set_xlim(traj.t[0], traj.t[-1])
    axes[-1].set_xlabel("time [s]")
    handles = [ln for ln in axes[0].get_lines()[: traj.n_dof]]
    labels = list(traj.joint_names)
    if any_limit:
        handles.append(Line2D([], [], color="0.3", ls=(0, (3, 3)), lw=1.3))
        labels.append(LIMIT_LABEL)
    default = (
        f"{traj.meta['model']} ({traj.meta.get('source', '')})" if "model" in traj.meta else None
    )
    _arrange(
        fig,
        [[ax] for ax in axes],
        fig_w=8.0,
        axes_h=1.9,
        title=_titles(title, default),
        subtitle=subtitle,
        legend=(handles, labels),
        legend_at="top",
        legend_ncol=4,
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
    """Stacked per-joint breakdown of τ into the ``tau_*`` terms of ``traj.extra``.

    Positive and negative parts stack separately (above and below zero); the black line is
    the total τ. One legend for all joints, outside the panels. ``subtitle`` is a second
    title line (e.g. the case parameters).
    """
    fn = "plot_torque_terms"
    traj = _check_traj(fn, traj)
    title, subtitle = _check_text(fn, "title", title), _check_text(fn, "subtitle", subtitle)
    terms = [k for k in TERMS if k in traj.extra]
    if not terms:
        raise ValueError(f"plot_torque_terms: the trajectory carries none of the terms {TERMS}")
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
        ax.stackplot(
            traj.t,
            np.clip(vals, 0, None),
            colors=colors,
            alpha=0.75,
            labels=[_TERM_LABEL[k] for k in terms],
        )
        ax.stackplot(traj.t, np.clip(vals, None, 0), colors=colors, alpha=0.75)
        total = traj.tau[:, j] if traj.tau is not None else vals.sum(axis=0)
        ax.plot(traj.t, total, color="k", lw=1.2, label="total τ")
        unit = _UNIT[traj.joint_units[j]]["tau"]
        ax.set_title(traj.joint_names[j], fontsize="medium")
        ax.set_ylabel(f"{'torque' if unit == 'N*m' else 'force'} [{display_unit(unit)}]")
        ax.grid(True, alpha=0.3)
        if traj.duration > 0:
            ax.set_xlim(traj.t[0], traj.t[-1])
    cell = None
    for ax in axes[n:]:
        ax.set_visible(False)
        cell = (nrow - 1, ncol - 1)
    _x_axis_below(axes[:n], ncol, "time [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    default = "torque breakdown" + (f" — {traj.meta['model']}" if "model" in traj.meta else "")
    _arrange(
        fig,
        grid,
        fig_w=5.5 * ncol,
        axes_h=1.9,
        title=_titles(title, default),
        subtitle=subtitle,
        legend=(handles, labels),
        legend_at="cell" if cell else "top",
        legend_cell=cell,
        legend_ncol=3,
    )
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_arm(
    dyn: Dynamics,
    traj: Trajectory,
    path: str | os.PathLike | None = None,
    *,
    n_frames: int = 12,
    title: str | None = None,
    subtitle: str | None = None,
    p: Any = None,
) -> Figure:
    """Stroboscopic drawing of the arm along ``traj``: planar (x-y) when every joint origin
    stays in one z plane, a 3-D stick figure otherwise.

    ``n_frames`` poses are drawn (later ones darker); the tool path goes through every
    sample of ``traj`` (one batched kinematics call). ``p``: model parameters, if any.
    """
    from models.dynamics import Dynamics

    fn = "plot_arm"
    if not isinstance(dyn, Dynamics):
        raise ValueError(
            f"plot_arm: dyn must be a models.Dynamics (from models.derive), got {type(dyn).__name__}"
        )
    traj = _check_traj(fn, traj)
    title, subtitle = _check_text(fn, "title", title), _check_text(fn, "subtitle", subtitle)
    if traj.q is None:
        raise ValueError("plot_arm: the trajectory has no q")
    if traj.n_dof != dyn.n_dof:
        raise ValueError(f"plot_arm: trajectory has {traj.n_dof} joints, the model {dyn.n_dof}")
    if not (isinstance(n_frames, (int, np.integer)) and n_frames >= 1):
        raise ValueError(f"plot_arm: n_frames must be a positive integer, got {n_frames!r}")
    idx = np.unique(
        np.linspace(0, traj.n_samples - 1, min(n_frames, traj.n_samples)).round().astype(int)
    )
    q = traj.q[idx]
    frames = dyn.forward_kinematics(q, p=p)  # (K, n, 4, 4)
    tool_path = dyn.tool_pose(traj.q, p=p)[:, :3, 3]  # (N, 3): every sample
    pts = np.concatenate(
        [np.zeros((len(idx), 1, 3)), frames[:, :, :3, 3], tool_path[idx, None, :]], axis=1
    )
    stride = max(1, traj.n_samples // 200)
    all_pts = dyn.forward_kinematics(traj.q[::stride], p=p)[:, :, :3, 3]
    z = np.concatenate([all_pts[..., 2].ravel(), tool_path[:, 2], [0.0]])
    planar = np.ptp(z) < 1e-9
    shades = np.linspace(0.25, 1.0, len(idx))
    # segment i ends at link i's frame; it slides when joint i is prismatic (drawn as a rail)
    sliding = [j.type == "prismatic" for j in dyn.robot.joints] + [False]
    dims = slice(0, 2) if planar else slice(0, 3)
    fig = _new_figure(6, 6)
    ax = fig.add_subplot(1, 1, 1, **({} if planar else {"projection": "3d"}))
    handles, labels = [], []
    for k, a in enumerate(shades):
        color = (0.1, 0.3, 0.8, a)
        for i in range(pts.shape[1] - 1):
            seg = pts[k, i : i + 2, dims].T
            rail = sliding[i]
            (ln,) = ax.plot(
                *seg,
                ":" if rail else "-",
                color=(0.5, 0.5, 0.5, a) if rail else color,
                lw=1 if rail else 1.8,
            )
            if k in (0, len(idx) - 1) and i == pts.shape[1] - 2 and (k == 0 or len(idx) > 1):
                handles.append(ln)
                labels.append(f"pose at t = {traj.t[idx[k]]:.2f} s")
        ax.plot(*pts[k, 1:, dims].T, "o", color=color, ms=3 if planar else 2)
    if any(sliding):
        handles.append(Line2D([], [], ls=":", color="0.5"))
        labels.append("prismatic travel")
    (tp,) = ax.plot(*tool_path[:, dims].T, "--", color="C3", lw=1)
    handles.append(tp)
    labels.append(f"tool path ({traj.n_samples} samples)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    box = np.concatenate([pts.reshape(-1, 3), tool_path])
    if planar:
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    else:
        ax.set_zlabel("z [m]")
        lo, hi = box.min(axis=0), box.max(axis=0)
        mid, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-3)
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1, 1, 1))
    _arrange(
        fig,
        [[ax]],
        axes_w=5.0 if planar else 5.5,
        axes_h=5.0 if planar else 5.5,
        title=_titles(title, f"{dyn.name}: {len(idx)} poses"),
        subtitle=subtitle,
        legend=(handles, labels),
        legend_at="right",
    )
    if path is not None:
        save_figure(fig, path)
    return fig


# ---------------------------------------------------------------------------- spec units
#: Units of spec fields that do not depend on the joint type, by the last part of their
#: dotted path (built-in model constructor arguments included).
SPEC_UNITS = {
    "T": "s",
    "duration": "s",
    "rate": "Hz",
    "payload_mass": "kg",
    "payload_error": "kg",
    "m": "kg",
    "m1": "kg",
    "m2": "kg",
    "m_cart": "kg",
    "m_pole": "kg",
    "masses": "kg",
    "l": "m",
    "l1": "m",
    "l2": "m",
    "lengths": "m",
    "g": "m/s²",
    "gravity": "m/s²",
    "damping": "N·m·s/rad",
}
# quantity -> (unit on a revolute joint, unit on a prismatic joint); the trajectory
# fields' units are those of ocp.trajectory
_JOINT_QUANTITY = {
    **{
        quantity: (display_unit(_UNIT["rad"][f]), display_unit(_UNIT["m"][f]))
        for quantity, f in (
            ("position", "q"),
            ("velocity", "qd"),
            ("acceleration", "qdd"),
            ("jerk", "jerk"),
            ("effort", "tau"),
        )
    },
    "viscous": ("N·m·s/rad", "N·s/m"),
    "armature": ("kg·m²", "kg"),
    "stiffness": ("N·m/rad", "N/m"),
    "damping_gain": ("N·m·s/rad", "N·s/m"),
}
# last part of a dotted path -> quantity (per joint)
_JOINT_FIELDS = {
    "q0": "position",
    "qT": "position",
    "q_lower": "position",
    "q_upper": "position",
    "waypoints": "position",
    "qd0": "velocity",
    "qdT": "velocity",
    "velocity": "velocity",
    "v_max": "velocity",
    "a_max": "acceleration",
    "j_max": "jerk",
    "effort": "effort",
    "torque": "effort",
    "coulomb": "effort",
    "viscous": "viscous",
    "armature": "armature",
}
# gains: PD-type laws (N·m/rad, N·m·s/rad) or computed torque (1/s², 1/s)
_GAIN = {"Kp": ("stiffness", "1/s²"), "Kd": ("damping_gain", "1/s")}


def _joint_unit(quantity: str, joint_units: Sequence[str] | None, joint: int | None = None) -> str:
    rad, m = _JOINT_QUANTITY[quantity]
    if joint is not None and joint_units is not None and 0 <= joint < len(joint_units):
        kinds = {joint_units[joint]}
    else:
        kinds = set(joint_units or ())
    if kinds == {"rad"}:
        return rad
    if kinds == {"m"}:
        return m
    return f"{rad} or {m}"


_JOINT_TYPES: dict[tuple, dict[str, str]] = {}  # model key -> {joint name: type}


def joint_types_of(model: Mapping | None) -> dict[str, str]:
    """Joint name -> ``"revolute"`` or ``"prismatic"`` for the moving joints of a (resolved)
    model spec section, locked ones included; {} when it cannot be told.

    For a URDF model these are all the file's revolute/continuous/prismatic joints (only
    their ``type`` attributes are read; cached per file, refreshed when it changes); a
    built-in one is built from its parameters (cached).
    """
    if not isinstance(model, Mapping):
        return {}
    try:
        if "urdf" in model:
            path = os.path.abspath(os.fspath(model["urdf"]))
            st = os.stat(path)
            key: tuple = ("urdf", path, st.st_mtime_ns, st.st_size)
        elif "builtin" in model:
            key = ("builtin", model["builtin"], repr(sorted((model.get("params") or {}).items())))
        else:
            return {}
    except (OSError, TypeError, ValueError):
        return {}
    types = _JOINT_TYPES.get(key)
    if types is None:
        try:
            if key[0] == "urdf":
                from models.urdf import _parse_safely, _read_source

                root = _parse_safely(*_read_source(key[1]))
                kinds = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
                types = {
                    j.get("name"): kinds[j.get("type")]
                    for j in root.iter("joint")
                    if j.get("type") in kinds
                }
            else:
                from models.catalogue import CATALOGUE

                robot = CATALOGUE[model["builtin"]](**dict(model.get("params") or {}))
                types = {j.name: j.type for j in robot.joints}
        except Exception:  # a model that does not build or parse (an error case): unknown
            types = {}
        _JOINT_TYPES[key] = types
    return types


def _typed_unit(quantity: str, joint_type: str | None) -> str:
    rad, m = _JOINT_QUANTITY[quantity]
    return {"revolute": rad, "prismatic": m}.get(joint_type, f"{rad} or {m}")


def parameter_unit(
    dotted: str,
    *,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> str | None:
    """SI unit of the spec field ``dotted`` (e.g. ``"task.feedforward.v_max"`` -> ``"rad/s"``),
    or None for counts, names, flags and objective weights.

    Entries of a field have its unit: ``"task.solve.qT.1"`` (joint 1 of qT),
    ``"model.viscous.joint1"``, ``"model.params.masses.0"``. ``joint_units`` ('rad'/'m'
    per joint, :func:`ocp.trajectory.joint_units_of`) resolves per-joint fields to one unit
    (that of joint i for an entry i; else "rad/s or m/s"); ``spec`` (a resolved spec dict)
    tells which controller law a gain belongs to. Entries named by joint
    (``"model.locked.elbow_joint"``, ``"model.viscous.joint1"``) take the joint's type from
    ``joint_types`` (joint name -> "revolute"/"prismatic"), else from ``spec``'s model
    (:func:`joint_types_of`): locked joints are not in the reduced robot's ``joint_units``.
    """
    parts = dotted.split(".")

    def type_of(name: str) -> str | None:
        types = (
            joint_types if joint_types is not None else joint_types_of((spec or {}).get("model"))
        )
        return types.get(name)

    if parts[:2] == ["model", "locked"]:  # locked joints: their type is not in the chain
        return _typed_unit("position", type_of(".".join(parts[2:])) if len(parts) > 2 else None)
    if parts[:2] == ["model", "params"]:  # constructor arguments (and their list entries)
        return SPEC_UNITS.get(parts[2]) if len(parts) > 2 else None
    if parts[0] == "model" and len(parts) > 1 and parts[1] in ("viscous", "coulomb", "armature"):
        quantity = _JOINT_FIELDS[parts[1]]
        if len(parts) > 2:  # an entry: a joint name
            t = type_of(".".join(parts[2:]))
            if t is not None:
                return _typed_unit(quantity, t)
        return _joint_unit(quantity, joint_units)
    if "objective" in parts:
        return None  # an objective name or weights
    n_idx = 0  # trailing list indices: entries of the leaf
    while n_idx < len(parts) - 1 and parts[-1 - n_idx].isdigit():
        n_idx += 1
    leaf_at = len(parts) - 1 - n_idx
    leaf, idx = parts[leaf_at], [int(i) for i in parts[leaf_at + 1 :]]
    # the joint an entry names: waypoints.<k>.<joint>, otherwise <field>.<joint>
    joint = (idx[1] if len(idx) == 2 else None) if leaf == "waypoints" else (idx or [None])[0]
    if leaf in _GAIN:
        stiff, ct = _GAIN[leaf]
        law = None
        if "track" in parts:
            law = "computed_torque"  # the feedforward tracking check uses computed torque
        elif spec is not None:
            node: Any = spec
            for k in parts[:leaf_at]:
                node = node.get(k, {}) if isinstance(node, Mapping) else {}
            law = node.get("type") if isinstance(node, Mapping) else None
        if law == "computed_torque":
            return ct
        if law in ("pd", "gravity_pd"):
            return _joint_unit(stiff, joint_units, joint)
        return f"{_joint_unit(stiff, joint_units, joint)} (PD) or {ct} (computed torque)"
    if leaf in _JOINT_FIELDS:
        return _joint_unit(_JOINT_FIELDS[leaf], joint_units, joint)
    return SPEC_UNITS.get(leaf)


def parameter_label(
    dotted: str,
    *,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> str:
    """Axis label of a swept spec field: ``"task.solve.T"`` -> ``"task.solve.T [s]"``."""
    unit = parameter_unit(dotted, joint_units=joint_units, spec=spec, joint_types=joint_types)
    return f"{dotted} [{unit}]" if unit else dotted


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def format_value(v, unit: str | None = None) -> str:
    """Short text of a spec value: numbers to 4 significant digits, lists as [a, b],
    tables as {k: v}, booleans as true/false, None as "(not set)"; ``unit`` follows numbers."""

    def fmt(x) -> str:
        if isinstance(x, bool):
            return "true" if x else "false"
        if _is_number(x):
            x = float(x) + 0.0 if isinstance(x, (float, np.floating)) else int(x)  # no -0.0
            if isinstance(x, float):
                return f"{x:.1f}" if x.is_integer() and abs(x) < 1e6 else f"{x:.4g}"
            return str(x)
        if isinstance(x, (list, tuple, np.ndarray)):
            return "[" + ", ".join(fmt(y) for y in x) + "]"
        if isinstance(x, Mapping):
            return "{" + ", ".join(f"{k}: {fmt(y)}" for k, y in x.items()) + "}"
        if x is None:
            return "(not set)"
        return str(x)

    def numeric(x) -> bool:
        if isinstance(x, (list, tuple, np.ndarray)):
            return len(x) > 0 and all(numeric(y) for y in x)
        return _is_number(x)

    s = fmt(v)
    return f"{s} {unit}" if unit and numeric(v) else s


def case_title(
    parameters: Mapping,
    *,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> str:
    """One line naming a sweep case, e.g. ``"task.solve.T = 1.5 s, model.payload_mass = 2.0 kg"``
    (for the ``subtitle=`` of the per-case plots); units as :func:`parameter_unit`."""
    kw = dict(joint_units=joint_units, spec=spec, joint_types=joint_types)
    return ", ".join(
        f"{k} = {format_value(v, parameter_unit(k, **kw))}" for k, v in parameters.items()
    )


# ---------------------------------------------------------------------------- sweeps
def _order(values: list) -> list[tuple[str, Any]]:
    """Distinct (text, value) pairs of ``values``: numbers sorted numerically, otherwise in order of
    first appearance, "(not set)" last."""
    seen: dict[str, Any] = {}
    for v in values:
        seen.setdefault(format_value(v), v)
    items = list(seen.items())
    if all(_is_number(v) for _, v in items if v is not None):
        items.sort(key=lambda kv: (kv[1] is None, float(kv[1]) if kv[1] is not None else 0.0))
    else:
        items.sort(key=lambda kv: kv[1] is None)
    return items


#: At most this many lines share one sweep panel; more groups get one panel per value of a key.
MAX_LINES = 10
_LEGEND_W = 3.2  # [in] legend entries wider than this wrap
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "*")  # of a sweep's lines


def _wrap_entries(fig: Figure, labels: list[str], width_in: float, renderer) -> list[str]:
    """Legend entries "k = v, k2 = v2" one item a line (all of them alike) when any is wider
    than ``width_in``; an item still too wide wraps between words."""
    t = fig.text(0, 0, "\n".join(labels), fontsize="small")
    wide = _extent(t, renderer)[0] > width_in
    t.remove()
    if not wide:
        return labels
    out = []
    for label in labels:
        head, _, meaning = label.partition("\n")  # a second line says what the value means
        items = [_wrap(fig, item, width_in, "small", renderer) for item in head.split(", ")]
        out.append("\n".join(items + ([meaning] if meaning else [])))
    return out


def _fit_xticks(ax, texts: list[str], width_in: float, renderer) -> None:
    """Categorical x ticks ``texts`` on an axes ``width_in`` wide, legible: horizontal when
    they fit their slot (wrapped between ", "-separated items or words if needed), else
    vertical; when even vertical ones would touch, only every k-th is labelled."""
    n = len(texts)
    ax.set_xticks(np.arange(n))
    ax.set_xlim(-0.5, n - 0.5)
    slot = width_in / max(n, 1)
    gap = 0.08  # [in] between neighbouring labels

    def widths(labels: list[str]) -> list[float]:
        ax.set_xticklabels(labels)
        return [_extent(t, renderer)[0] for t in ax.get_xticklabels()]

    w = widths(texts)
    if max(w) + gap <= slot:
        return
    wrapped = [
        _wrap_items(t, max(6, int(len(t) * (slot - gap) / wt)) if wt + gap > slot else len(t))
        for t, wt in zip(texts, w)
    ]
    if max(t.count("\n") for t in wrapped) < 3 and max(widths(wrapped)) + gap <= slot:
        return
    ax.set_xticklabels(texts, rotation=90, ha="center", va="top")
    thick = max(_extent(t, renderer)[0] for t in ax.get_xticklabels())  # rotated: line height
    k = max(1, math.ceil((thick + gap) / slot))
    if k > 1:  # label every k-th tick (the rest stay as unlabelled ticks)
        ax.set_xticklabels(
            [t if i % k == 0 else "" for i, t in enumerate(texts)], rotation=90, ha="center"
        )


def plot_sweep(
    rows: Sequence[dict],
    parameter: str | Sequence[str],
    path: str | os.PathLike | None = None,
    *,
    value: str = "cost",
    value_label: str | None = None,
    title: str | None = None,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> Figure:
    """Cost (or another ``value`` column) against the swept parameter(s).

    ``rows`` are case summaries: dicts with the parameter keys, ``status`` ("ok" or not),
    ``value`` (a number, or None for a failed case) and optionally ``"value_label"`` (what
    the value means in that row, e.g. the objective's cost label: when the rows disagree
    the y label is plain ``value``). Parameter values may be numbers, strings, booleans,
    lists or tables.

    * x is the first parameter whose values are all numbers (a numeric axis, lines), else
      the first parameter (categorical ticks, markers; the ticks wrap or turn vertical so
      that none overlap).
    * The other parameters' value combinations are groups: one line (or marker set, side
      by side on a categorical x) per combination, legend entries like
      ``"model.params.m2 = 1.5 kg, task.solve.T = 2.0 s"``, values in numeric order.
    * More than :data:`MAX_LINES` groups: one panel per value of the grouping parameter
      with the most values (shared axes), the remaining combinations as lines.

    Failed cases (status not "ok", or no finite value) are × at the bottom of the axes,
    at their x, labelled "failed". ``joint_units``, ``spec`` and ``joint_types`` refine
    units (:func:`parameter_unit`).
    """
    params = [parameter] if isinstance(parameter, str) else list(parameter)
    if not params or not all(isinstance(p, str) for p in params):
        raise ValueError(
            f"plot_sweep: parameter must be a dotted path or a list of them, got {parameter!r}"
        )
    if len(set(params)) != len(params):
        raise ValueError(f"plot_sweep: parameter names a key twice: {params}")
    if not rows:
        raise ValueError("plot_sweep: rows is empty (no case summaries to plot)")
    if not all(isinstance(r, Mapping) for r in rows):
        raise ValueError("plot_sweep: rows must be dicts (case summaries)")
    if joint_types is None:
        joint_types = joint_types_of((spec or {}).get("model"))
    unit_kw = dict(joint_units=joint_units, spec=spec, joint_types=joint_types)
    units = {p: parameter_unit(p, **unit_kw) for p in params}

    def y_of(r) -> float:
        v = r.get(value)
        return float(v) if _is_number(v) and math.isfinite(v) else math.nan

    numeric = [p for p in params if all(_is_number(r.get(p)) for r in rows)]
    numeric_x = bool(numeric)
    # each key's distinct values in order, as (text, value), and each row's index into them
    order_of = {p: _order([r.get(p) for r in rows]) for p in params}
    at = {}
    for p in params:
        index = {t: i for i, (t, _) in enumerate(order_of[p])}
        at[p] = [index[format_value(r.get(p))] for r in rows]

    def n_groups(xk: str) -> int:
        return len({tuple(at[k][i] for k in params if k != xk) for i in range(len(rows))})

    xkey = numeric[0] if numeric else params[0]
    panel_key = None
    if n_groups(xkey) > MAX_LINES:
        # another numeric key on x when that leaves few enough lines, else small multiples
        swap = [p for p in numeric[1:] if n_groups(p) <= MAX_LINES]
        if swap:
            xkey = swap[0]
        else:
            others = [p for p in params if p != xkey]
            panel_key = max(others, key=lambda k: len(order_of[k]))
    others = [p for p in params if p != xkey]
    shown = {k: [format_value(v, units[k]) for _, v in order_of[k]] for k in others}  # with units
    line_keys = [k for k in others if k != panel_key]
    line_of = [tuple(at[k][i] for k in line_keys) for i in range(len(rows))]
    lines = sorted(set(line_of))
    li_of = [lines.index(c) for c in line_of]
    pi_of = at[panel_key] if panel_key else [0] * len(rows)
    n_panels = len(shown[panel_key]) if panel_key else 1

    if numeric_x:
        x = np.array([float(r.get(xkey)) for r in rows])
        cats = None
    else:
        cats = [t for t, _ in order_of[xkey]]
        x = np.array(at[xkey], dtype=float)
    y = np.array([y_of(r) for r in rows])
    ok = np.array([r.get("status") == "ok" for r in rows]) & np.isfinite(y)
    value_labels = {r.get("value_label") for r in rows if r.get("value_label")}

    ncol = min(math.ceil(math.sqrt(n_panels)), 4)
    nrow = math.ceil(n_panels / ncol)
    axes_w, axes_h = (5.5, 3.6) if n_panels == 1 else (3.3, 2.3)
    fig = _new_figure(7, 4.5)
    grid = fig.subplots(nrow, ncol, sharex=True, sharey=True, squeeze=False)
    panels = list(grid.ravel()[:n_panels])
    for ax in grid.ravel()[n_panels:]:
        ax.set_visible(False)
    r = fig.canvas.get_renderer()
    L = len(lines)
    dodge = 0.0 if numeric_x or L == 1 else min(0.15, 0.6 / L)
    handles, labels = [], []
    for li, combo in enumerate(lines):
        color, ls = _style(li)
        ms = 5.0 if L == 1 else 8.0 - 4.0 * li / (L - 1)  # lines that coincide stay visible
        mark = None
        for pi, ax in enumerate(panels):
            sel = np.array([a == li and b == pi for a, b in zip(li_of, pi_of)])
            if not sel.any():
                continue
            bottom = blended_transform_factory(ax.transData, ax.transAxes)
            xg = x[sel] + (li - (L - 1) / 2) * dodge
            order = np.argsort(xg, kind="stable")
            xg, yg, okg = xg[order], y[sel][order], ok[sel][order]
            (ln,) = ax.plot(
                xg[okg],
                yg[okg],
                _MARKERS[li % len(_MARKERS)],
                ls=ls if numeric_x else "",
                lw=1.5,
                color=color,
                ms=ms,
            )
            if mark is None or (okg.any() and not len(mark.get_xdata())):
                mark = ln  # the legend shows a line with points if there is one
            if (~okg).any():
                ax.plot(
                    xg[~okg],
                    np.full((~okg).sum(), 0.04),
                    "x",
                    color="C3" if L == 1 else color,
                    ms=9,
                    mew=2,
                    transform=bottom,
                    clip_on=False,
                )
        if line_keys:
            label = ", ".join(f"{k} = {shown[k][c]}" for k, c in zip(line_keys, combo))
        else:
            label = value
        meaning = {rows[i].get("value_label") for i in range(len(rows)) if li_of[i] == li}
        if len(value_labels) > 1 and len(meaning) == 1 and None not in meaning:
            label += f"\n({meaning.pop()})"  # what the value means differs between groups
        has_ok = bool(ok[np.array(li_of) == li].any())
        if has_ok or L > 1:  # (with nothing but failed cases the "failed" entry says it)
            handles.append(mark)
            labels.append(label)
    if line_keys:
        labels = _wrap_entries(fig, labels, _LEGEND_W, r)
    if (~ok).any():
        handles.append(
            Line2D([], [], ls="", marker="x", color="C3" if L == 1 else "k", ms=9, mew=2)
        )
        labels.append(f"{FAILED_LABEL} ({int((~ok).sum())})")
    if len(value_labels) > 1:
        ylabel = value
    elif value_labels:
        ylabel = next(iter(value_labels))
    else:
        ylabel = value_label or value
    xlabel = parameter_label(xkey, **unit_kw)
    for pi, ax in enumerate(panels):
        ax.grid(True, alpha=0.3)
        if panel_key:
            ax.set_title(f"{panel_key} = {shown[panel_key][pi]}", fontsize="medium")
        if pi % ncol == 0:  # the first column shows the y label
            ax.set_ylabel(ylabel)
    for ax in _x_axis_below(panels, ncol, xlabel):
        if cats is not None:
            _fit_xticks(ax, cats, axes_w, r)
    first = panels[0]
    if not ok.any():
        first.set_yticks([])
        first.text(
            0.5, 0.5, "every case failed", transform=first.transAxes, ha="center", color="C3"
        )
    elif (~ok).any():  # room for the failed marks at the bottom
        lo, hi = np.min(y[ok]), np.max(y[ok])
        span = hi - lo if hi > lo else max(abs(hi), 1.0) * 0.1
        first.set_ylim(lo - 0.15 * span, hi + 0.08 * span)
    default = f"{value} against {xkey}"
    if panel_key:
        default += f", one panel per {panel_key}"
    _arrange(
        fig,
        grid,
        axes_w=axes_w,
        axes_h=axes_h,
        title=_titles(title, default),
        legend=(handles, labels),
        legend_at="right",
    )
    if path is not None:
        save_figure(fig, path)
    return fig
