"""Immutable descriptions of a serial kinematic chain.

A :class:`Robot` is an ordered chain of ``n`` joints. Joint ``i`` connects the frame of
link ``i-1`` (link ``-1`` is the fixed base) to the frame of link ``i``, as in URDF:

    T_{i-1,i}(q_i) = T_origin,i · Rot(axis_i, q_i)      (revolute)
    T_{i-1,i}(q_i) = T_origin,i · Trans(axis_i · q_i)   (prismatic)

Each link carries its mass [kg], centre of mass [m] in its own frame, and 3x3 inertia
tensor [kg·m²] about the centre of mass in its own frame. Units are SI and radians.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from models.drives import Drive
from models.errors import InputError
from models.validation import finite_number, finite_vector

JOINT_TYPES = ("revolute", "prismatic")
_TOL = 1e-9  # relative tolerance of the inertia checks
_AXIS_TOL = 1e-3  # |‖axis‖ − 1| accepted (and normalised away)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _replace(obj, what: str, changes: dict):
    """dataclasses.replace with a ValueError naming an unknown field."""
    known = [f.name for f in fields(obj)]
    for k in changes:
        if k not in known:
            raise InputError.unknown(
                what, "field", k, known, listed="fields", field=f"{what}: field"
            )
    return replace(obj, **changes)


def _bad(what: str, name: str, value: Any, rule: str, text: str) -> InputError:
    """The InputError of a bad joint limit: ``"<what>: limit <name> <text>"``."""
    return InputError(
        f"{what}: limit {name} {text}", field=f"{what}: limit {name}", value=value, rule=rule
    )


@dataclass(frozen=True)
class JointLimits:
    """What one joint's description says of its limits (a URDF ``<limit>``).

    Position [rad or m], velocity [rad/s or m/s], effort [N·m or N], and optionally
    acceleration [rad/s² or m/s²] and jerk [rad/s³ or m/s³]. ``None`` means unlimited.
    ``velocity``, ``effort``, ``acceleration`` and ``jerk`` are symmetric bounds
    (|x| <= value). Code that checks or enforces limits uses the robot-wide
    :class:`Limits` (``robot.limits``), built from these.
    """

    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None
    acceleration: float | None = None
    jerk: float | None = None

    def validated(self, what: str) -> JointLimits:
        """Return a checked copy; raise InputError naming ``what`` and the field otherwise.

        An infinite bound that means "unlimited" (``lower=-inf``, ``upper=+inf``,
        ``velocity=+inf``, ``effort=+inf``) is stored as ``None``; NaN and infinities of
        the wrong sign are errors.
        """
        vals = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                vals[f.name] = None
                continue
            if isinstance(v, bool):
                raise _bad(what, f.name, v, "must be a number", f"must be a number, got {v!r}")
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise _bad(
                    what, f.name, v, "must be a number", f"must be a number, got {v!r}"
                ) from None
            if math.isnan(v):
                raise _bad(what, f.name, v, "not NaN", "is NaN")
            if math.isinf(v):
                unlimited = v < 0 if f.name == "lower" else v > 0
                if not unlimited:
                    raise _bad(
                        what,
                        f.name,
                        v,
                        "finite, or None for an unlimited bound",
                        f"is {v}, which no joint value can satisfy (use None for an unlimited bound)",
                    )
                vals[f.name] = None
                continue
            if f.name not in ("lower", "upper") and not v > 0:
                raise _bad(what, f.name, v, "must be > 0", f"must be > 0, got {v}")
            vals[f.name] = v
        lo, up = vals["lower"], vals["upper"]
        if lo is not None and up is not None and lo > up:
            raise InputError(
                f"{what}: limits lower > upper ({lo} > {up})",
                field=f"{what}: limits",
                value=(lo, up),
                rule="lower <= upper",
            )
        return JointLimits(**vals)


#: Fields of :class:`Limits`: name -> (JointLimits field, unit kind, meaning).
LIMIT_FIELDS = {
    "q_lower": ("lower", "position", "lower position bound"),
    "q_upper": ("upper", "position", "upper position bound"),
    "velocity": ("velocity", "velocity", "|q̇| bound"),
    "effort": ("effort", "effort", "|τ| bound"),
    "acceleration": ("acceleration", "acceleration", "|q̈| bound"),
    "jerk": ("jerk", "jerk", "|d³q/dt³| bound"),
}


class Limits:
    """Per-joint limits of a robot, the one value that problems, references, tables,
    simulation reports, plots and specs take and store.

    Every field is a read-only (n,) float array, ``±inf`` where unlimited:
    ``q_lower``, ``q_upper`` [rad or m]; ``velocity`` [rad/s or m/s], ``effort`` [N·m or N],
    ``acceleration`` [rad/s² or m/s²] and ``jerk`` [rad/s³ or m/s³], symmetric bounds
    (|x| <= value, > 0). A robot's come from its joints (``robot.limits``); override them with
    :meth:`replace`, which broadcasts a number to every joint.

    Parameters
    ----------
    joint_names : the n joint names (they size the arrays and name joints in errors).
    q_lower, q_upper, velocity, effort, acceleration, jerk : a number or (n,) each; None,
        or an infinity of the unlimited sign, means unlimited.

    Examples
    --------
    >>> lim = models.planar_2r().limits.replace(velocity=2.0, effort=[30.0, 10.0])
    >>> lim.velocity
    array([2., 2.])
    """

    __slots__ = ("joint_names", *LIMIT_FIELDS)

    def __init__(self, joint_names: Sequence[str], **values: Any) -> None:
        names = tuple(joint_names)
        if not names or not all(isinstance(x, str) for x in names):
            raise InputError(
                f"Limits: joint_names must be a non-empty sequence of names, got {joint_names!r}",
                field="Limits: joint_names",
                value=joint_names,
                rule="a non-empty sequence of names",
            )
        object.__setattr__(self, "joint_names", names)
        self._set("Limits", {k: None for k in LIMIT_FIELDS} | values)

    # ------------------------------------------------------------------ construction
    @classmethod
    def of_joints(cls, joints: Sequence[Joint]) -> Limits:
        """The limits that a sequence of :class:`Joint` describes."""
        vals = {
            key: [
                np.nan if getattr(j.limits, jf) is None else getattr(j.limits, jf) for j in joints
            ]
            for key, (jf, _, _) in LIMIT_FIELDS.items()
        }
        out = cls.__new__(cls)
        object.__setattr__(out, "joint_names", tuple(j.name for j in joints))
        for key, v in vals.items():  # already validated per joint: NaN marks "none"
            a = np.array(v, dtype=float)
            a[np.isnan(a)] = -np.inf if key == "q_lower" else np.inf
            a.setflags(write=False)
            object.__setattr__(out, key, a)
        return out

    def replace(self, **changes: Any) -> Limits:
        """A copy with some fields changed (a number broadcasts to every joint)."""
        return self._replaced("Limits", changes)

    def _replaced(self, what: str, changes: Any) -> Limits:
        """:meth:`replace` with errors naming ``what['key']`` (e.g. ``Problem: limits``)."""
        if isinstance(changes, Limits):
            changes = changes.as_dict()
        if not isinstance(changes, dict):
            raise InputError.wrong_type(
                what, changes, "a dict or a models.Limits", rule="a dict or a models.Limits"
            )
        for k in changes:
            if k not in LIMIT_FIELDS:
                raise InputError.unknown(
                    what,
                    "limits key",
                    k,
                    list(LIMIT_FIELDS),
                    field=f"{what}['{k}']",
                    rule=f"one of {list(LIMIT_FIELDS)}",
                )
        out = Limits.__new__(Limits)
        object.__setattr__(out, "joint_names", self.joint_names)
        out._set(what, {k: getattr(self, k) for k in LIMIT_FIELDS} | changes)
        return out

    def _set(self, what: str, values: dict) -> None:
        names = self.joint_names
        n = len(names)
        for key in LIMIT_FIELDS:
            v = values.get(key)
            field_ = f"{what}['{key}']"
            none = -np.inf if key == "q_lower" else np.inf
            if v is None:
                a = np.full(n, none)
            else:
                if isinstance(v, (str, bytes, bool)):
                    raise InputError.not_numeric(field_, v)
                try:
                    a = np.array(
                        [none if x is None else x for x in v]
                        if isinstance(v, (list, tuple))
                        else v,
                        dtype=float,
                    )
                except (TypeError, ValueError):
                    raise InputError.not_numeric(field_, v) from None
                if a.ndim == 0:
                    a = np.full(n, float(a))
                if a.shape != (n,):
                    raise InputError.bad_shape(
                        field_, v, f"({n},)", f"shape {a.shape}", rule=f"a number or shape ({n},)"
                    )
            _check_limit_array(field_, key, a, names)
            a = a.copy()
            a.setflags(write=False)
            object.__setattr__(self, key, a)
        bad = self.q_lower > self.q_upper
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"{what.split(':')[0]}: joint '{names[i]}' has q_lower {self.q_lower[i]}"
                f" > q_upper {self.q_upper[i]}",
                field=f"{what}['q_lower']",
                value=float(self.q_lower[i]),
                rule="q_lower <= q_upper",
            )

    # ------------------------------------------------------------------ access
    def __setattr__(self, name, value):
        raise AttributeError("Limits is immutable; use .replace(...)")

    @property
    def n_dof(self) -> int:
        return len(self.joint_names)

    def bounds(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) (n,) arrays of a quantity: ``"q"`` (position) or a field name
        (a symmetric bound b gives (−b, b))."""
        if key in ("q", "q_lower", "q_upper"):
            return self.q_lower, self.q_upper
        b = getattr(self, key)
        return -b, b

    def limited(self, key: str) -> np.ndarray:
        """(n,) bool mask of joints with a finite bound of field ``key``."""
        return np.isfinite(getattr(self, key))

    def subset(self, index: ArrayLike) -> Limits:
        """The limits of some joints (an index array or a boolean mask)."""
        idx = np.flatnonzero(np.asarray(index)) if np.asarray(index).dtype == bool else index
        idx = np.asarray(idx, dtype=int)
        out = Limits.__new__(Limits)
        object.__setattr__(out, "joint_names", tuple(self.joint_names[i] for i in idx))
        for key in LIMIT_FIELDS:
            a = getattr(self, key)[idx].copy()
            a.setflags(write=False)
            object.__setattr__(out, key, a)
        return out

    def as_dict(self) -> dict[str, list]:
        """``{field: list}`` (JSON-ready: unlimited entries are None)."""
        return {
            k: [None if not np.isfinite(x) else float(x) for x in getattr(self, k)]
            for k in LIMIT_FIELDS
        }

    @classmethod
    def from_dict(cls, joint_names: Sequence[str], data: dict) -> Limits:
        """The inverse of :meth:`as_dict` (missing fields are unlimited)."""
        return cls(joint_names, **{k: data.get(k) for k in LIMIT_FIELDS if k in data})

    def __eq__(self, other) -> bool:
        if not isinstance(other, Limits):
            return NotImplemented
        return self.joint_names == other.joint_names and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in LIMIT_FIELDS
        )

    __hash__ = None

    def __repr__(self) -> str:
        parts = []
        for k in LIMIT_FIELDS:
            a = getattr(self, k)
            if np.isfinite(a).any():
                parts.append(f"{k}={np.array2string(a, precision=4, separator=', ')}")
        return f"Limits({list(self.joint_names)}{', ' if parts else ''}{', '.join(parts)})"


