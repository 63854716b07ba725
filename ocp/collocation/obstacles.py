"""Obstacles: spheres, boxes and half-spaces fixed in the world, their numbers as the NLP
takes them, and their exact signed distances to spheres in numpy (plots, reports).

    ball = ocp.Sphere([0.45, 0.1, 0.3], 0.15)
    crate = ocp.Box([0.4, -0.3, 0.1], [0.1, 0.1, 0.1], rotation=R)
    table = ocp.HalfSpace([0, 0, 1], 0.0)  # the solid is z <= 0

:class:`ocp.AvoidCollisions` (:mod:`ocp.collocation.collisions`) keeps link bodies clear
of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from models.validation import finite_number, positive
from ocp.collocation.targets import _frozen, _matrix, _rotation, _unit


def _point(cls: str, field: str, value: Any) -> np.ndarray:
    return _frozen(_matrix(cls, field, value, (3,)))


@dataclass(frozen=True, eq=False)
class Sphere:
    """A spherical obstacle.

    Parameters
    ----------
    center : array_like, shape (3,)
        World centre [m].
    radius : float
        Radius [m], > 0.
    """

    center: Any
    radius: float

    def __post_init__(self):
        object.__setattr__(self, "center", _point("Sphere", "center", self.center))
        object.__setattr__(self, "radius", positive("Sphere: radius", self.radius))


@dataclass(frozen=True, eq=False)
class Box:
    """A box obstacle.

    Parameters
    ----------
    center : array_like, shape (3,)
        World centre [m].
    half_extents : array_like, shape (3,)
        Half its edge lengths along its own axes [m], each > 0.
    rotation : array_like, shape (3, 3), or None
        World rotation of the box's axes (columns); None for the world axes.
    """

    center: Any
    half_extents: Any
    rotation: Any = None

    def __post_init__(self):
        object.__setattr__(self, "center", _point("Box", "center", self.center))
        h = _matrix("Box", "half_extents", self.half_extents, (3,))
        for i, v in enumerate(h):
            positive(f"Box: half_extents[{i}]", v)
        object.__setattr__(self, "half_extents", _frozen(h))
        R = np.eye(3) if self.rotation is None else self.rotation
        R = _rotation("Box", "rotation", _matrix("Box", "rotation", R, (3, 3)))
        object.__setattr__(self, "rotation", _frozen(R))


@dataclass(frozen=True, eq=False)
class HalfSpace:
    """A half-space obstacle: the solid {x : normal·x <= offset} (a table, a wall, a floor).

    Parameters
    ----------
    normal : array_like, shape (3,)
        Outward normal (pointing into free space), non-zero; it is normalised.
    offset : float
        normal·x on the surface [m] (e.g. the table height for normal +z).
    """

    normal: Any
    offset: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "normal", _unit("HalfSpace", "normal", self.normal))
        object.__setattr__(self, "offset", finite_number("HalfSpace: offset", self.offset))


OBSTACLES = (Sphere, Box, HalfSpace)


def obstacle_parameters(o: Any) -> np.ndarray:
    """The numbers of an obstacle, as the NLP takes them: a sphere [c (3), r], a box
    [c (3), h (3), R (9, column-major)], a half-space [n (3), offset]."""
    if isinstance(o, Sphere):
        return np.concatenate([o.center, [o.radius]])
    if isinstance(o, Box):
        return np.concatenate([o.center, o.half_extents, o.rotation.flatten(order="F")])
    return np.concatenate([o.normal, [o.offset]])


def obstacle_distances(obstacle: Any, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Exact signed distances [m] of spheres to an obstacle, in numpy (plots, reports).

    Parameters
    ----------
    obstacle : Sphere, Box or HalfSpace
        The obstacle.
    centers : ndarray, shape (M, 3)
        World centres [m].
    radii : ndarray, shape (M,)
        Radii [m].

    Returns
    -------
    ndarray, shape (M,)
        Signed distances [m] (negative: penetration depth).
    """
    c = np.asarray(centers, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    if isinstance(obstacle, Sphere):
        return np.linalg.norm(c - obstacle.center, axis=1) - obstacle.radius - r
    if isinstance(obstacle, HalfSpace):
        return c @ obstacle.normal - obstacle.offset - r
    p = (c - obstacle.center) @ obstacle.rotation
    gap = np.abs(p) - obstacle.half_extents
    outside = np.linalg.norm(np.maximum(gap, 0.0), axis=1)
    return outside + np.minimum(gap.max(axis=1), 0.0) - r


__all__ = [
    "OBSTACLES",
    "Box",
    "HalfSpace",
    "Sphere",
    "obstacle_distances",
    "obstacle_parameters",
]
