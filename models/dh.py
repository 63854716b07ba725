"""Robots from Denavit-Hartenberg parameters (standard and modified conventions)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from models.description import Joint, JointLimits, Link, Robot
from models.errors import InputError
from models.spatial import homogeneous, matrix_to_rpy, rot_x, rot_z
from models.validation import finite_number, real_array


@dataclass(frozen=True)
class DHRow:
    """One DH row. Lengths [m], angles [rad]. ``type`` is 'revolute' (q adds to θ) or
    'prismatic' (q adds to d). Inertial data is given in the DH link frame of the
    convention in use."""

    a: float = 0.0
    alpha: float = 0.0
    d: float = 0.0
    theta: float = 0.0
    type: str = "revolute"
    mass: float = 0.0
    com: Sequence[float] = (0.0, 0.0, 0.0)
    inertia: Sequence = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    limits: JointLimits = JointLimits()
    viscous: float = 0.0
    coulomb: float = 0.0
    armature: float = 0.0


_FIELDS = tuple(f.name for f in fields(DHRow))


def _row(i: int, r) -> DHRow:
    """Row ``i`` (1-based) as a checked DHRow; ValueError naming the row and field."""
    if isinstance(r, dict):
        unknown = [k for k in r if k not in _FIELDS]
        if unknown:
            raise InputError(
                f"from_dh: row {i}: unknown field '{unknown[0]}' (fields: {_FIELDS})",
                field=f"from_dh: row {i}: fields",
                value=unknown[0],
                rule=f"must be one of {_FIELDS}",
            )
        r = DHRow(**r)
    if not isinstance(r, DHRow):
        raise InputError.broken(
            f"from_dh: row {i}", r, "must be a DHRow or dict", got=type(r).__name__
        )
    for k in ("a", "alpha", "d", "theta"):
        finite_number(f"from_dh: row {i}: {k}", getattr(r, k))
    for k in ("mass", "viscous", "coulomb", "armature"):
        finite_number(f"from_dh: row {i}: {k}", getattr(r, k))  # signs: Link and Joint
    for k, shape in (("com", (3,)), ("inertia", (3, 3))):
        v = getattr(r, k)
        a = real_array(f"from_dh: row {i}: {k}", v)
        if a.shape != shape:
            raise InputError.broken(
                f"from_dh: row {i}: {k}", v, f"must have shape {shape}", got=a.shape
            )
        if not np.all(np.isfinite(a)):
            raise InputError.broken(f"from_dh: row {i}: {k}", v, "must be finite", got=a.tolist())
    if r.type not in ("revolute", "prismatic"):
        raise InputError(
            f"from_dh: row {i}: unknown joint type {r.type!r} (expected 'revolute' or 'prismatic')",
            field=f"from_dh: row {i}: type",
            value=r.type,
            rule="must be 'revolute' or 'prismatic'",
        )
    return r


def _split(T):
    R = T[:3, :3].copy()
    R[np.abs(R) < 1e-15] = 0.0
    return T[:3, 3].copy(), matrix_to_rpy(R)


def from_dh(
    rows: Sequence[DHRow | dict],
    *,
    convention: str = "standard",
    name: str = "dh_robot",
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
) -> Robot:
    """Build a :class:`Robot` from DH rows.

    Parameters
    ----------
    rows : sequence of DHRow or dict
        One row per joint (lengths [m], angles [rad], inertial data in the DH link frame);
        a dict takes the :class:`DHRow` field names.
    convention : {"standard", "modified"}
        * ``standard``: T_{i-1,i} = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i); link i's frame sits at
          its far end. The tool frame is the last DH frame.
        * ``modified`` (Craig): T_{i-1,i} = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i) Tz(d_i); row i
          holds α_{i-1}, a_{i-1}; link i's frame sits at joint i.
    name : str
        The robot's name.
    gravity : (3,) array_like
        Gravity [m/s²] in the base frame.

    Returns
    -------
    Robot
        One joint and one link per row.

    Examples
    --------
    >>> arm = models.from_dh([{"a": 1.0, "mass": 1.0, "com": (-0.5, 0, 0)},
    ...                       {"a": 1.0, "mass": 1.0, "com": (-0.5, 0, 0)}])
    >>> arm.n_dof, arm.joint_names
    (2, ['joint1', 'joint2'])
    """
    if not isinstance(convention, str) or convention not in ("standard", "modified"):
        raise InputError.broken(
            "from_dh: convention", convention, "must be 'standard' or 'modified'"
        )
    if isinstance(rows, (str, bytes, dict, DHRow)) or not hasattr(rows, "__iter__"):
        raise InputError.broken("from_dh: rows", rows, "must be a sequence of DHRow or dict")
    rows = [_row(i, r) for i, r in enumerate(rows, start=1)]
    if not rows:
        raise InputError(
            "from_dh: rows must not be empty",
            field="from_dh: rows",
            value=rows,
            rule="must not be empty",
        )
    joints, links = [], []
    pre = np.eye(4)  # constant transform from the previous link frame to this joint's base
    for i, r in enumerate(rows, start=1):
        com = np.asarray(r.com, dtype=float)
        inertia = np.asarray(r.inertia, dtype=float)
        if convention == "standard":
            # A_i = Rz(θ+q) Tz(d) Tx(a) Rx(α) (revolute) or Rz(θ) Tz(d+q) Tx(a) Rx(α)
            # (prismatic). The joint frame is where q acts; `post` leads on to DH frame i.
            origin = pre @ homogeneous(rot_z(r.theta))
            if r.type == "revolute":
                post = (
                    homogeneous(p=[0, 0, r.d])
                    @ homogeneous(p=[r.a, 0, 0])
                    @ homogeneous(rot_x(r.alpha))
                )
            else:
                origin = origin @ homogeneous(p=[0, 0, r.d])
                post = homogeneous(p=[r.a, 0, 0]) @ homogeneous(rot_x(r.alpha))
            # inertial data are given in DH frame i = joint frame · post
            Rp, pp = post[:3, :3], post[:3, 3]
            com_j = Rp @ com + pp
            inertia_j = Rp @ inertia @ Rp.T
            pre = post
        else:
            # A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i+q) Tz(d_i); link i's frame is the joint frame
            origin = (
                pre
                @ homogeneous(rot_x(r.alpha))
                @ homogeneous(p=[r.a, 0, 0])
                @ homogeneous(rot_z(r.theta))
                @ homogeneous(p=[0, 0, r.d])
            )
            com_j, inertia_j = com, inertia
            pre = np.eye(4)
        xyz, rpy = _split(origin)
        jname, lname = f"joint{i}", f"link{i}"
        joints.append(
            Joint(
                jname,
                r.type,
                axis=(0.0, 0.0, 1.0),
                origin_xyz=xyz,
                origin_rpy=rpy,
                limits=r.limits,
                viscous=r.viscous,
                coulomb=r.coulomb,
                armature=r.armature,
            )
        )
        links.append(Link(lname, r.mass, com_j, inertia_j))
    txyz, trpy = _split(pre)
    return Robot(name, tuple(joints), tuple(links), gravity=gravity, tool_xyz=txyz, tool_rpy=trpy)