def _check_limit_array(field_: str, key: str, a: np.ndarray, names) -> None:
    if np.isnan(a).any():
        i = int(np.flatnonzero(np.isnan(a))[0])
        raise InputError(
            f"{field_} is NaN at joint '{names[i]}'",
            field=field_,
            value=float(a[i]),
            rule="not NaN",
        )
    wrong_inf = np.isposinf(a) if key == "q_lower" else np.isneginf(a)
    if wrong_inf.any():
        i = int(np.flatnonzero(wrong_inf)[0])
        none = "-inf" if key == "q_lower" else "inf"
        raise InputError(
            f"{field_} is {a[i]} at joint '{names[i]}', which no joint value can satisfy"
            f" (use {none} for no limit)",
            field=field_,
            value=float(a[i]),
            rule=f"finite, or {none} for no limit",
        )
    if key not in ("q_lower", "q_upper") and np.any(a <= 0):
        i = int(np.flatnonzero(a <= 0)[0])
        raise InputError(
            f"{field_} must be > 0 (inf for none), got {a[i]} at joint '{names[i]}'",
            field=field_,
            value=float(a[i]),
            rule="> 0 (inf for none)",
        )


@dataclass(frozen=True)
class Joint:
    """One joint of the chain.

    ``origin_xyz`` [m] and ``origin_rpy`` [rad] place the joint frame in the parent link
    frame; ``axis`` (3,) is a unit vector in the joint frame (a norm within 1e-3 of 1, e.g.
    rounded URDF values, is accepted and normalised). ``viscous`` [N·m·s/rad],
    ``coulomb`` [N·m] and ``armature`` [kg·m²] (reflected rotor inertia) act on q.
    ``actuated=False`` makes the joint passive (its torque is constrained to zero).
    ``drive`` is the joint's :class:`models.Drive` (None: no drive data), given as a Drive
    or a dict of its fields; its reflected rotor inertia r²·J_m adds to ``armature``
    (:attr:`total_armature` is what enters the dynamics).
    """

    name: str
    type: str = "revolute"
    axis: Any = (0.0, 0.0, 1.0)
    origin_xyz: Any = (0.0, 0.0, 0.0)
    origin_rpy: Any = (0.0, 0.0, 0.0)
    limits: JointLimits = field(default_factory=JointLimits)
    viscous: float = 0.0
    coulomb: float = 0.0
    armature: float = 0.0
    actuated: bool = True
    drive: Drive | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError.broken("joint name", self.name, "must be a non-empty string")
        what = f"joint '{self.name}'"
        if not isinstance(self.type, str) or self.type not in JOINT_TYPES:
            raise InputError(
                f"{what}: unknown joint type {self.type!r} (expected one of {JOINT_TYPES})",
                field=f"{what}: type",
                value=self.type,
                rule=f"must be one of {JOINT_TYPES}",
            )
        axis = finite_vector(f"{what}: axis", self.axis, 3)
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise InputError.broken(
                f"{what}: axis", axis.tolist(), "must be non-zero", got=axis.tolist()
            )
        if abs(norm - 1.0) > _AXIS_TOL:
            raise InputError.broken(
                f"{what}: axis",
                axis.tolist(),
                "must be a unit vector",
                got=f"{axis.tolist()} with norm {norm:.6g}",
            )
        object.__setattr__(self, "axis", _frozen(axis / norm))
        object.__setattr__(
            self, "origin_xyz", finite_vector(f"{what}: origin_xyz", self.origin_xyz, 3)
        )
        object.__setattr__(
            self, "origin_rpy", finite_vector(f"{what}: origin_rpy", self.origin_rpy, 3)
        )
        if not isinstance(self.limits, JointLimits):
            raise InputError.broken(
                f"{what}: limits",
                self.limits,
                "must be a models.JointLimits",
                got=type(self.limits).__name__,
            )
        object.__setattr__(self, "limits", self.limits.validated(what))
        for k in ("viscous", "coulomb", "armature"):
            object.__setattr__(
                self, k, finite_number(f"{what}: {k}", getattr(self, k), minimum=0.0)
            )
        if not isinstance(self.actuated, (bool, np.bool_)):
            raise InputError.broken(f"{what}: actuated", self.actuated, "must be True or False")
        object.__setattr__(self, "actuated", bool(self.actuated))
        d = self.drive
        if d is not None:
            if isinstance(d, dict):
                unknown = sorted(set(d) - {f.name for f in fields(Drive)} - {"joint"})
                if unknown:
                    raise InputError.unknown(
                        what,
                        "drive field",
                        unknown[0],
                        [f.name for f in fields(Drive)][:-1],
                        listed="fields",
                        field=f"{what}: drive",
                    )
                d = Drive(**{**d, "joint": self.name})
            elif isinstance(d, Drive):
                d = d if d.joint == self.name else d.named(self.name)
            else:
                raise InputError.broken(
                    f"{what}: drive",
                    d,
                    "must be a models.Drive, a dict or None",
                    got=type(d).__name__,
                )
            object.__setattr__(self, "drive", d)

    @property
    def total_armature(self) -> float:
        """The inertia on the joint's diagonal of M beyond the links [kg·m² or kg]:
        ``armature`` plus the drive's reflected rotor inertia r²·J_m (they add)."""
        return self.armature + (0.0 if self.drive is None else self.drive.reflected_inertia)


