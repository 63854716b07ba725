"""Stroboscopic drawings of an arm's motion: :func:`plot_arm`."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from models.errors import InputError
from ocp.plotting.figures import (
    _check_text,
    _check_traj,
    _layout,
    _new_figure,
    _titles,
    save_figure,
)
from ocp.trajectory import Trajectory

if TYPE_CHECKING:
    from models.dynamics import Dynamics


def _poses(dyn: Dynamics, traj: Trajectory, n_frames: int, p: Any):
    """The drawn samples ``idx`` (K,), their stick figures (K, n + 2, 3) [m] (base, joint
    origins, tool), the tool path (N, 3) [m] at every sample, and whether the motion stays in
    one z plane."""
    idx = np.unique(
        np.linspace(0, traj.n_samples - 1, min(n_frames, traj.n_samples)).round().astype(int)
    )
    frames = dyn.forward_kinematics(traj.q[idx], p=p)  # (K, n, 4, 4)
    tool_path = dyn.tool_pose(traj.q, p=p)[:, :3, 3]  # (N, 3): every sample
    pts = np.concatenate(
        [np.zeros((len(idx), 1, 3)), frames[:, :, :3, 3], tool_path[idx, None, :]], axis=1
    )
    stride = max(1, traj.n_samples // 200)
    all_pts = dyn.forward_kinematics(traj.q[::stride], p=p)[:, :, :3, 3]
    z = np.concatenate([all_pts[..., 2].ravel(), tool_path[:, 2], [0.0]])
    return idx, pts, tool_path, bool(np.ptp(z) < 1e-9)


def _draw(ax, pts, idx, t, tool_path, sliding, dims, colors, marker_size) -> list:
    """The poses (each in its colour), the prismatic rails and the tool path on ``ax``;
    the handles of the poses."""
    handles = []
    for k, color in enumerate(colors):
        for i in range(pts.shape[1] - 1):
            seg = pts[k, i : i + 2, dims].T
            rail = sliding[i]
            (ln,) = ax.plot(
                *seg, ":" if rail else "-", color="0.5" if rail else color, lw=1 if rail else 2.2
            )
            if i == pts.shape[1] - 2:
                handles.append(ln)
        ax.plot(*pts[k, 1:-1, dims].T, "o", color=color, ms=marker_size)
        ax.plot(*pts[k, -1:, dims].T, "s", color=color, ms=marker_size + 1)  # the tool
    ax.plot(*tool_path[:, dims].T, "--", color="C3", lw=1.1)
    return handles


def _equal_box(ax, box: np.ndarray, dims3: bool) -> None:
    """Equal scales on every axis around ``box`` (M, 3) [m]."""
    lo, hi = box.min(axis=0), box.max(axis=0)
    mid, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-3) * 1.05
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    if dims3:
        ax.set_zlim(mid[2] - half, mid[2] + half)
        ax.set_box_aspect((1, 1, 1))
    else:
        ax.set_aspect("equal", adjustable="box")


def plot_arm(
    dyn: Dynamics,
    traj: Trajectory,
    path: str | os.PathLike | None = None,
    *,
    n_frames: int | None = None,
    title: str | None = None,
    subtitle: str | None = None,
    p: Any = None,
    collisions: Any = None,
) -> Figure:
    """The arm along ``traj``: a few poses, each in its own colour and labelled with its
    time, and the tool path through every sample (one batched kinematics call).

    A planar arm (every joint origin in one z plane) is drawn in x-y; a spatial one in two
    views, a 3-D perspective and the top view (x-y), both at equal scales. Prismatic
    joints' travel is dotted, the tool a square. The legend sits above the axes.

    Parameters
    ----------
    dyn : models.Dynamics
        The derived model (from :func:`models.derive`), n joints.
    traj : Trajectory
        The motion; its ``q`` (N, n) [rad or m per joint] is drawn.
    path : path-like, optional
        Where to write the figure as PNG.
    n_frames : int or None
        How many poses to draw (evenly spaced samples, at most N); default 12 for a planar
        arm and 4 for a spatial one, whose poses would tangle.
    title : str, optional
        Replaces the default title ("<model>: <k> poses").
    subtitle : str, optional
        A second title line, e.g. the case parameters (:func:`case_title`).
    p : array-like, optional
        The model's parameters, if it has any.
    collisions : ocp.AvoidCollisions, optional
        Draws its obstacles (spheres, boxes, the plane of a half-space) and the link
        spheres and capsules at the sample of least clearance to them (the legend gives
        that time and the clearance [m]).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (also written to ``path`` when given); axes in m.
    """
    from matplotlib import colormaps

    from models.dynamics import Dynamics

    fn = "plot_arm"
    if not isinstance(dyn, Dynamics):
        raise InputError.not_dynamics("plot_arm: dyn", dyn)
    traj = _check_traj(fn, traj)
    title, subtitle = _check_text(fn, "title", title), _check_text(fn, "subtitle", subtitle)
    if traj.q is None:
        raise InputError.of("plot_arm", "traj", "the trajectory has no q", traj, "must have q")
    if traj.n_dof != dyn.n_dof:
        raise InputError.of(
            "plot_arm",
            "traj",
            f"trajectory has {traj.n_dof} joints, the model {dyn.n_dof}",
            traj.n_dof,
            f"must have the model's {dyn.n_dof} joints",
        )
    if n_frames is not None and not (
        isinstance(n_frames, (int, np.integer)) and not isinstance(n_frames, bool) and n_frames >= 1
    ):
        raise InputError.broken("plot_arm: n_frames", n_frames, "must be a positive integer")
    from ocp.collocation.collisions import AvoidCollisions

    if collisions is not None and not isinstance(collisions, AvoidCollisions):
        raise InputError.wrong_type("plot_arm: collisions", collisions, "an ocp.AvoidCollisions")
    idx, pts, tool_path, planar = _poses(dyn, traj, 12 if n_frames is None else n_frames, p)
    if n_frames is None and not planar and len(idx) > 4:  # a spatial arm: 4 poses
        keep = np.unique(np.linspace(0, len(idx) - 1, 4).round().astype(int))
        idx, pts = idx[keep], pts[keep]
    cmap = colormaps["viridis"]
    colors = [cmap(0.85 * k / max(len(idx) - 1, 1)) for k in range(len(idx))]
    # segment i ends at link i's frame; it slides when joint i is prismatic (drawn as a rail)
    sliding = [j.type == "prismatic" for j in dyn.robot.joints] + [False]
    box = np.concatenate([pts.reshape(-1, 3), tool_path])
    extra: tuple[list, list] = ([], [])  # the obstacles' and link bodies' legend entries

    def obstacles_on(view) -> np.ndarray:
        """Draw the obstacles and link bodies on the main view; the box grown to them."""
        if collisions is None:
            return box
        from ocp.plotting import obstacles

        bounds = np.array([box.min(axis=0), box.max(axis=0)])
        more_h, more_l, seen = obstacles.draw(view, dyn, traj, collisions, planar, bounds, p)
        extra[0].extend(more_h)
        extra[1].extend(more_l)
        return np.concatenate([box, seen])

    if planar:
        fig = _new_figure(6, 6)
        ax = fig.add_subplot(1, 1, 1)
        handles = _draw(ax, pts, idx, traj.t, tool_path, sliding, slice(0, 2), colors, 3)
        obstacles_on(ax)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        axes = [ax]
    else:
        fig = _new_figure(11, 5.5)
        ax = fig.add_subplot(1, 2, 1, projection="3d")
        handles = _draw(ax, pts, idx, traj.t, tool_path, sliding, slice(0, 3), colors, 2.5)
        box = obstacles_on(ax)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.view_init(elev=25, azim=-60)
        _equal_box(ax, box, True)
        top = fig.add_subplot(1, 2, 2)
        _draw(top, pts, idx, traj.t, tool_path, sliding, slice(0, 2), colors, 3)
        top.set_xlabel("x [m]")
        top.set_ylabel("y [m]")
        top.set_title("top view (x-y)", fontsize="medium")
        top.grid(True, alpha=0.3)
        _equal_box(top, box, False)
        axes = [ax, top]
    labels = [f"t = {traj.t[i]:.2f} s" for i in idx]
    if len(handles) > 8:  # many poses: the first and the last in the legend
        handles, labels = [handles[0], handles[-1]], [labels[0], labels[-1]]
    if any(sliding):
        handles.append(Line2D([], [], ls=":", color="0.5"))
        labels.append("prismatic travel")
    handles.append(Line2D([], [], ls="--", color="C3", lw=1.1))
    labels.append(f"tool path ({traj.n_samples} samples)")
    handles += extra[0]
    labels += extra[1]
    _layout(
        fig,
        axes,
        nrow=1,
        ncol=len(axes),
        axes_w=5.0,
        axes_h=5.0,
        title=_titles(title, f"{dyn.name}: {len(idx)} poses"),
        subtitle=subtitle,
        legend=(handles, labels),
        legend_at="top",
        legend_ncol=6,
    )
    if path is not None:
        save_figure(fig, path)
    return fig
