"""Physical properties of the derived equations of motion, checked at 100 random states on
``planar_2r``, ``cart_pole`` and a random 7-dof spatial chain that mixes revolute and
prismatic joints (with viscous and Coulomb friction and armature), plus the numpy front of
:class:`models.Dynamics` (shapes, broadcasting, input errors), the tool Jacobian and the
symbolic payload parameter.

Every check evaluates whole batches (``Function.map`` through the numpy front, or a mapped
CasADi Function built here); nothing loops over samples calling CasADi.
"""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

import models

N = 100


def _robots():
    return {
        "planar_2r": models.planar_2r(m1=1.3, m2=0.8, l1=0.9, l2=0.6),
        "cart_pole": models.cart_pole(),
        "random_7": models.random_chain(
            7, seed=7, prismatic_fraction=0.3, friction=True, armature=True
        ),
    }


ROBOTS = _robots()


@pytest.fixture(scope="module", params=list(ROBOTS))
def dyn(request):
    return models.derive(ROBOTS[request.param])


def test_random_chain_mixes_joint_types():
    types = [j.type for j in ROBOTS["random_7"].joints]
    assert types.count("prismatic") == 2 and types.count("revolute") == 5
    assert any(
        j.coulomb > 0 and j.viscous > 0 and j.armature > 0 for j in ROBOTS["random_7"].joints
    )
    assert ROBOTS["cart_pole"].joints[0].type == "prismatic"


def test_random_chain_friction_changes_only_friction():
    """Turning friction or armature on keeps the seed's links and joints (review: masses
    changed, so a sweep over `friction` compared two different robots)."""
    plain = models.random_chain(4, seed=2, prismatic_fraction=0.5)
    rich = models.random_chain(4, seed=2, prismatic_fraction=0.5, friction=True, armature=True)
    for a, b in zip(plain.links, rich.links):
        assert a.mass == b.mass and np.array_equal(a.com, b.com)
        assert np.array_equal(a.inertia, b.inertia)
    for a, b in zip(plain.joints, rich.joints):
        assert a.type == b.type and np.array_equal(a.axis, b.axis)
        assert np.array_equal(a.origin_xyz, b.origin_xyz)
        assert np.array_equal(a.origin_rpy, b.origin_rpy)
        assert a.viscous == 0 and b.viscous > 0 and b.armature > 0
    assert np.array_equal(plain.tool_xyz, rich.tool_xyz)


def states(n, seed=0, count=N):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, n))
    qd = rng.uniform(-2.0, 2.0, (count, n))
    qdd = rng.uniform(-5.0, 5.0, (count, n))
    return q, qd, qdd


def mapped(name, ins, outs, count=N):
    """A CasADi Function of the given SX expressions, mapped over ``count`` columns."""
    return cs.Function(name, ins, outs).map(count)


def test_mass_matrix_symmetric_positive_definite(dyn):
    q, _, _ = states(dyn.n_dof, 1)
    M = dyn.mass_matrix(q)
    assert M.shape == (N, dyn.n_dof, dyn.n_dof)
    np.testing.assert_array_equal(M, M.transpose(0, 2, 1))
    eig = np.linalg.eigvalsh(M)
    assert eig.min() > 1e-6 * eig.max()
    np.linalg.cholesky(M)  # raises LinAlgError unless every M is positive definite


def test_mdot_minus_2c_is_skew_symmetric(dyn):
    n = dyn.n_dof
    q_s, qd_s = dyn.symbols["q"], dyn.symbols["qd"]
    M = dyn.expressions["mass_matrix"]
    Mdot = cs.reshape(cs.jtimes(cs.vec(M), q_s, qd_s), n, n)  # Ṁ = ∂M/∂q · q̇ by AD
    f = mapped("Mdot", [q_s, qd_s], [Mdot])
    q, qd, _ = states(n, 2)
    Md = np.asarray(f(q.T, qd.T)).reshape(n, N, n).transpose(1, 0, 2)
    C = dyn.coriolis(q, qd)
    S = Md - 2 * C
    scale = np.abs(Md).max() + np.abs(C).max()
    assert np.abs(S + S.transpose(0, 2, 1)).max() <= 1e-12 * scale
    # and the check has teeth: Ṁ itself is far from skew-symmetric
    assert np.abs(Md + Md.transpose(0, 2, 1)).max() > 1e-3 * scale


