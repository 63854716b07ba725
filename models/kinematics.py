"""Symbolic forward passes over a serial chain (CasADi SX).

Two passes, both linear in the number of joints:

* :func:`body_velocities` works in link coordinates only. It carries each link's angular
  velocity ω_i, origin velocity v_i and the gravity vector g_i in frame ``i``, plus the
  scalar s_i = g·p_i (gravity times the world position of the frame origin). That is all
  the Lagrangian needs, and it never forms a world rotation matrix. Constant rotations cost
  nothing when they are signed permutations, and an origin rotation about the joint's own
  axis is folded into the joint angle (:func:`joint_rotation`).
* :func:`world_frames` composes world poses for forward kinematics, and
  :func:`frame_jacobian` the world-axes Jacobian of any link frame (the tool's included).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from models.description import Joint, Robot
from models.spatial import axis_angle, rpy_to_matrix


def _is(r, value: float) -> bool:
    """True if ``r`` is exactly the number ``value``.

    Description fields are numbers, except when :mod:`models.closed_form` keeps physical
    parameters symbolic: then an entry may be an SX scalar, which is never "known" to be
    0 or 1 unless it is a numeric constant.
    """
    if isinstance(r, cs.SX):
        return bool(r.is_constant()) and float(r) == value
    return r == value


def _nonzero(a) -> bool:
    """``np.any(a)`` that also accepts object arrays holding SX entries."""
    a = np.asarray(a)
    if a.dtype != object:
        return bool(np.any(a))
    return any(not _is(r, 0.0) for r in a.flat)


def _vector(a) -> cs.SX:
    """A numeric or object (SX-holding) 3-vector as an SX column."""
    a = np.asarray(a)
    return cs.SX(a) if a.dtype != object else cs.vertcat(*a.tolist())


def _mul(R: np.ndarray, x):
    """Constant (3,3) numpy matrix times a 3-vector of SX, skipping exact zeros and ones."""
    out = []
    for i in range(3):
        e = 0
        for j in range(3):
            r = R[i, j]
            if _is(r, 0.0):
                continue
            term = x[j] if _is(r, 1.0) else (-x[j] if _is(r, -1.0) else r * x[j])
            e = term if isinstance(e, int) and e == 0 else e + term
        out.append(e)
    return cs.vertcat(*out)


def _dot(c: np.ndarray, x):
    e = 0
    for j in range(3):
        if not _is(c[j], 0.0):
            term = x[j] if _is(c[j], 1.0) else c[j] * x[j]
            e = term if isinstance(e, int) and e == 0 else e + term
    return e


def _cross(a, b):
    return cs.vertcat(
        a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    )


def _cross_const(a, c: np.ndarray):
    """a × c for symbolic a and constant c."""
    return cs.vertcat(
        _dot(np.array([0.0, c[2], -c[1]]), a),
        _dot(np.array([-c[2], 0.0, c[0]]), a),
        _dot(np.array([c[1], -c[0], 0.0]), a),
    )


def _is_signed_permutation(R: np.ndarray) -> bool:
    return bool(np.all((R == 0.0) | (np.abs(R) == 1.0)))


def joint_rotation(joint: Joint) -> tuple[np.ndarray, float]:
    """(R_fixed, θ) with R_origin · Rot(axis, q) = R_fixed · Rot(axis, q + θ).

    When the origin rotation of a revolute joint is a rotation about the joint's own axis
    (UR-style ``rpy="0 1.5707963 0"`` with ``axis="0 1 0"``), it is absorbed into the joint
    angle: R_fixed = I and sin/cos are taken of q + θ, which saves the constant rotation.
    Signed permutations (exact quarter turns) cost nothing and are kept as they are.
    """
    R_o = rpy_to_matrix(joint.origin_rpy)
    a = joint.axis
    if joint.type == "revolute" and not _is_signed_permutation(R_o) and np.array_equal(R_o @ a, a):
        axial = 0.5 * np.array(
            [R_o[2, 1] - R_o[1, 2], R_o[0, 2] - R_o[2, 0], R_o[1, 0] - R_o[0, 1]]
        )
        theta = float(np.arctan2(a @ axial, 0.5 * (np.trace(R_o) - 1.0)))
        return np.eye(3), theta
    return R_o, 0.0


def _rot_transpose_times(joint: Joint, q_i, x):
    """(R_origin · R_joint(q))ᵀ x = R_joint(q + θ)ᵀ (R_fixedᵀ x), see :func:`joint_rotation`."""
    R_f, theta = joint_rotation(joint)
    y = x if np.array_equal(R_f, np.eye(3)) else _mul(R_f.T, x)
    if joint.type == "prismatic":
        return y
    a = joint.axis
    angle = q_i + theta if theta != 0.0 else q_i
    c, s = cs.cos(angle), cs.sin(angle)
    # Rodrigues for Rᵀ y = c y - s (a × y) + (1 - c)(a·y) a
    ay = _dot(a, y)
    axy = cs.vertcat(
        _dot(np.array([0.0, -a[2], a[1]]), y),
        _dot(np.array([a[2], 0.0, -a[0]]), y),
        _dot(np.array([-a[1], a[0], 0.0]), y),
    )
    out = []
    for k in range(3):
        e = c * y[k] - s * axy[k]
        if a[k] != 0.0:
            e = e + (1 - c) * ay * a[k]
        out.append(e)
    # Axis-aligned joints simplify exactly: the component along the axis is unchanged.
    if np.count_nonzero(a) == 1:
        k = int(np.flatnonzero(a)[0])
        out[k] = y[k]
    return cs.vertcat(*out)


@dataclass
class LinkState:
    """Quantities of link ``i`` in its own frame (all CasADi SX)."""

    omega: cs.SX  # (3,) angular velocity [rad/s]
    v: cs.SX  # (3,) velocity of the frame origin [m/s]
    g: cs.SX  # (3,) gravity vector [m/s²]
    s: cs.SX  # scalar g·p_origin [m²/s²]


def body_velocities(
    robot: Robot, q, qd, base_velocity=None, *, gravity: bool = True
) -> list[LinkState]:
    """One base-to-tip pass giving each link's :class:`LinkState`.

    ``base_velocity`` (3,) SX is the velocity of the base origin in base coordinates (zero
    when omitted); :func:`models.lagrange.derive` uses it to enter gravity as a base
    acceleration. ``gravity=False`` skips g_i and s_i (they are then ``None``).

    Joint ``origin_xyz`` and ``robot.gravity`` may hold SX entries (object arrays; symbolic
    physical parameters); axes and ``origin_rpy`` must be numeric.
    """
    omega = cs.SX.zeros(3)
    v = cs.SX.zeros(3) if base_velocity is None else base_velocity
    g = _vector(robot.gravity) if gravity else None
    s = cs.SX(0) if gravity else None
    states = []
    for i, joint in enumerate(robot.joints):
        p_o = joint.origin_xyz
        # velocity of the new origin, still in parent coordinates
        v_parent = v + _cross_const(omega, p_o) if _nonzero(p_o) else v
        if gravity:
            s = s + _dot(p_o, g) if _nonzero(p_o) else s
        if joint.type == "prismatic":
            R_o = rpy_to_matrix(joint.origin_rpy)
            d = R_o @ joint.axis  # axis in parent coordinates
            v_parent = v_parent + _cross_const(omega, d) * q[i]
            if gravity:
                s = s + _dot(d, g) * q[i]
        omega_i = _rot_transpose_times(joint, q[i], omega)
        v_i = _rot_transpose_times(joint, q[i], v_parent)
        if gravity:
            g = _rot_transpose_times(joint, q[i], g)
        a = joint.axis
        if joint.type == "revolute":
            omega_i = omega_i + cs.SX(a) * qd[i]
        else:
            v_i = v_i + cs.SX(a) * qd[i]
        omega, v = omega_i, v_i
        states.append(LinkState(omega, v, g, s))
    return states


def link_kinetic_energy(mass, com, inertia, st: LinkState):
    """Kinetic energy [J] of one rigid body from its frame's ω and origin velocity v.

    Uses the body's inertia about the frame origin, so no centre-of-mass velocity is formed:
    K = ½ m v·v + v·(ω × m c) + ½ ωᵀ I_o ω,  I_o = I_c + m (|c|² 1 − c cᵀ).
    ``mass``, ``com`` and ``inertia`` may hold SX entries (symbolic physical parameters).
    """
    w, v = st.omega, st.v
    com = np.asarray(com)
    inertia = np.asarray(inertia)
    if _is(mass, 0.0) and not _nonzero(inertia):
        return 0
    cc = sum(com[k] * com[k] for k in range(3))
    symbolic = any(isinstance(x, cs.SX) for x in (mass, *com.flat, *inertia.flat))
    h = np.empty(3, dtype=object if symbolic else float)
    for k in range(3):
        h[k] = mass * com[k]
    I_o = [
        [inertia[i, j] + mass * ((cc if i == j else 0.0) - com[i] * com[j]) for j in range(3)]
        for i in range(3)
    ]
    K = 0
    if not _is(mass, 0.0):
        K = 0.5 * mass * cs.dot(v, v)
    if _nonzero(h):
        K = K + cs.dot(v, _cross_const(w, h))
    for i in range(3):
        for j in range(i, 3):
            if not _is(I_o[i][j], 0.0):
                coef = 0.5 * I_o[i][i] if i == j else I_o[i][j]
                K = K + coef * (w[i] * w[j])
    return K


def link_energy(mass: float, com: np.ndarray, inertia: np.ndarray, st: LinkState):
    """Kinetic and potential energy [J] of one rigid body given its frame's LinkState.

    ``mass``, ``com`` and ``inertia`` may hold SX entries (symbolic physical parameters).
    """
    if _is(mass, 0.0) and not _nonzero(inertia):
        return 0, 0
    vc = st.v + _cross_const(st.omega, com) if _nonzero(com) else st.v
    K = 0
    if not _is(mass, 0.0):
        K = 0.5 * mass * cs.dot(vc, vc)
    if _nonzero(inertia):
        Iw = _mul(inertia, st.omega)
        K = K + 0.5 * cs.dot(st.omega, Iw)
    P = -mass * (st.s + _dot(com, st.g)) if not _is(mass, 0.0) else 0
    return K, P


def joint_transform(joint: Joint, q_i):
    """4x4 SX transform T_{parent,child}(q_i)."""
    if joint.type == "revolute":
        R_f, theta = joint_rotation(joint)
        R_q = axis_angle(joint.axis, q_i + theta if theta != 0.0 else q_i)
        R = R_q if np.array_equal(R_f, np.eye(3)) else cs.mtimes(cs.SX(R_f), R_q)
        p = cs.SX(joint.origin_xyz)
    else:
        R_o = rpy_to_matrix(joint.origin_rpy)
        R = cs.SX(R_o)
        p = cs.SX(joint.origin_xyz) + cs.SX(R_o @ joint.axis) * q_i
    T = cs.SX.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def world_frames(robot: Robot, q) -> tuple[list, cs.SX]:
    """World poses (4x4 SX) of every link frame and of the tool frame."""
    T = cs.SX.eye(4)
    frames = []
    for i, joint in enumerate(robot.joints):
        T = cs.mtimes(T, joint_transform(joint, q[i]))
        frames.append(T)
    T_tool = cs.SX.eye(4)
    T_tool[:3, :3] = cs.SX(rpy_to_matrix(robot.tool_rpy))
    T_tool[:3, 3] = cs.SX(robot.tool_xyz)
    return frames, cs.mtimes(T, T_tool)


def frame_jacobian(robot: Robot, frames: list, T_frame, link: int) -> cs.SX:
    """(6, n) world-axes Jacobian of a frame rigidly attached to link ``link`` (its pose
    ``T_frame``, 4x4 SX): rows are the frame origin's linear velocity [m/s], then the
    angular velocity [rad/s]; joints after ``link`` have zero columns."""
    n = robot.n_dof
    J = cs.SX.zeros(6, n)
    p_frame = T_frame[:3, 3]
    for i, joint in enumerate(robot.joints[: link + 1]):
        T = frames[i]
        a_w = cs.mtimes(T[:3, :3], cs.SX(joint.axis))
        if joint.type == "revolute":
            J[:3, i] = _cross(a_w, p_frame - T[:3, 3])
            J[3:, i] = a_w
        else:
            J[:3, i] = a_w
    return J


def geometric_jacobian(robot: Robot, q, frames: list, T_tool) -> cs.SX:
    """(6, n) world-frame Jacobian of the tool: rows are linear [m/s] then angular [rad/s]."""
    return frame_jacobian(robot, frames, T_tool, robot.n_dof - 1)
