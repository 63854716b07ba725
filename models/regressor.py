"""The inertial parameters π of a chain and the pieces of τ that are linear in them.

The Lagrange-Euler equations are linear in the standard inertial parameters, τ = Y(q, q̇, q̈) π.
Per link, about the link frame origin and in link axes (Pinocchio's order):

    [m, m·c_x, m·c_y, m·c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz],   I = I_c + m (cᵀc·1 − c cᵀ),

then per joint its viscous friction b [N·m·s/rad], Coulomb friction f_c [N·m] and armature
I_a [kg·m²] (``joint.viscous``, ``joint.coulomb``, ``joint.armature``), so π has 13·n
entries. :func:`models.derive` builds the regressor Y = ∂τ/∂π from the kinetic energy of
:func:`kinetic_energy_in` (linear in π) and the friction of :func:`friction_in`, by the same
moving-base Lagrangian as τ itself; Y holds no π, so it is exact.

These are not :attr:`models.Dynamics.parameter_names` (the model parameters kept symbolic,
such as ``payload_mass``); a payload folds into the last link's π here (:func:`inertial_parameters`).
"""

from __future__ import annotations

import dataclasses

import casadi as cs
import numpy as np

from models.description import Link, Robot
from models.errors import InputError
from models.kinematics import LinkState

#: Names of a link's ten parameters, in order (Pinocchio's ``Inertia.toDynamicParameters``).
LINK_PARAMETERS = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: Names of a joint's three parameters, in order.
JOINT_PARAMETERS = ("viscous", "coulomb", "armature")
#: Units of each parameter, by name.
PARAMETER_UNITS = {
    "m": "kg",
    **{k: "kg·m" for k in ("mcx", "mcy", "mcz")},
    **{k: "kg·m²" for k in ("Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")},
    "viscous": "N·m·s/rad",
    "coulomb": "N·m",
    "armature": "kg·m²",
}


def n_inertial_parameters(robot: Robot) -> int:
    """13·n: ten per link, three per joint."""
    return 13 * robot.n_dof


def inertial_parameter_names(robot: Robot) -> tuple[str, ...]:
    """Names of π: ``"<link>.m"``, ``"<link>.mcx"``, ..., then ``"<joint>.viscous"``, ..."""
    links = [f"{lk.name}.{p}" for lk in robot.links for p in LINK_PARAMETERS]
    joints = [f"{j.name}.{p}" for j in robot.joints for p in JOINT_PARAMETERS]
    return (*links, *joints)


