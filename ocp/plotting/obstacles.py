"""Obstacles and link collision bodies drawn into the arm figure (:func:`plot_arm`'s
``collisions=``): spheres, boxes and half-spaces, and the link spheres and capsules at the
sample of least clearance."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon

from ocp.collocation.collisions import AvoidCollisions
from ocp.collocation.obstacles import Box, HalfSpace, Sphere, obstacle_distances

if TYPE_CHECKING:
    from models.dynamics import Dynamics

OBSTACLE_COLOR = (0.85, 0.45, 0.1)
BODY_COLOR = (0.1, 0.6, 0.3)


def world_bodies(dyn: Dynamics, collisions: AvoidCollisions, q: np.ndarray, p: Any = None):
    """The link bodies at the samples ``q`` (M, n): a list of (kind, points (M, k, 3) [m],
    radius [m]), k = 1 for a sphere and 2 for a capsule's ends."""
    geo = collisions.bodies(dyn, "plot_arm: collisions")
    poses = {link: dyn.frame_pose(link, q, p=p) for link in geo.links}
    out = []
    for b in geo.bodies:
        T = poses[b.link]
        local = [b.center] if hasattr(b, "center") else [b.a, b.b]
        pts = np.stack([T[:, :3, :3] @ c + T[:, :3, 3] for c in local], axis=1)
        out.append(("sphere" if len(local) == 1 else "capsule", pts, b.radius))
    return out


def least_clearance(bodies: list, obstacles: tuple) -> tuple[int, float]:
    """(sample, clearance [m]) of the least body–obstacle distance over the samples (0, inf
    without obstacles); a capsule is measured at 11 points of its axis."""
    M = bodies[0][1].shape[0]
    best = np.full(M, np.inf)
    for kind, pts, r in bodies:
        if kind == "capsule":
            s = np.linspace(0.0, 1.0, 11)[None, :, None]
            pts = pts[:, :1] + s * (pts[:, 1:] - pts[:, :1])
        for o in obstacles:
            d = obstacle_distances(o, pts.reshape(-1, 3), np.full(pts.shape[0] * pts.shape[1], r))
            best = np.minimum(best, d.reshape(M, -1).min(axis=1))
    k = int(np.argmin(best))
    return k, float(best[k])


def _sphere_mesh(c: np.ndarray, r: float, n: int = 12):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2 + 1))
    return (
        c[0] + r * np.cos(u) * np.sin(v),
        c[1] + r * np.sin(u) * np.sin(v),
        c[2] + r * np.cos(v),
    )


def _box_corners(o: Box) -> np.ndarray:
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    return o.center + (signs * o.half_extents) @ o.rotation.T


_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def draw(
    ax, dyn: Dynamics, traj, collisions: AvoidCollisions, planar: bool, bounds: np.ndarray, p=None
):
    """Draw the obstacles and the link bodies at the least-clearance sample into ``ax``;
    returns (handles, labels) for the legend and the (k, 3) points [m] that must be in view.
    ``bounds`` (2, 3) are the lower and upper corners of the arm's drawing [m]."""
    handles: list = []
    labels: list = []
    seen: list = []
    lo, hi = bounds
    for o in collisions.obstacles:
        name = type(o).__name__
        if isinstance(o, Sphere):
            if planar:
                ax.add_patch(Circle(o.center[:2], o.radius, color=OBSTACLE_COLOR, alpha=0.35))
            else:
                ax.plot_wireframe(*_sphere_mesh(o.center, o.radius), color=OBSTACLE_COLOR, lw=0.5)
            seen += [o.center - o.radius, o.center + o.radius]
        elif isinstance(o, Box):
            c = _box_corners(o)
            if planar:
                xy = c[:, :2]
                hull = xy[np.argsort(np.arctan2(*(xy - xy.mean(0)).T[::-1]))]
                ax.add_patch(Polygon(hull, color=OBSTACLE_COLOR, alpha=0.35))
            else:
                for a, b in _EDGES:
                    ax.plot(*c[[a, b]].T, color=OBSTACLE_COLOR, lw=1)
            seen += list(c)
        else:
            _half_space(ax, o, planar, lo, hi)
        if name not in [lb.split(" ")[0] for lb in labels]:
            handles.append(Line2D([], [], color=OBSTACLE_COLOR, lw=4, alpha=0.5))
            labels.append(f"{name} obstacle")
    bodies = world_bodies(dyn, collisions, traj.q, p)
    k, gap = least_clearance(bodies, collisions.obstacles)
    for kind, pts, r in bodies:
        if kind == "capsule":
            ax.plot(*pts[k][:, : 2 if planar else 3].T, color=BODY_COLOR, lw=2)
        for c in pts[k]:
            if planar:
                ax.add_patch(Circle(c[:2], r, fill=False, color=BODY_COLOR, lw=1))
            else:
                ax.plot_wireframe(*_sphere_mesh(c, r, 8), color=BODY_COLOR, lw=0.4)
    handles.append(Line2D([], [], color=BODY_COLOR, lw=2))
    clearance = f", least clearance {gap * 1000:.1f} mm" if np.isfinite(gap) else ""
    labels.append(f"link bodies at t = {traj.t[k]:.2f} s{clearance}")
    return handles, labels, np.array(seen).reshape(-1, 3)


def _half_space(ax, o: HalfSpace, planar: bool, lo: np.ndarray, hi: np.ndarray) -> None:
    """The plane n·x = offset across the drawing's bounds (a line for a planar arm)."""
    n, off = o.normal, o.offset
    span = np.maximum(hi - lo, 0.2)
    lo, hi = lo - 0.1 * span, hi + 0.1 * span
    if planar:
        t = np.array([-n[1], n[0]])
        if np.linalg.norm(t) < 1e-9:
            return  # the plane is parallel to the drawing plane
        x0 = n[:2] * (off - n[2] * 0.0) / max(float(n[:2] @ n[:2]), 1e-12)
        L = float(np.linalg.norm(hi[:2] - lo[:2]))
        seg = np.array([x0 - L * t, x0 + L * t])
        ax.plot(*seg.T, color=OBSTACLE_COLOR, lw=3, alpha=0.6)
        return
    k = int(np.argmax(np.abs(n)))  # solve the plane for its dominant axis
    a, b = [i for i in range(3) if i != k]
    A, B = np.meshgrid(np.linspace(lo[a], hi[a], 2), np.linspace(lo[b], hi[b], 2))
    X = np.zeros((3, *A.shape))
    X[a], X[b] = A, B
    X[k] = (off - n[a] * A - n[b] * B) / n[k]
    ax.plot_surface(*X, color=OBSTACLE_COLOR, alpha=0.25, linewidth=0)


__all__ = ["draw", "least_clearance", "world_bodies"]