def test_inverse_dynamics_decomposes(dyn):
    q, qd, qdd = states(dyn.n_dof, 3)
    tau = dyn.inverse_dynamics(q, qd, qdd)
    M, C, g, f = dyn.mass_matrix(q), dyn.coriolis(q, qd), dyn.gravity(q), dyn.friction(qd)
    Mqdd = np.einsum("kij,kj->ki", M, qdd)
    Cqd = np.einsum("kij,kj->ki", C, qd)
    parts = np.abs(Mqdd) + np.abs(Cqd) + np.abs(g) + np.abs(f)
    assert np.abs(tau - (Mqdd + Cqd + g + f)).max() <= 1e-12 * parts.max()
    np.testing.assert_allclose(dyn.bias(q, qd), Cqd + g + f, rtol=0, atol=1e-12 * parts.max())
    if any(j.coulomb or j.viscous for j in dyn.robot.joints):
        assert np.abs(f).max() > 1e-3  # friction really is part of the sum


def test_forward_dynamics_inverts_inverse_dynamics(dyn):
    q, qd, qdd = states(dyn.n_dof, 4)
    tau = dyn.inverse_dynamics(q, qd, qdd)
    qdd2 = dyn.forward_dynamics(q, qd, tau)
    assert np.abs(qdd2 - qdd).max() <= 1e-9


def test_power_balance(dyn):
    """d/dt(K + P) = q̇·(τ − friction), the time derivative by AD along (q̇, q̈)."""
    q_s, qd_s, qdd_s = dyn.symbols["q"], dyn.symbols["qd"], dyn.symbols["qdd"]
    E = dyn.expressions["kinetic_energy"] + dyn.expressions["potential_energy"]
    dE = cs.jtimes(E, q_s, qd_s) + cs.jtimes(E, qd_s, qdd_s)
    f = mapped("dE", [q_s, qd_s, qdd_s], [dE])
    q, qd, qdd = states(dyn.n_dof, 5)
    lhs = np.asarray(f(q.T, qd.T, qdd.T)).reshape(N)
    tau = dyn.inverse_dynamics(q, qd, qdd)
    power = qd * (tau - dyn.friction(qd))
    rhs = power.sum(axis=1)
    assert np.abs(lhs - rhs).max() <= 1e-12 * np.abs(power).sum(axis=1).max()
    # friction does negative work: q̇·τ_f >= 0
    assert np.all((qd * dyn.friction(qd)).sum(axis=1) >= 0)


def test_energy_functions_agree_with_expressions(dyn):
    q, qd, _ = states(dyn.n_dof, 6)
    K = dyn.kinetic_energy(q, qd)
    P = dyn.potential_energy(q)
    assert K.shape == P.shape == (N,)
    assert np.all(K > 0)
    # K = ½ q̇ᵀ M q̇ (Lagrangian is quadratic in q̇)
    M = dyn.mass_matrix(q)
    np.testing.assert_allclose(K, 0.5 * np.einsum("ki,kij,kj->k", qd, M, qd), rtol=1e-12)
    np.testing.assert_allclose(dyn.energy(q, qd), K + P, rtol=1e-12)


# ---------------------------------------------------------------- numpy front


@pytest.fixture(scope="module")
def dyn7():
    return models.derive(ROBOTS["random_7"])


SHAPES = {  # name: (args, single-state output shape(n), batch output shape(N, n))
    "inverse_dynamics": ("q qd qdd", lambda n: (n,)),
    "mass_matrix": ("q", lambda n: (n, n)),
    "bias": ("q qd", lambda n: (n,)),
    "gravity": ("q", lambda n: (n,)),
    "coriolis": ("q qd", lambda n: (n, n)),
    "friction": ("qd", lambda n: (n,)),
    "forward_dynamics": ("q qd tau", lambda n: (n,)),
    "kinetic_energy": ("q qd", lambda n: ()),
    "potential_energy": ("q", lambda n: ()),
    "tool_pose": ("q", lambda n: (4, 4)),
    "forward_kinematics": ("q", lambda n: (n, 4, 4)),
    "tool_jacobian": ("q", lambda n: (6, n)),
    "link_coms": ("q", lambda n: (n, 3)),
    "energy": ("q qd", lambda n: ()),
}


