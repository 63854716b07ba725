"""Path constraints of an optimal-control :class:`~ocp.Problem` as small value objects.

A constraint acts at one time, given either as ``t`` [s] (fixed horizons only) or as a
``fraction`` of the horizon in [0, 1], or (``ToolBox`` only) over the whole path when both
are omitted. Between mesh points the constraint is imposed on the method's own collocation
polynomial, so it holds exactly at that time. Shapes are checked here; the checks that need
the robot (joint count, names, limits) happen in :class:`~ocp.Problem`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


def _vec(cls: str, field: str, value: Any, size: int | None = None, *, allow_inf=False):
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{cls}: {field} must be numeric, got {value!r}") from None
    if size is not None and a.shape != (size,):
        raise ValueError(f"{cls}: {field} must have shape ({size},), got {a.shape}")
    if a.size == 0:
        raise ValueError(f"{cls}: {field} must not be empty")
    bad = np.isnan(a) | (~np.isfinite(a) if not allow_inf else np.zeros(a.shape, bool))
    if bad.any():
        raise ValueError(
            f"{cls}: {field} must be finite, got {a[bad][0]} at index {np.flatnonzero(bad)[0]}"
        )
    a.setflags(write=False)
    return a


def _when(cls: str, t, fraction, *, allow_none: bool) -> tuple[float | None, float | None]:
    if t is not None and fraction is not None:
        raise ValueError(f"{cls}: give t or fraction, not both")
    if t is None and fraction is None:
        if allow_none:
            return None, None
        raise ValueError(f"{cls}: give the time t [s] or the fraction of the horizon (0..1)")
    if t is not None:
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise ValueError(f"{cls}: t must be a number [s], got {t!r}") from None
        if not np.isfinite(t) or t < 0:
            raise ValueError(f"{cls}: t must be finite and >= 0, got {t}")
        return t, None
    try:
        fraction = float(fraction)
    except (TypeError, ValueError):
        raise ValueError(f"{cls}: fraction must be a number in [0, 1], got {fraction!r}") from None
    if not (0.0 <= fraction <= 1.0):
        raise ValueError(f"{cls}: fraction must lie in [0, 1], got {fraction}")
    return None, fraction


@dataclass(frozen=True, eq=False)
class Waypoint:
    """Pass through joint positions ``q`` at time ``t`` [s] or at ``fraction`` of T.

    ``joints`` (names or indices) restricts the constraint to some joints; ``q`` then lists
    their values in that order. Otherwise q has one entry per joint.
    """

    q: Any
    t: float | None = None
    fraction: float | None = None
    joints: tuple | None = None

    def __post_init__(self):
        t, f = _when("Waypoint", self.t, self.fraction, allow_none=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "fraction", f)
        object.__setattr__(self, "q", _vec("Waypoint", "q", self.q))
        if self.joints is not None:
            joints = (self.joints,) if isinstance(self.joints, (str, int)) else tuple(self.joints)
            if len(joints) != self.q.size:
                raise ValueError(
                    f"Waypoint: joints has {len(joints)} entries but q has {self.q.size} values"
                )
            if len(set(joints)) != len(joints):
                raise ValueError(f"Waypoint: joints must not repeat, got {list(joints)}")
            for j in joints:
                if not isinstance(j, (str, int, np.integer)) or isinstance(j, bool):
                    raise ValueError(f"Waypoint: joints must be names or indices, got {j!r}")
            object.__setattr__(self, "joints", joints)


@dataclass(frozen=True, eq=False)
class ToolPosition:
    """Tool-frame origin at world position ``target`` (3,) [m] at ``t`` or ``fraction``."""

    target: Any
    t: float | None = None
    fraction: float | None = None

    def __post_init__(self):
        t, f = _when("ToolPosition", self.t, self.fraction, allow_none=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "fraction", f)
        object.__setattr__(self, "target", _vec("ToolPosition", "target", self.target, 3))


@dataclass(frozen=True, eq=False)
class ToolBox:
    """Tool-frame origin inside the world box ``lower`` <= p <= ``upper`` (3,) [m].

    At ``t`` or ``fraction`` when given, otherwise at every collocation point of the path.
    Entries may be ±inf to leave an axis free.
    """

    lower: Any
    upper: Any
    t: float | None = None
    fraction: float | None = None

    def __post_init__(self):
        t, f = _when("ToolBox", self.t, self.fraction, allow_none=True)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "fraction", f)
        lo = _vec("ToolBox", "lower", self.lower, 3, allow_inf=True)
        up = _vec("ToolBox", "upper", self.upper, 3, allow_inf=True)
        if np.any(lo > up):
            i = int(np.flatnonzero(lo > up)[0])
            raise ValueError(f"ToolBox: lower[{i}] = {lo[i]} exceeds upper[{i}] = {up[i]}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", up)

    @property
    def whole_path(self) -> bool:
        return self.t is None and self.fraction is None


CONSTRAINTS = (Waypoint, ToolPosition, ToolBox)

__all__ = ["CONSTRAINTS", "ToolBox", "ToolPosition", "Waypoint"]