def link_parameters(mass: float, com, inertia) -> np.ndarray:
    """(10,) parameters of one body about its frame origin from m [kg], c (3,) [m] and the
    inertia (3, 3) [kg·m²] about the centre of mass."""
    c = np.asarray(com, dtype=float)
    I_o = np.asarray(inertia, dtype=float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array(
        [mass, *(mass * c), I_o[0, 0], I_o[0, 1], I_o[1, 1], I_o[0, 2], I_o[1, 2], I_o[2, 2]]
    )


def inertial_parameters(robot: Robot, *, payload_mass: float = 0.0) -> np.ndarray:
    """(13·n,) π of ``robot`` (order of :func:`inertial_parameter_names`).

    A point payload of ``payload_mass`` [kg] at the tool frame origin is added to the last
    link's ten parameters (it moves with that link, so the regressor cannot tell it apart).
    """
    pi = [link_parameters(lk.mass, lk.com, lk.inertia) for lk in robot.links]
    if payload_mass:
        pi[-1] = pi[-1] + link_parameters(payload_mass, robot.tool_xyz, np.zeros((3, 3)))
    joints = [[j.viscous, j.coulomb, j.armature] for j in robot.joints]
    return np.concatenate([*pi, np.asarray(joints, dtype=float).reshape(-1)])


def link_from_parameters(name: str, p: np.ndarray) -> Link:
    """The :class:`Link` whose ten parameters (about the frame origin) are ``p``.

    Raises :class:`~models.errors.InputError` (naming the link) when the mass is not
    positive or the inertia about the centre of mass is not physical.
    """
    p = np.asarray(p, dtype=float)
    m = float(p[0])
    if not m > 0:
        raise InputError(
            f"link '{name}': identified mass {m:g} kg is not positive",
            field=f"link '{name}': mass",
            value=m,
            rule="must be > 0 to make a link from its parameters",
        )
    c = p[1:4] / m
    I_o = inertia_matrix(p)
    I_c = I_o - m * (c @ c * np.eye(3) - np.outer(c, c))
    return Link(name, mass=m, com=c, inertia=I_c)


def inertia_matrix(p: np.ndarray) -> np.ndarray:
    """(3, 3) inertia about the frame origin from one link's ten parameters."""
    xx, xy, yy, xz, yz, zz = p[4:10]
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def pseudo_inertia(p: np.ndarray) -> np.ndarray:
    """(4, 4) pseudo-inertia J = [[½tr(I)·1 − I, h], [hᵀ, m]] of one link's ten parameters
    (Wensing et al., 2017): the link is physically realisable iff J ≻ 0 (J ⪰ 0 for limits
    such as point masses)."""
    I_o = inertia_matrix(p)
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(I_o) * np.eye(3) - I_o
    J[:3, 3] = J[3, :3] = p[1:4]
    J[3, 3] = p[0]
    return J


def robot_with_parameters(robot: Robot, pi: np.ndarray, *, name: str | None = None) -> Robot:
    """A copy of ``robot`` whose links and joint friction/armature are those of ``pi``
    (13·n,); raises InputError for a link that is not physical (see
    :func:`link_from_parameters`) or negative friction/armature."""
    pi = np.asarray(pi, dtype=float).reshape(-1)
    n = robot.n_dof
    if pi.shape != (13 * n,):
        raise InputError.bad_shape(
            "inertial parameters", pi, f"({13 * n},)", pi.shape, rule=f"must have shape ({13 * n},)"
        )
    out = robot if name is None else dataclasses.replace(robot, name=name)
    for i, lk in enumerate(robot.links):
        new = link_from_parameters(lk.name, pi[10 * i : 10 * i + 10])
        out = out.replace_link(lk.name, mass=new.mass, com=new.com, inertia=new.inertia)
    friction = pi[10 * n :].reshape(n, 3)
    for j, (b, fc, ia) in zip(robot.joint_names, friction):
        out = out.replace_joint(j, viscous=float(b), coulomb=float(fc), armature=float(ia))
    return out


def kinetic_energy_in(pi: cs.SX, states: list[LinkState], qd: cs.SX) -> cs.SX:
    """Kinetic energy [J] linear in the symbols ``pi`` (13·n,), from each link frame's
    angular velocity ω and origin velocity v (``states``, link axes), plus the armature's
    ½·I_a·q̇²:  K_i = ½ m v·v + v·(ω × h) + ½ ωᵀ I_o ω."""
    n = len(states)
    K = 0
    for i, st in enumerate(states):
        p = pi[10 * i : 10 * i + 10]
        w, v = st.omega, st.v
        m, h = p[0], p[1:4]
        xx, xy, yy, xz, yz, zz = (p[k] for k in range(4, 10))
        Iw = cs.vertcat(
            xx * w[0] + xy * w[1] + xz * w[2],
            xy * w[0] + yy * w[1] + yz * w[2],
            xz * w[0] + yz * w[1] + zz * w[2],
        )
        wxh = cs.vertcat(
            w[1] * h[2] - w[2] * h[1], w[2] * h[0] - w[0] * h[2], w[0] * h[1] - w[1] * h[0]
        )
        K = K + 0.5 * m * cs.dot(v, v) + cs.dot(v, wxh) + 0.5 * cs.dot(w, Iw)
    armature = pi[10 * n + 2 :: 3]
    return K + 0.5 * cs.dot(armature, qd * qd)


def friction_in(pi: cs.SX, qd: cs.SX, coulomb_smoothing: float) -> cs.SX:
    """(n,) friction b·q̇ + f_c·tanh(q̇/ε) linear in the symbols ``pi`` (13·n,)."""
    n = qd.shape[0]
    viscous = pi[10 * n :: 3]
    coulomb = pi[10 * n + 1 :: 3]
    return viscous * qd + coulomb * cs.tanh(qd / coulomb_smoothing)


__all__ = [
    "JOINT_PARAMETERS",
    "LINK_PARAMETERS",
    "PARAMETER_UNITS",
    "friction_in",
    "inertia_matrix",
    "inertial_parameter_names",
    "inertial_parameters",
    "kinetic_energy_in",
    "link_from_parameters",
    "link_parameters",
    "n_inertial_parameters",
    "pseudo_inertia",
    "robot_with_parameters",
]