@pytest.mark.parametrize("name", list(SHAPES))
def test_numpy_front_shapes_and_batches(dyn7, name):
    n = dyn7.n_dof
    argnames, shape = SHAPES[name]
    q, qd, qdd = states(n, 7, count=3)
    pool = {"q": q, "qd": qd, "qdd": qdd, "tau": qdd * 10}
    args = [pool[a] for a in argnames.split()]
    method = getattr(dyn7, name)
    batch = np.asarray(method(*args))
    assert batch.shape == (3, *shape(n))
    for k in range(3):  # three single calls: the (n,) path must agree with the batch path
        single = method(*[a[k] for a in args])
        if shape(n) == ():
            assert isinstance(single, float)
        assert np.shape(single) == shape(n)
        np.testing.assert_allclose(single, batch[k], rtol=1e-13, atol=1e-13)
    if len(args) > 1:  # an (n,) argument broadcasts against (N, n) ones
        mixed = method(args[0][1], *args[1:])
        full = method(np.repeat(args[0][1:2], 3, axis=0), *args[1:])
        np.testing.assert_allclose(mixed, full, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(np.asarray(mixed)[1], batch[1], rtol=1e-13, atol=1e-13)


def test_forward_kinematics_layout(dyn7):
    """link_poses (4 × 4n) is unpacked frame by frame; the last frame times the tool offset is
    the tool pose, and every link CoM is its frame applied to the link's com."""
    q, _, _ = states(dyn7.n_dof, 8, count=5)
    T = dyn7.forward_kinematics(q)
    tool = dyn7.tool_pose(q)
    from models.spatial import transform

    T_tool = transform(dyn7.robot.tool_xyz, dyn7.robot.tool_rpy)
    np.testing.assert_allclose(T[:, -1] @ T_tool, tool, atol=1e-12)
    np.testing.assert_allclose(T[:, :, 3, :], np.tile([0, 0, 0, 1.0], (5, dyn7.n_dof, 1)))
    com = np.array([lk.com for lk in dyn7.robot.links])
    expect = np.einsum("knij,nj->kni", T[:, :, :3, :3], com) + T[:, :, :3, 3]
    np.testing.assert_allclose(dyn7.link_coms(q), expect, atol=1e-12)


@pytest.mark.parametrize(
    "args, field",
    [
        ((np.zeros(6), np.zeros(7), np.zeros(7)), r"\bq\b"),
        ((np.zeros(7), np.zeros((4, 6)), np.zeros(7)), r"\bqd\b"),
        ((np.zeros((4, 7)), np.zeros((5, 7)), np.zeros((4, 7))), r"\bqd\b"),
        ((np.zeros(7), np.zeros(7), np.zeros((2, 2, 7))), r"\bqdd\b"),
        ((np.zeros(7), np.full(7, np.nan), np.zeros(7)), r"\bqd\b.*NaN"),
        ((np.zeros(7), np.zeros(7), np.r_[np.zeros(6), np.inf]), r"\bqdd\b.*inf"),
        (("abc", np.zeros(7), np.zeros(7)), r"\bq\b"),
        ((np.zeros((0, 7)), np.zeros(7), np.zeros(7)), r"empty"),
        ((np.zeros(7), np.zeros(7)), r"3"),
    ],
)
def test_numpy_front_rejects_bad_input(dyn7, args, field):
    with pytest.raises(ValueError, match=field):
        dyn7.inverse_dynamics(*args) if len(args) == 3 else dyn7.evaluate("inverse_dynamics", *args)


def test_numpy_front_rejects_bad_names_and_parameters(dyn7):
    with pytest.raises(ValueError, match="unknown dynamics function"):
        dyn7.evaluate("no_such_function", np.zeros(7))
    with pytest.raises(ValueError, match=r"\bp\b"):
        dyn7.gravity(np.zeros(7), p=[1.0])
    with pytest.raises(ValueError, match=r"\bq\b.*NaN"):
        dyn7.tool_pose(np.full((3, 7), np.nan))


# ---------------------------------------------------------------- tool Jacobian


@pytest.mark.parametrize("name", list(ROBOTS))
def test_tool_jacobian_matches_finite_differences(name):
    dyn = models.derive(ROBOTS[name])
    n, K, h = dyn.n_dof, 20, 1e-6
    q, _, _ = states(n, 9, count=K)
    steps = np.eye(n) * h
    qp = (q[:, None, :] + steps[None]).reshape(-1, n)  # (K·n, n), one batched call each
    qm = (q[:, None, :] - steps[None]).reshape(-1, n)
    Tp = dyn.tool_pose(qp).reshape(K, n, 4, 4)
    Tm = dyn.tool_pose(qm).reshape(K, n, 4, 4)
    R = dyn.tool_pose(q)[:, None, :3, :3]
    dp = (Tp[..., :3, 3] - Tm[..., :3, 3]) / (2 * h)  # (K, n, 3)
    W = (Tp[..., :3, :3] - Tm[..., :3, :3]) / (2 * h) @ np.swapaxes(R, -1, -2)  # Ṙ Rᵀ = [ω]×
    w = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
    J = dyn.tool_jacobian(q)  # (K, 6, n)
    assert J.shape == (K, 6, n)
    np.testing.assert_allclose(J[:, :3, :], dp.transpose(0, 2, 1), atol=1e-7)
    np.testing.assert_allclose(J[:, 3:, :], w.transpose(0, 2, 1), atol=1e-7)
    np.testing.assert_allclose(W + np.swapaxes(W, -1, -2), 0, atol=1e-7)


# ---------------------------------------------------------------- payload parameter


def with_point_mass_at_tool(robot: models.Robot, m: float) -> models.Robot:
    """The robot with a point mass m [kg] merged into its last link at the tool origin
    (combined mass, centre of mass and inertia by the parallel-axis theorem)."""
    lk = robot.links[-1]
    c = robot.tool_xyz
    total = lk.mass + m
    com = (lk.mass * lk.com + m * c) / total

    def shift(mass, d):
        return mass * (d @ d * np.eye(3) - np.outer(d, d))

    inertia = lk.inertia + shift(lk.mass, lk.com - com) + shift(m, c - com)
    return robot.replace_link(lk.name, mass=total, com=com, inertia=inertia)


@pytest.mark.parametrize("name", ["planar_2r", "random_7"])
def test_payload_parameter_matches_point_mass_at_tool(name):
    robot = ROBOTS[name]
    dyn_p = models.derive(robot, parameters={"payload_mass": 0.0})
    assert dyn_p.parameter_names == ("payload_mass",)
    m = 1.7
    ref = models.derive(with_point_mass_at_tool(robot, m))
    base = models.derive(robot)
    q, qd, qdd = states(robot.n_dof, 10)
    tau = dyn_p.inverse_dynamics(q, qd, qdd, p=[m])
    np.testing.assert_allclose(tau, ref.inverse_dynamics(q, qd, qdd), rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(
        dyn_p.mass_matrix(q, p={"payload_mass": m}), ref.mass_matrix(q), rtol=1e-11, atol=1e-11
    )
    np.testing.assert_allclose(
        dyn_p.gravity(q, p=dyn_p.parameter_vector(payload_mass=m)), ref.gravity(q), atol=1e-10
    )
    # the default (0 kg) is the bare robot, and the payload really changes the torques
    np.testing.assert_allclose(
        dyn_p.inverse_dynamics(q, qd, qdd), base.inverse_dynamics(q, qd, qdd), atol=1e-11
    )
    assert np.abs(tau - base.inverse_dynamics(q, qd, qdd)).max() > 0.1
    # a per-sample payload (N, 1) batch: sample k carries payload_k
    masses = np.linspace(0.0, 2.0, N)[:, None]
    tau_k = dyn_p.inverse_dynamics(q, qd, qdd, p=masses)
    lin = base.inverse_dynamics(q, qd, qdd) + masses / m * (tau - base.inverse_dynamics(q, qd, qdd))
    np.testing.assert_allclose(tau_k, lin, rtol=1e-10, atol=1e-10)  # τ is affine in the mass
    # the symbolic interface appends p
    tau_sym = dyn_p.call("inverse_dynamics", q[0], qd[0], qdd[0], p=m)
    np.testing.assert_allclose(np.asarray(tau_sym).ravel(), tau[0], rtol=1e-12)


def test_payload_parameter_errors():
    robot = ROBOTS["planar_2r"]
    with pytest.raises(ValueError, match="payload_volume"):
        models.derive(robot, parameters={"payload_volume": 1.0})
    with pytest.raises(ValueError, match="payload_mass"):
        models.derive(robot, parameters={"payload_mass": float("nan")})
    dyn_p = models.derive(robot, parameters={"payload_mass": 0.0})
    with pytest.raises(ValueError, match="mass_of_tool"):
        dyn_p.parameter_vector(mass_of_tool=1.0)
    with pytest.raises(ValueError, match=r"\bp\b"):
        dyn_p.gravity(np.zeros(2), p=[np.nan])
    with pytest.raises(ValueError, match=r"\bp\b"):
        dyn_p.gravity(np.zeros(2), p=[1.0, 2.0])
