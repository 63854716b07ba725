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
from models.validation import as_float


def _vec(
    cls: str, field: str, value: Any, size: int | None = None, *, allow_inf: bool = False
) -> np.ndarray:
    """``value`` as a read-only 1-d float array (of ``size`` entries when given)."""
    where = f"{cls}: {field}"
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError.not_numeric(where, value, rule="must be numeric") from None
    if size is not None and a.shape != (size,):
        raise InputError.bad_shape(where, value, f"({size},)", a.shape)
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
        raise InputError.not_both(
            cls,
            "t",
            "fraction",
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
        t = as_float(f"{cls}: t", t, "must be a number [s]")
        if not np.isfinite(t) or t < 0:
            raise InputError.broken(f"{cls}: t", t, "must be finite and >= 0", got=t)
        return t, None
    fraction = as_float(f"{cls}: fraction", fraction, "must be a number in [0, 1]")
    if not (0.0 <= fraction <= 1.0):
        raise InputError.broken(f"{cls}: fraction", fraction, "must lie in [0, 1]", got=fraction)
    return None, fraction


class _Timed:
    """What the constraints share: a time given as ``t`` [s] or as a ``fraction`` of the
    horizon (checked by :func:`_when`), set on a frozen dataclass."""

    t: float | None
    fraction: float | None
    _whole_path = False  # may it give neither t nor fraction (hold along the whole path)?

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    def _set_time(self) -> None:
        t, f = _when(type(self).__name__, self.t, self.fraction, allow_none=self._whole_path)
        self._set("t", t)
        self._set("fraction", f)


@dataclass(frozen=True, eq=False)
class Waypoint(_Timed):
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
        self._set_time()
        self._set("q", _vec("Waypoint", "q", self.q))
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
            self._set("joints", joints)


@dataclass(frozen=True, eq=False)
class ToolPosition(_Timed):
    """Tool-frame origin at world position ``target`` at ``t`` or ``fraction``
    (``ocp.FramePosition("tool", target, ...)``).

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
        self._set_time()
        self._set("target", _vec("ToolPosition", "target", self.target, 3))

    # the tool-frame case of ocp.FramePosition: what the transcription reads of a target
    frame = "tool"
    rotation = None
    axis = None
    direction = None

    @property
    def position(self) -> np.ndarray:
        """The target, (3,) [m] (as ``FramePosition.position``)."""
        return self.target


@dataclass(frozen=True, eq=False)
class ToolBox(_Timed):
    """Origin of the tool frame (or of ``frame``) inside the world box
    ``lower`` <= p <= ``upper``.

    Parameters
    ----------
    lower, upper : array_like, shape (3,)
        Box corners [m]; entries may be ±inf to leave an axis free.
    t : float or None
        Time [s] (fixed horizons only).
    fraction : float or None
        Fraction of the horizon in [0, 1]. With neither t nor fraction the box holds at
        every collocation point of the path.
    frame : str
        The frame whose origin is boxed, one of ``dyn.frame_names`` (default the tool).
    """

    lower: Any
    upper: Any
    t: float | None = None
    fraction: float | None = None
    frame: str = "tool"

    _whole_path = True

    def __post_init__(self):
        self._set_time()
        if not isinstance(self.frame, str) or not self.frame:
            raise InputError.broken(
                "ToolBox: frame", self.frame, "must be a frame name (one of dyn.frame_names)"
            )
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
        self._set("lower", lo)
        self._set("upper", up)

    @property
    def whole_path(self) -> bool:
        """True when the box holds along the whole path (neither t nor fraction given)."""
        return self.t is None and self.fraction is None


CONSTRAINTS = (Waypoint, ToolPosition, ToolBox)

__all__ = ["CONSTRAINTS", "ToolBox", "ToolPosition", "Waypoint"]