@dataclass(frozen=True)
class Link:
    """A rigid link: ``mass`` [kg], ``com`` (3,) [m] in the link frame, ``inertia`` (3, 3)
    [kg·m²] about the centre of mass, expressed in the link frame."""

    name: str
    mass: float = 0.0
    com: Any = (0.0, 0.0, 0.0)
    inertia: Any = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError.broken("link name", self.name, "must be a non-empty string")
        what = f"link '{self.name}'"
        mass = finite_number(f"{what}: mass", self.mass)
        if mass < 0:
            raise InputError.broken(f"{what}: mass", mass, "must be >= 0", got=mass)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", finite_vector(f"{what}: com", self.com, 3))
        try:
            inertia = np.asarray(self.inertia, dtype=float)
        except (TypeError, ValueError):
            raise InputError.broken(f"{what}: inertia", self.inertia, "must be numeric") from None
        if inertia.shape != (3, 3):
            raise InputError.broken(
                f"{what}: inertia",
                self.inertia,
                "must have shape (3, 3)",
                got=f"shape {inertia.shape}",
            )
        if not np.all(np.isfinite(inertia)):
            raise InputError.broken(
                f"{what}: inertia", inertia.tolist(), "must be finite", got=inertia.tolist()
            )
        # relative tolerances (inertias of small links are ~1e-6 kg·m²), plus a tiny floor
        scale = float(np.abs(inertia).max()) + 1e-300
        asym = float(np.abs(inertia - inertia.T).max())
        if asym > _TOL * scale:
            raise InputError(
                f"{what}: inertia not symmetric (max |I - Iᵀ| = {asym:.3g}), got {inertia.tolist()}",
                field=f"{what}: inertia",
                value=inertia.tolist(),
                rule="must be symmetric",
            )
        inertia = 0.5 * (inertia + inertia.T)
        eig = np.linalg.eigvalsh(inertia)
        if eig.min() < -_TOL * scale:
            raise InputError(
                f"{what}: inertia not positive semi-definite (eigenvalues {eig.tolist()})",
                field=f"{what}: inertia",
                value=inertia.tolist(),
                rule="must be positive semi-definite",
            )
        a, b, c = eig
        if a + b < c - _TOL * scale:
            raise InputError(
                f"{what}: inertia violates the triangle inequality "
                f"(principal moments {eig.tolist()}: {a:.6g} + {b:.6g} < {c:.6g})",
                field=f"{what}: inertia",
                value=inertia.tolist(),
                rule="principal moments must satisfy the triangle inequality",
            )
        object.__setattr__(self, "inertia", _frozen(inertia))


