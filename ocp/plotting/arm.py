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


def plot_arm(
    dyn: Dynamics,
    traj: Trajectory,
    path: str | os.PathLike | None = None,
    *,
    n_frames: int = 12,
    title: str | None = None,
    subtitle: str | None = None,
    p: Any = None,
    collisions: Any = None,
) -> Figure:
    """Stroboscopic drawing of the arm along ``traj``: planar (x-y) when every joint origin
    stays in one z plane, a 3-D stick figure otherwise.

    The poses are drawn later ones darker, prismatic joints' travel dotted; the tool path
    goes through every sample of ``traj`` (one batched kinematics call). The legend sits
    right of the axes.

    Parameters
    ----------
    dyn : models.Dynamics
        The derived model (from :func:`models.derive`), n joints.
    traj : Trajectory
        The motion; its ``q`` (N, n) [rad or m per joint] is drawn.
    path : path-like, optional
        Where to write the figure as PNG.
    n_frames : int
        How many poses to draw (evenly spaced samples, at most N).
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
    if not (isinstance(n_frames, (int, np.integer)) and n_frames >= 1):
        raise InputError.broken("plot_arm: n_frames", n_frames, "must be a positive integer")
    from ocp.collocation.collisions import AvoidCollisions

    if collisions is not None and not isinstance(collisions, AvoidCollisions):
        raise InputError.wrong_type("plot_arm: collisions", collisions, "an ocp.AvoidCollisions")
    idx, pts, tool_path, planar = _poses(dyn, traj, n_frames, p)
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
    if collisions is not None:
        from ocp.plotting import obstacles

        bounds = np.array([box.min(axis=0), box.max(axis=0)])
        more_h, more_l, seen = obstacles.draw(ax, dyn, traj, collisions, planar, bounds, p)
        handles += more_h
        labels += more_l
        box = np.concatenate([box, seen])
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
    _layout(
        fig,
        [ax],
        nrow=1,
        ncol=1,
        axes_w=5.0 if planar else 5.5,
        axes_h=5.0 if planar else 5.5,
        title=_titles(title, f"{dyn.name}: {len(idx)} poses"),
        subtitle=subtitle,
        legend=(handles, labels),
        legend_at="right",
        anchor=ax,
    )
    if path is not None:
        save_figure(fig, path)
    return fig
