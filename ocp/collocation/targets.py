"""Targets on any frame of the robot: where its origin is, how it is turned, where an axis
points, at one time of the motion.

    ocp.FramePose("tool", pose=T_goal)                      # 4x4, at the end (default)
    ocp.FramePose("tool", position=p, rotation=R, at=1.0)   # at t = 1 s
    ocp.FramePose("tool", axis="z", direction=[0, 0, -1])   # tool z points down at the end
    ocp.FramePosition("wrist_3_link", [0.4, 0.1, 0.3], fraction=0.5)

``frame`` is one of ``dyn.frame_names`` (every link's frame and ``"tool"``; checked by
:class:`~ocp.Problem`). The time is ``at``: ``"end"`` (default), ``"start"`` or a time
[s] (fixed horizons only), or ``fraction`` of the horizon in [0, 1]. With qT free a pose
target at the end makes the Problem a dynamics-aware inverse-kinematics solve.

How the transcription imposes them (one row per degree of freedom, so that the
constraint Jacobian keeps full rank at the solution):

* position: the frame origin p(q) equals the target on the world axes the frame can move
  along (an axis it never moves along must already match);
* rotation: the world-axes error e = vee(R R_tᵀ − R_t Rᵀ)/2 = sin θ · u (θ the angle of
  R R_tᵀ about u) is zero on the axes the frame turns about, and tr(R R_tᵀ) ≥ 1
  (cos θ ≥ 0) rules out the half-turn where e vanishes too;
* axis: v = R a (a the frame axis) has no component along the two world directions
  normal to ``direction`` d, and d·v ≥ 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from models.errors import InputError
from models.validation import as_float
from ocp.collocation.constraints import _Timed, _vec, _when

#: A rotation matrix is accepted when max |RᵀR − I| is within this and det R > 0.
ORTHONORMAL_TOLERANCE = 1e-6
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _frame_name(cls: str, frame: Any) -> str:
    """``frame`` when it is a non-empty string (the Problem checks it names a frame)."""
    if not isinstance(frame, str) or not frame:
        raise InputError.broken(
            f"{cls}: frame", frame, "must be a frame name (one of dyn.frame_names)"
        )
    return frame


def _at(cls: str, at: Any, fraction: Any) -> tuple[float | None, float | None]:
    """(t [s], fraction) of ``at`` ("start", "end" or a time [s]) or of ``fraction``."""
    if fraction is not None:
        if not (isinstance(at, str) and at == "end"):
            raise InputError.not_both(
                cls, "at", "fraction", field=f"{cls}: at", value=(at, fraction)
            )
        return _when(cls, None, fraction, allow_none=False)
    rule = "must be 'start', 'end' or a time t [s] >= 0"
    if isinstance(at, str):
        if at not in ("start", "end"):
            raise InputError.broken(f"{cls}: at", at, rule)
        return None, 1.0 if at == "end" else 0.0
    if isinstance(at, (bool, np.bool_)) or at is None:
        raise InputError.broken(f"{cls}: at", at, rule)
    t = as_float(f"{cls}: at", at, rule)
    if not np.isfinite(t) or t < 0:
        raise InputError.broken(f"{cls}: at", at, rule)
    return t, None


def _matrix(cls: str, field: str, value: Any, shape: tuple[int, int]) -> np.ndarray:
    """``value`` as a finite float array of ``shape``."""
    where = f"{cls}: {field}"
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError.not_numeric(where, value, rule="must be numeric") from None
    if a.shape != shape:
        raise InputError.bad_shape(where, value, str(shape), a.shape)
    if not np.all(np.isfinite(a)):
        raise InputError.broken(where, value, "must be finite")
    return a


def _rotation(cls: str, field: str, R: np.ndarray) -> np.ndarray:
    """``R`` (3, 3) if it is a rotation: orthonormal within ORTHONORMAL_TOLERANCE, det +1."""
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    rule = f"must be a rotation matrix (RᵀR = I within {ORTHONORMAL_TOLERANCE:g}, det R = +1)"
    if err > ORTHONORMAL_TOLERANCE:
        raise InputError.broken(
            f"{cls}: {field}", R.tolist(), rule, got=f"max |RᵀR − I| = {err:.3g}"
        )
    if np.linalg.det(R) <= 0:
        raise InputError.broken(
            f"{cls}: {field}", R.tolist(), rule, got="a reflection (det R = -1)"
        )
    return R


def _unit(cls: str, field: str, value: Any) -> np.ndarray:
    """A (3,) unit vector from ``value`` ("x", "y", "z" or a non-zero 3-vector)."""
    if isinstance(value, str):
        if value not in _AXES:
            raise InputError.broken(f"{cls}: {field}", value, "must be 'x', 'y', 'z' or a 3-vector")
        value = _AXES[value]
    v = _vec(cls, field, value, 3)
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise InputError.broken(f"{cls}: {field}", v.tolist(), "must not be the zero vector")
    out = v / norm
    out.setflags(write=False)
    return out


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class _FrameTarget(_Timed):
    """What the frame targets share: a frame name and an ``at`` (a time, "start", "end")
    or a ``fraction`` of T, checked and set on the frozen dataclass."""

    def _set_frame_and_time(self) -> str:
        cls = type(self).__name__
        self._set("frame", _frame_name(cls, self.frame))
        t, f = _at(cls, self.at, self.fraction)
        self._set("t", t)
        self._set("fraction", f)
        return cls


@dataclass(frozen=True, eq=False)
class FramePosition(_FrameTarget):
    """The origin of ``frame`` at the world ``position`` at one time.

    Parameters
    ----------
    frame : str
        One of ``dyn.frame_names`` (a link's frame or ``"tool"``).
    position : array_like, shape (3,)
        World position [m]; an axis the frame never moves along must match its value.
    at : "end", "start" or float
        When: the end (default), the start, or a time [s] (fixed horizons only).
    fraction : float or None
        Or a fraction of the horizon in [0, 1] (then leave ``at`` at "end").

    Examples
    --------
    >>> ocp.FramePosition("tool", [0.4, 0.1, 0.3])  # at the end
    >>> ocp.FramePosition("wrist_3_link", [0.4, 0.1, 0.3], fraction=0.5)
    """

    frame: Any
    position: Any
    at: Any = "end"
    fraction: float | None = None

    def __post_init__(self):
        cls = self._set_frame_and_time()
        self._set("position", _vec(cls, "position", self.position, 3))

    # what the transcription reads of every frame target
    rotation = None
    axis = None
    direction = None


@dataclass(frozen=True, eq=False)
class FramePose(_FrameTarget):
    """The pose of ``frame`` at one time: its origin, its rotation, or where one of its
    axes points (any of these; see the module docstring for how they are imposed).

    Parameters
    ----------
    frame : str
        One of ``dyn.frame_names`` (a link's frame or ``"tool"``).
    position : array_like, shape (3,), or None
        World position of the frame origin [m].
    rotation : array_like, shape (3, 3), or None
        World rotation of the frame (columns: its axes in world coordinates); must be
        orthonormal with det +1.
    pose : array_like, shape (4, 4), or None
        Homogeneous transform [R p; 0 0 0 1] instead of position and rotation.
    at : "end", "start" or float
        When: the end (default), the start, or a time [s] (fixed horizons only).
    fraction : float or None
        Or a fraction of the horizon in [0, 1] (then leave ``at`` at "end").
    axis : "x", "y", "z", array_like of shape (3,), or None
        A frame axis (frame coordinates) that must point along ``direction``; the
        rotation about it stays free. Not with ``rotation`` or ``pose``.
    direction : array_like, shape (3,), or None
        The world direction of ``axis`` (normalised).

    Examples
    --------
    >>> ocp.FramePose("tool", pose=T_goal)                     # 4x4 at the end
    >>> ocp.FramePose("tool", position=p, rotation=R, at=1.5)  # at t = 1.5 s
    >>> ocp.FramePose("tool", axis="z", direction=[0, 0, -1])  # tool z down at the end
    """

    frame: Any
    position: Any = None
    rotation: Any = None
    pose: Any = None
    at: Any = "end"
    fraction: float | None = None
    axis: Any = None
    direction: Any = None

    def __post_init__(self):
        cls = self._set_frame_and_time()
        position, rotation = self.position, self.rotation
        if self.pose is not None:
            if position is not None or rotation is not None:
                raise InputError.not_both(
                    cls, "pose", "position/rotation", field=f"{cls}: pose", value=self.pose
                )
            T = _matrix(cls, "pose", self.pose, (4, 4))
            if np.max(np.abs(T[3] - [0.0, 0.0, 0.0, 1.0])) > 1e-9:
                raise InputError.broken(
                    f"{cls}: pose", T.tolist(), "must have the last row [0, 0, 0, 1]", got=T[3]
                )
            position, rotation = T[:3, 3], _rotation(cls, "pose", T[:3, :3])
            self._set("pose", _frozen(T))
        elif rotation is not None:
            rotation = _rotation(cls, "rotation", _matrix(cls, "rotation", rotation, (3, 3)))
        if position is not None:
            position = _vec(cls, "position", position, 3)
        self._set("position", position)
        self._set("rotation", None if rotation is None else _frozen(rotation))
        if (self.axis is None) != (self.direction is None):
            missing = "direction" if self.direction is None else "axis"
            raise InputError(
                f"{cls}: axis and direction go together; give {missing} too",
                field=f"{cls}: {missing}",
                value=None,
                rule="axis and direction go together",
            )
        if self.axis is not None:
            if rotation is not None:
                raise InputError.not_both(
                    cls, "axis/direction", "rotation/pose", field=f"{cls}: axis", value=self.axis
                )
            self._set("axis", _unit(cls, "axis", self.axis))
            self._set("direction", _unit(cls, "direction", self.direction))
        if position is None and rotation is None and self.axis is None:
            raise InputError(
                f"{cls}: give a position, a rotation, a pose or an axis with its direction",
                field=f"{cls}: pose",
                value=None,
                rule="give position, rotation, pose or axis/direction",
            )


def normal_basis(d: np.ndarray) -> np.ndarray:
    """(3, 3) rows e1, e2, d: two unit vectors normal to the unit vector ``d``, then d."""
    helper = np.eye(3)[int(np.argmin(np.abs(d)))]
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    return np.vstack([e1, np.cross(d, e1), d])


FRAME_TARGETS = (FramePosition, FramePose)

__all__ = ["FRAME_TARGETS", "ORTHONORMAL_TOLERANCE", "FramePose", "FramePosition", "normal_basis"]