@dataclass(frozen=True)
class Robot:
    """A fixed-base serial chain: ``joints[i]`` moves ``links[i]``.

    ``gravity`` (3,) [m/s²] is expressed in the base frame. ``tool_xyz``/``tool_rpy`` place
    the tool frame in the last link frame. ``base_xyz``/``base_rpy`` place the chain's root
    frame in the world (applied to kinematics only; gravity stays in the base frame).
    """

    name: str
    joints: tuple
    links: tuple
    gravity: Any = (0.0, 0.0, -9.81)
    tool_xyz: Any = (0.0, 0.0, 0.0)
    tool_rpy: Any = (0.0, 0.0, 0.0)
    source: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InputError.broken("robot name", self.name, "must be a non-empty string")
        what = f"robot '{self.name}'"
        for key in ("joints", "links"):
            v = getattr(self, key)
            if isinstance(v, (Joint, Link, str)) or not hasattr(v, "__iter__"):
                raise InputError.broken(
                    f"{what}: {key}", v, "must be a sequence", got=type(v).__name__
                )
        joints, links = tuple(self.joints), tuple(self.links)
        if len(joints) == 0:
            raise InputError(
                f"{what}: joints must not be empty",
                field=f"{what}: joints",
                value=self.joints,
                rule="must not be empty",
            )
        if len(joints) != len(links):
            raise InputError(
                f"{what}: needs one link per joint, got {len(joints)} joints and {len(links)} links",
                field=f"{what}: links",
                value=len(links),
                rule="one link per joint",
            )
        for j in joints:
            if not isinstance(j, Joint):
                raise InputError.broken(
                    f"{what}: joints", j, "must be models.Joint", got=type(j).__name__
                )
        for lk in links:
            if not isinstance(lk, Link):
                raise InputError.broken(
                    f"{what}: links", lk, "must be models.Link", got=type(lk).__name__
                )
        for kind, items in (("joint", joints), ("link", links)):
            seen = set()
            for it in items:
                if it.name in seen:
                    raise InputError(
                        f"{what}: duplicate {kind} name '{it.name}'",
                        field=f"{what}: {kind} names",
                        value=it.name,
                        rule="must be unique",
                    )
                seen.add(it.name)
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "gravity", finite_vector(f"{what}: gravity", self.gravity, 3))
        object.__setattr__(self, "tool_xyz", finite_vector(f"{what}: tool_xyz", self.tool_xyz, 3))
        object.__setattr__(self, "tool_rpy", finite_vector(f"{what}: tool_rpy", self.tool_rpy, 3))

    # ------------------------------------------------------------------ accessors
    @property
    def n_dof(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def actuated(self) -> np.ndarray:
        """(n,) bool mask of actuated joints."""
        return np.array([j.actuated for j in self.joints], dtype=bool)

    @property
    def drives(self) -> list[Drive | None]:
        """Each joint's :class:`models.Drive` (None where a joint has none)."""
        return [j.drive for j in self.joints]

    @property
    def has_drives(self) -> bool:
        """Whether any joint has a drive."""
        return any(j.drive is not None for j in self.joints)

    @property
    def limits(self) -> Limits:
        """The robot's :class:`Limits`: (n,) arrays from each joint's :class:`JointLimits`."""
        return Limits.of_joints(self.joints)

    @property
    def total_mass(self) -> float:
        return float(sum(lk.mass for lk in self.links))

    # ------------------------------------------------------------------ edits
    def replace_joint(self, name: str, **changes: Any) -> Robot:
        """Return a copy with joint ``name`` changed (e.g. ``armature=0.1``, or
        ``drive=models.Drive(gear_ratio=100.0, ...)``; ``drive=None`` removes one)."""
        names = self.joint_names
        if name not in names:
            raise InputError.unknown(
                f"robot '{self.name}'",
                "joint",
                name,
                names,
                listed="joints",
                field=f"robot '{self.name}': joint",
            )
        joints = list(self.joints)
        i = names.index(name)
        joints[i] = _replace(joints[i], f"joint '{name}'", changes)
        return replace(self, joints=tuple(joints))

    def replace_link(self, name: str, **changes: Any) -> Robot:
        """Return a copy with link ``name`` changed (e.g. ``mass=2.0``)."""
        names = [lk.name for lk in self.links]
        if name not in names:
            raise InputError.unknown(
                f"robot '{self.name}'",
                "link",
                name,
                names,
                listed="links",
                field=f"robot '{self.name}': link",
            )
        links = list(self.links)
        i = names.index(name)
        links[i] = _replace(links[i], f"link '{name}'", changes)
        return replace(self, links=tuple(links))

    def with_joint_values(self, **changes: Any) -> Robot:
        """Return a copy with the same field set on every joint (e.g. ``armature=0.1``)."""
        joints = tuple(_replace(j, f"joint '{j.name}'", changes) for j in self.joints)
        return replace(self, joints=joints)

    # ------------------------------------------------------------------ identity
    def to_dict(self) -> dict:
        """JSON-serialisable description (arrays as lists, JointLimits as dicts; no ``source``)."""

        def conv(v):
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, Drive):
                return v.as_dict()
            if isinstance(v, JointLimits):  # acceleration/jerk only when set (stable digests)
                return {
                    f.name: getattr(v, f.name)
                    for f in fields(v)
                    if f.name not in ("acceleration", "jerk") or getattr(v, f.name) is not None
                }
            return v

        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("joints", "links"):
                out[f.name] = [  # a joint without a drive: as before drives (stable digests)
                    {
                        g.name: conv(getattr(it, g.name))
                        for g in fields(it)
                        if g.name != "drive" or getattr(it, g.name) is not None
                    }
                    for it in v
                ]
            elif f.name != "source":
                out[f.name] = conv(v)
        return out

    def digest(self) -> str:
        """A short hash of everything that affects the dynamics (not ``source``)."""
        blob = json.dumps(self.to_dict(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]
