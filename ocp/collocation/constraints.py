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

from models.errors import InputError


def _vec(
    cls: str, field: str, value: Any, size: int | None = None, *, allow_inf: bool = False
) -> np.ndarray:
    """``value`` as a read-only 1-d float array (of ``size`` entries when given)."""
    where = f"{cls}: {field}"
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(
            f"{cls}: {field} must be numeric, got {value!r}",
            field=where,
            value=value,
            rule="must be numeric",
        ) from None
    if size is not None and a.shape != (size,):
        raise InputError(
            f"{cls}: {field} must have shape ({size},), got {a.shape}",
            field=where,
            value=value,
            rule=f"must have shape ({size},)",
        )
    if a.size == 0:
        raise InputError(
            f"{cls}: {field} must not be empty", field=where, value=value, rule="must not be empty"
        )
    bad = np.isnan(a) | (~np.isfinite(a) if not allow_inf else np.zeros(a.shape, bool))
    if bad.any():
        raise InputError(
            f"{cls}: {field} must be finite, got {a[bad][0]} at index {np.flatnonzero(bad)[0]}",
            field=where,
            value=float(a[bad][0]),
            rule="must be finite",
        )
    a.setflags(write=False)
    return a


def _when(
    cls: str, t: Any, fraction: Any, *, allow_none: bool
) -> tuple[float | None, float | None]:
    """(t [s], fraction) with exactly one given (or neither, when ``allow_none``)."""
    if t is not None and fraction is not None:
        raise InputError(
            f"{cls}: give t or fraction, not both",
            field=f"{cls}: t",
            value=(t, fraction),
            rule="give t or fraction, not both",
        )
    if t is None and fraction is None:
        if allow_none:
            return None, None
        raise InputError(
            f"{cls}: give the time t [s] or the fraction of the horizon (0..1)",
            field=f"{cls}: t",
            value=None,
            rule="give t or fraction",
        )
    if t is not None:
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise InputError.broken(f"{cls}: t", t, "must be a number [s]") from None
        if not np.isfinite(t) or t < 0:
            raise InputError.broken(f"{cls}: t", t, "must be finite and >= 0", got=t)
        return t, None
    try:
        fraction = float(fraction)
    except (TypeError, ValueError):
        raise InputError.broken(
            f"{cls}: fraction", fraction, "must be a number in [0, 1]"
        ) from None
    if not (0.0 <= fraction <= 1.0):
        raise InputError.broken(f"{cls}: fraction", fraction, "must lie in [0, 1]", got=fraction)
    return None, fraction


@dataclass(frozen=True, eq=False)
class Waypoint:
    """Pass through joint positions ``q`` at time ``t`` [s] or at ``fraction`` of T.

    Parameters
    ----------
    q : array_like, shape (n,) or (len(joints),)
        Joint positions [rad or m].
    t : float or None
        Time [s] (fixed horizons only); give t or fraction.
    fraction : float or None
        Fraction of the horizon in [0, 1].
    joints : sequence of str or int, or None
        Names or indices restricting the constraint to some joints; ``q`` then lists their
        values in that order. Otherwise q has one entry per joint.

    Examples
    --------
    >>> ocp.Waypoint([0.5, 0.2], t=1.0)
    >>> ocp.Waypoint([0.5], fraction=0.5, joints=["joint1"])  # one joint of a 2R arm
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
                raise InputError(
                    f"Waypoint: joints has {len(joints)} entries but q has {self.q.size} values",
                    field="Waypoint: joints",
                    value=joints,
                    rule="must have one entry per value of q",
                )
            if len(set(joints)) != len(joints):
                raise InputError.broken(
                    "Waypoint: joints", joints, "must not repeat", got=list(joints)
                )
            for j in joints:
                if not isinstance(j, (str, int, np.integer)) or isinstance(j, bool):
                    raise InputError.broken("Waypoint: joints", j, "must be names or indices")
            object.__setattr__(self, "joints", joints)


@dataclass(frozen=True, eq=False)
class ToolPosition:
    """Tool-frame origin at world position ``target`` at ``t`` or ``fraction``.

    Parameters
    ----------
    target : array_like, shape (3,)
        World position [m]; axes the tool never moves along must match their constant value.
    t : float or None
        Time [s] (fixed horizons only); give t or fraction.
    fraction : float or None
        Fraction of the horizon in [0, 1].
    """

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
    """Tool-frame origin inside the world box ``lower`` <= p <= ``upper``.

    Parameters
    ----------
    lower, upper : array_like, shape (3,)
        Box corners [m]; entries may be ±inf to leave an axis free.
    t : float or None
        Time [s] (fixed horizons only).
    fraction : float or None
        Fraction of the horizon in [0, 1]. With neither t nor fraction the box holds at
        every collocation point of the path.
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
            raise InputError(
                f"ToolBox: lower[{i}] = {lo[i]} exceeds upper[{i}] = {up[i]}",
                field=f"ToolBox: lower[{i}]",
                value=float(lo[i]),
                rule=f"must be <= upper[{i}]",
            )
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", up)

    @property
    def whole_path(self) -> bool:
        """True when the box holds along the whole path (neither t nor fraction given)."""
        return self.t is None and self.fraction is None


CONSTRAINTS = (Waypoint, ToolPosition, ToolBox)

__all__ = ["CONSTRAINTS", "ToolBox", "ToolPosition", "Waypoint"]
