"""The Lagrange-Euler derivation: τ = d/dt(∂L/∂q̇) − ∂L/∂q by AD.

Nothing here is hand-expanded. The Lagrangian comes from one forward pass
(:func:`models.kinematics.body_velocities`); ∂L/∂q̇ and ∂L/∂q come from one reverse-mode
sweep, and the time derivative of ∂L/∂q̇ is one forward-mode directional derivative of that
gradient along the state's time derivative.

:func:`derive` enters gravity by the equivalence principle: a uniform field g acting on a
fixed base gives the same joint torques as free space with the base accelerating at −g.
The Lagrangian is then the kinetic energy K(q, q̇, v₀) of the arm on a base moving with
velocity v₀, and τ is evaluated at the instant v₀ = 0, v̇₀ = −g:

    τ = [∂/∂(q, q̇, v₀) (∂K/∂q̇)] · (q̇, q̈, −g) − ∂K/∂q     at v₀ = 0.

This equals the L = K − P form (P = −Σ m g·p_c, see :func:`energies`/:func:`euler_lagrange`),
costs no gravity pass, and lets the gravity terms ride on the velocity sweep. The potential
energy P is still built (lazily) for ``potential_energy``, ``gravity`` = ∂P/∂q and
``lagrangian``.

Non-conservative terms added to τ:

* viscous friction  b·q̇;
* Coulomb friction  f_c·tanh(q̇/ε), a smooth approximation of f_c·sign(q̇) with
  ``coulomb_smoothing`` ε [rad/s or m/s] (default 0.01);
* armature (reflected rotor inertia) I_a, entered as the rotor kinetic energy ½·I_a·q̇², so
  it appears as I_a·q̈ in τ and on the diagonal of M.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import casadi as cs
import numpy as np

from models.description import Robot
from models.dynamics import Dynamics
from models.errors import InputError
from models.kinematics import (
    LinkState,
    _cross_const,
    _dot,
    body_velocities,
    geometric_jacobian,
    link_energy,
    link_kinetic_energy,
    world_frames,
)
from models.regressor import friction_in, kinetic_energy_in, n_inertial_parameters
from models.validation import PARAMETERS, check_parameter, positive


class LazyMap(Mapping):
    """A read-only mapping whose values are computed on first access and then kept."""

    def __init__(self):
        self._values: dict = {}
        self._makers: dict = {}

    def set(self, key, value):
        self._values[key] = value

    def lazy(self, key, maker):
        self._makers[key] = maker

    def __getitem__(self, key):
        if key not in self._values:
            if key not in self._makers:
                raise KeyError(key)
            self._values[key] = self._makers[key]()
        return self._values[key]

    def __iter__(self):
        return iter(k for k in {**self._makers, **self._values} if not str(k).startswith("_"))

    def __len__(self):
        return sum(1 for _ in self)


def _cholesky_solve(M: cs.SX, b: cs.SX) -> cs.SX:
    """Solve M x = b for symmetric positive definite M by an unrolled Cholesky factorisation.

    Only the lower triangle of M is read. The reciprocals of the diagonal of L are formed
    once, so the factorisation and both triangular solves cost n square roots and n
    divisions in all.
    """
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    inv = [None] * n
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        inv[j] = 1 / cs.sqrt(s)
        L[j][j] = s * inv[j]
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s * inv[j]
    y = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s * inv[i]
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s * inv[i]
    return cs.vertcat(*x)


def moving_base_kinetic_energy(robot: Robot, q, qd, v0, *, payload_mass=None) -> cs.SX:
    """Kinetic energy K(q, q̇, v₀) [J] of the arm on a base translating with velocity v₀.

    Includes an optional point payload at the tool frame origin and the armature's rotor
    energy ½·I_a·q̇². At v₀ = 0 this is the arm's kinetic energy.
    """
    states = body_velocities(robot, q, qd, base_velocity=v0, gravity=False)
    K = 0
    for link, st in zip(robot.links, states):
        K = K + link_kinetic_energy(link.mass, link.com, link.inertia, st)
    if payload_mass is not None:
        ts = _tool_state(robot, LinkState(states[-1].omega, states[-1].v, None, None))
        K = K + 0.5 * payload_mass * cs.dot(ts.v, ts.v)
    armature = np.array([j.total_armature for j in robot.joints])
    if np.any(armature):
        K = K + 0.5 * cs.dot(cs.SX(armature), qd * qd)
    return cs.SX(K)


def potential_energy(robot: Robot, q, *, payload_mass=None) -> cs.SX:
    """Gravitational potential energy P(q) = −Σ m g·p_c [J] (links and optional payload)."""
    return energies(robot, q, cs.SX.zeros(q.shape[0]), payload_mass=payload_mass)[1]


def euler_lagrange_moving_base(K, q, qd, qdd, v0, gravity) -> cs.SX:
    """(n,) τ from K(q, q̇, v₀) with gravity entered as the base acceleration v̇₀ = −g.

    ``gravity`` (3,) [m/s²] in base coordinates; τ is evaluated at v₀ = 0 (module doc).
    """
    n = q.shape[0]
    grad = cs.gradient(K, cs.vertcat(q, qd))  # one reverse sweep
    x = cs.vertcat(q, qd, v0)
    xdot = cs.vertcat(qd, qdd, -cs.SX(gravity))
    tau = cs.jtimes(grad[n:], x, xdot) - grad[:n]  # one forward sweep
    return cs.substitute(tau, v0, cs.SX.zeros(3))


def _tool_state(robot: Robot, st: LinkState) -> LinkState:
    """LinkState of the tool frame origin (velocity expressed in the last link frame)."""
    c = robot.tool_xyz
    v = st.v + _cross_const(st.omega, c) if np.any(c) else st.v
    s = st.s + _dot(c, st.g) if (np.any(c) and st.s is not None) else st.s
    return LinkState(st.omega, v, st.g, s)


def energies(robot: Robot, q, qd, *, payload_mass=None) -> tuple[cs.SX, cs.SX]:
    """Kinetic and potential energy K, P [J] (SX scalars) from one forward pass.

    Sums the links, an optional point payload of mass ``payload_mass`` (number or SX) at
    the tool frame origin, and the armature's rotor energy ½·I_a·q̇². ``robot`` may be a
    description whose physical fields hold SX entries (see :mod:`models.symbolic_parameters`).
    """
    states = body_velocities(robot, q, qd)
    K = 0
    P = 0
    for link, st in zip(robot.links, states):
        Ki, Pi = link_energy(link.mass, link.com, link.inertia, st)
        K = K + Ki
        P = P + Pi
    if payload_mass is not None:
        ts = _tool_state(robot, states[-1])
        K = K + 0.5 * payload_mass * cs.dot(ts.v, ts.v)
        P = P - payload_mass * ts.s
    armature = np.array([j.total_armature for j in robot.joints])
    if np.any(armature):
        K = K + 0.5 * cs.dot(cs.SX(armature), qd * qd)
    return cs.SX(K), cs.SX(P)


def joint_friction(robot: Robot, qd, coulomb_smoothing: float) -> cs.SX:
    """(n,) friction torque b·q̇ + f_c·tanh(q̇/ε) [N·m or N]."""
    viscous = np.array([j.viscous for j in robot.joints])
    coulomb = np.array([j.coulomb for j in robot.joints])
    return cs.SX(viscous) * qd + cs.SX(coulomb) * cs.tanh(qd / coulomb_smoothing)


def euler_lagrange(L, q, qd, qdd) -> cs.SX:
    """(n,) τ = d/dt(∂L/∂q̇) − ∂L/∂q by AD, for the Lagrangian ``L`` (SX scalar)."""
    n = q.shape[0]
    grad = cs.gradient(L, cs.vertcat(q, qd))  # one reverse sweep: (∂L/∂q, ∂L/∂q̇)
    ddt_dL_dqd = cs.jtimes(grad[n:], cs.vertcat(q, qd), cs.vertcat(qd, qdd))
    return ddt_dL_dqd - grad[:n]


def motion_expressions(K, P, friction, q, qd, qdd) -> LazyMap:
    """The equations of motion as SX expressions, from K, P [J] and the friction torque.

    Keys: ``inverse_dynamics`` (τ), ``friction``, ``kinetic_energy``, ``potential_energy``,
    ``lagrangian`` and, built on first use (a 32-dof Coriolis matrix is large),
    ``mass_matrix``, ``gravity``, ``bias`` and ``coriolis``.
    """
    L = K - P
    tau = euler_lagrange(L, q, qd, qdd) + friction
    zeros = cs.SX.zeros(q.shape[0])
    ex = LazyMap()
    ex.set("inverse_dynamics", tau)
    ex.set("friction", friction)
    ex.set("kinetic_energy", K)
    ex.set("potential_energy", P)
    ex.set("lagrangian", L)

    def mass_matrix():
        M = cs.jacobian(cs.gradient(K, qd), qd)
        return 0.5 * (M + M.T)  # exact symmetry

    def coriolis():
        M = ex["mass_matrix"]
        Jq = cs.jacobian(cs.mtimes(M, qd), q)
        return 0.5 * (cs.jtimes(M, q, qd) + Jq - Jq.T)

    ex.lazy("mass_matrix", mass_matrix)
    ex.lazy("gravity", lambda: cs.gradient(P, q))
    ex.lazy("bias", lambda: cs.substitute(tau, qdd, zeros))
    ex.lazy("coriolis", coriolis)
    return ex


def _moving_base_expressions(robot: Robot, q, qd, qdd, friction, payload) -> LazyMap:
    """Like :func:`motion_expressions`, with τ, bias and M from the moving-base Lagrangian."""
    n = q.shape[0]
    v0 = cs.SX.sym("v0", 3)
    zero3 = cs.SX.zeros(3)
    K_moving = moving_base_kinetic_energy(robot, q, qd, v0, payload_mass=payload)
    K = cs.substitute(K_moving, v0, zero3)
    tau = euler_lagrange_moving_base(K_moving, q, qd, qdd, v0, robot.gravity) + friction
    ex = LazyMap()
    ex.set("inverse_dynamics", tau)
    ex.set("friction", friction)
    ex.set("kinetic_energy", K)
    ex.lazy("potential_energy", lambda: potential_energy(robot, q, payload_mass=payload))
    ex.lazy("lagrangian", lambda: K - ex["potential_energy"])

    def bias():
        # τ at q̈ = 0, built with a zero seed so that no q̈ term is ever formed
        zeros = cs.SX.zeros(n)
        return euler_lagrange_moving_base(K_moving, q, qd, zeros, v0, robot.gravity) + friction

    def mass_matrix():
        # Hessian of K in q̇: CasADi builds it symmetric (upper part mirrored)
        return cs.hessian(K, qd)[0]

    def coriolis():
        M = ex["mass_matrix"]
        Jq = cs.jacobian(cs.mtimes(M, qd), q)
        return 0.5 * (cs.jtimes(M, q, qd) + Jq - Jq.T)

    ex.lazy("mass_matrix", mass_matrix)
    ex.lazy("gravity", lambda: cs.gradient(ex["potential_energy"], q))
    ex.lazy("bias", bias)
    ex.lazy("coriolis", coriolis)
    return ex


def _add_kinematics(ex: LazyMap, robot: Robot, q: cs.SX, tau_in: cs.SX) -> None:
    """Lazy entries of ``ex`` besides the dynamics: forward dynamics (by Cholesky), tool
    pose and Jacobian, link poses and centres of mass."""
    ex.lazy("forward_dynamics", lambda: _cholesky_solve(ex["mass_matrix"], tau_in - ex["bias"]))
    ex.lazy("_frames", lambda: world_frames(robot, q))
    ex.lazy("tool_pose", lambda: ex["_frames"][1])
    ex.lazy("tool_jacobian", lambda: geometric_jacobian(robot, q, *ex["_frames"]))
    ex.lazy("link_poses", lambda: cs.horzcat(*ex["_frames"][0]))
    ex.lazy(
        "link_coms",
        lambda: cs.horzcat(
            *[
                cs.mtimes(T[:3, :3], cs.SX(lk.com)) + T[:3, 3]
                for T, lk in zip(ex["_frames"][0], robot.links)
            ]
        ),
    )


def _add_regressor(ex: LazyMap, robot: Robot, q, qd, qdd, coulomb_smoothing: float) -> None:
    """Lazy ``regressor``: Y = ∂τ/∂π (n, 13·n), τ rebuilt with the inertial parameters π as
    symbols (see :mod:`models.regressor`). τ is linear in π, so Y holds no π and is exact."""

    def regressor():
        pi = cs.SX.sym("pi", n_inertial_parameters(robot))
        v0 = cs.SX.sym("v0", 3)
        states = body_velocities(robot, q, qd, base_velocity=v0, gravity=False)
        K = kinetic_energy_in(pi, states, qd)
        tau = euler_lagrange_moving_base(K, q, qd, qdd, v0, robot.gravity)
        tau = tau + friction_in(pi, qd, coulomb_smoothing)
        return cs.jacobian(tau, pi)

    ex.lazy("regressor", regressor)


def _checked_request(
    robot: Robot, parameters: Mapping | None, coulomb_smoothing: float
) -> tuple[dict[str, float], float]:
    """The checked inputs of :func:`derive`: (parameter defaults, ε)."""
    if not isinstance(robot, Robot):
        raise InputError.broken(
            "derive: robot", robot, "must be a models.Robot", got=type(robot).__name__
        )
    if parameters is not None and not isinstance(parameters, Mapping):
        raise InputError(
            "derive: parameters must be a dict {name: default value}, e.g. "
            f"{{'payload_mass': 0.0}} (known: {sorted(PARAMETERS)}), got {parameters!r}",
            field="derive: parameters",
            value=parameters,
            rule="must be a dict {name: default value}",
        )
    parameters = dict(parameters or {})
    for k, v in parameters.items():
        if k not in PARAMETERS:
            raise InputError.unknown(
                "derive", "parameter", k, sorted(PARAMETERS), field=f"derive: parameter '{k}'"
            )
        parameters[k] = check_parameter(f"derive: parameter '{k}'", k, v)
    return parameters, positive("derive: coulomb_smoothing", coulomb_smoothing)


def derive(
    robot: Robot,
    *,
    parameters: dict[str, float] | None = None,
    coulomb_smoothing: float = 0.01,
    gravity_form: str = "base_acceleration",
    cse: bool = True,
) -> Dynamics:
    """Derive the equations of motion of ``robot`` as CasADi Functions.

    Parameters
    ----------
    robot : Robot
        The open chain (n joints).
    parameters : dict, optional
        Model parameters kept symbolic (see :data:`models.validation.PARAMETERS`), each
        mapped to its default value, e.g. ``{"payload_mass": 0.0}`` [kg]. Every Function
        then takes the parameter vector ``p`` (n_p,) as its last input.
    coulomb_smoothing : float
        ε [rad/s or m/s] of the Coulomb friction model f_c·tanh(q̇/ε).
    gravity_form : {"base_acceleration", "potential"}
        How gravity enters the Lagrangian; both give the same τ to round-off (tested).
        ``"potential"`` forms L = K − P with P = −Σ m g·p_c and applies
        τ = d/dt(∂L/∂q̇) − ∂L/∂q literally; ``"base_acceleration"`` (default, about 10-30 %
        fewer instructions) uses the Lagrangian K(q, q̇, v₀) of the arm on a base
        accelerating at −g (the equivalence principle, see the module docstring).
    cse : bool
        Common-subexpression elimination when building the CasADi Functions.

    Returns
    -------
    Dynamics
        inverse_dynamics (q, q̇, q̈) -> τ (n,) [N·m or N], mass_matrix q -> M (n, n),
        forward_dynamics, gravity, coriolis, energies [J], tool pose and Jacobian, ...

    Examples
    --------
    >>> dyn = models.derive(models.planar_2r())
    >>> dyn.inverse_dynamics([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]).shape
    (2,)
    """
    parameters, coulomb_smoothing = _checked_request(robot, parameters, coulomb_smoothing)

    t0 = time.perf_counter()
    n = robot.n_dof
    q = cs.SX.sym("q", n)
    qd = cs.SX.sym("qd", n)
    qdd = cs.SX.sym("qdd", n)
    tau_in = cs.SX.sym("tau", n)
    p = cs.SX.sym("p", len(parameters))
    pvals = {k: p[i] for i, k in enumerate(parameters)}

    payload = pvals.get("payload_mass")
    friction = joint_friction(robot, qd, coulomb_smoothing)
    if gravity_form == "base_acceleration":
        ex = _moving_base_expressions(robot, q, qd, qdd, friction, payload)
    elif gravity_form == "potential":
        K, P = energies(robot, q, qd, payload_mass=payload)
        ex = motion_expressions(K, P, friction, q, qd, qdd)
    else:
        raise InputError.broken(
            "derive: gravity_form", gravity_form, "must be 'base_acceleration' or 'potential'"
        )

    _add_kinematics(ex, robot, q, tau_in)
    _add_regressor(ex, robot, q, qd, qdd, coulomb_smoothing)

    opts = {"cse": True} if cse else {}
    signatures = {
        "inverse_dynamics": ([q, qd, qdd], ["q", "qd", "qdd"], "tau"),
        "mass_matrix": ([q], ["q"], "M"),
        "bias": ([q, qd], ["q", "qd"], "n"),
        "gravity": ([q], ["q"], "g"),
        "coriolis": ([q, qd], ["q", "qd"], "C"),
        "friction": ([qd], ["qd"], "tau_f"),
        "forward_dynamics": ([q, qd, tau_in], ["q", "qd", "tau"], "qdd"),
        "kinetic_energy": ([q, qd], ["q", "qd"], "K"),
        "potential_energy": ([q], ["q"], "P"),
        "tool_pose": ([q], ["q"], "T"),
        "tool_jacobian": ([q], ["q"], "J"),
        "link_poses": ([q], ["q"], "T"),
        "link_coms": ([q], ["q"], "c"),
        "regressor": ([q, qd, qdd], ["q", "qd", "qdd"], "Y"),
    }

    def make(name):
        ins, in_names, out_name = signatures[name]
        if len(parameters):
            ins, in_names = [*ins, p], [*in_names, "p"]
        return cs.Function(name, ins, [ex[name]], in_names, [out_name], opts)

    functions = LazyMap()
    for name in signatures:
        functions.lazy(name, lambda name=name: make(name))
    symbols = {"q": q, "qd": qd, "qdd": qdd, "tau": tau_in, "p": p}
    expressions = ex
    build_time = time.perf_counter() - t0
    return Dynamics(
        robot=robot,
        functions=functions,
        symbols=symbols,
        expressions=expressions,
        parameter_names=tuple(parameters),
        parameter_defaults=np.array(list(parameters.values()), dtype=float),
        coulomb_smoothing=float(coulomb_smoothing),
        build_time=build_time,
    )


__all__ = [
    "LazyMap",
    "derive",
    "energies",
    "euler_lagrange",
    "joint_friction",
    "motion_expressions",
    "moving_base_kinetic_energy",
    "euler_lagrange_moving_base",
    "potential_energy",
]
