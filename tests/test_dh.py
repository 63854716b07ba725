"""``models.from_dh``: the standard and modified conventions describe the same physical robot
with the same dynamics, forward kinematics equals the product of DH matrices (computed here
independently in numpy), and the PUMA 560 reproduces published gravity torques."""

from __future__ import annotations

import numpy as np
import pytest

import models
from models.catalogue import _puma560_rows
from models.dh import DHRow

# ---------------------------------------------------------------- independent DH matrices


def Rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def Rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def Tz(d):
    T = np.eye(4)
    T[2, 3] = d
    return T


def Tx(a):
    T = np.eye(4)
    T[0, 3] = a
    return T


def dh_frames(rows, q, convention):
    """World poses of the DH frames 1..n, (n, 4, 4), for one joint vector q."""
    T = np.eye(4)
    out = []
    for r, qi in zip(rows, q):
        theta = r.theta + (qi if r.type == "revolute" else 0.0)
        d = r.d + (qi if r.type == "prismatic" else 0.0)
        if convention == "standard":
            A = Rz(theta) @ Tz(d) @ Tx(r.a) @ Rx(r.alpha)
        else:
            A = Rx(r.alpha) @ Tx(r.a) @ Rz(theta) @ Tz(d)
        T = T @ A
        out.append(T)
    return np.array(out)


def standard_to_modified(rows):
    """The same physical chain in Craig's modified DH convention.

    Modified row i carries α_{i-1}, a_{i-1} and θ_i, d_i; the standard frame i equals the
    modified frame i times Tx(a_i) Rx(α_i), which moves the inertial data."""
    out, prev_a, prev_alpha = [], 0.0, 0.0
    for r in rows:
        X = Tx(r.a) @ Rx(r.alpha)
        com = X[:3, :3] @ np.asarray(r.com, float) + X[:3, 3]
        inertia = X[:3, :3] @ np.asarray(r.inertia, float) @ X[:3, :3].T
        out.append(
            DHRow(
                a=prev_a,
                alpha=prev_alpha,
                d=r.d,
                theta=r.theta,
                type=r.type,
                mass=r.mass,
                com=com,
                inertia=inertia,
                limits=r.limits,
                viscous=r.viscous,
                coulomb=r.coulomb,
                armature=r.armature,
            )
        )
        prev_a, prev_alpha = r.a, r.alpha
    return out


def random_rows(n, seed):
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        a, b = rng.uniform(0.01, 0.1, 2)
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rows.append(
            DHRow(
                a=rng.uniform(-0.5, 0.5),
                alpha=rng.uniform(-np.pi, np.pi),
                d=rng.uniform(-0.3, 0.3),
                theta=rng.uniform(-np.pi, np.pi),
                type="prismatic" if i % 3 == 1 else "revolute",
                mass=rng.uniform(0.5, 3.0),
                com=rng.uniform(-0.2, 0.2, 3),
                inertia=Q @ np.diag([a, b, rng.uniform(abs(a - b), a + b)]) @ Q.T,
                viscous=rng.uniform(0, 0.3),
                coulomb=rng.uniform(0, 0.2),
                armature=rng.uniform(0, 0.1),
            )
        )
    return rows


def states(n, seed, count=50):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-np.pi, np.pi, (count, n)),
        rng.uniform(-2, 2, (count, n)),
        rng.uniform(-5, 5, (count, n)),
    )


CHAINS = {"random_6": random_rows(6, 0), "random_4": random_rows(4, 1), "puma560": _puma560_rows()}


# ---------------------------------------------------------------- forward kinematics


@pytest.mark.parametrize("name", list(CHAINS))
@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_forward_kinematics_is_the_product_of_dh_matrices(name, convention):
    rows = CHAINS[name] if convention == "standard" else standard_to_modified(CHAINS[name])
    robot = models.from_dh(rows, convention=convention)
    dyn = models.derive(robot)
    n = len(rows)
    q, _, _ = states(n, 2, count=10)
    frames = np.array([dh_frames(rows, qk, convention) for qk in q])  # numpy only
    coms = np.asarray([np.asarray(r.com, float) for r in rows])  # given in DH frame i
    world_coms = np.einsum("knij,nj->kni", frames[..., :3, :3], coms) + frames[..., :3, 3]
    np.testing.assert_allclose(dyn.link_coms(q), world_coms, atol=1e-12)
    if convention == "standard":  # the tool frame is DH frame n
        np.testing.assert_allclose(dyn.tool_pose(q), frames[:, -1], atol=1e-12)
    else:  # link i's frame is DH frame i
        np.testing.assert_allclose(dyn.forward_kinematics(q), frames, atol=1e-12)
        np.testing.assert_allclose(dyn.tool_pose(q), frames[:, -1], atol=1e-12)


# ---------------------------------------------------------------- same robot, two conventions


@pytest.mark.parametrize("name", list(CHAINS))
def test_standard_and_modified_give_the_same_dynamics(name):
    rows = CHAINS[name]
    std = models.derive(models.from_dh(rows, convention="standard"))
    mod = models.derive(models.from_dh(standard_to_modified(rows), convention="modified"))
    q, qd, qdd = states(len(rows), 3)
    tau = std.inverse_dynamics(q, qd, qdd)
    scale = np.abs(tau).max()
    np.testing.assert_allclose(
        mod.inverse_dynamics(q, qd, qdd), tau, rtol=1e-10, atol=1e-12 * scale
    )
    np.testing.assert_allclose(mod.mass_matrix(q), std.mass_matrix(q), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(mod.link_coms(q), std.link_coms(q), atol=1e-12)
    np.testing.assert_allclose(
        mod.potential_energy(q), std.potential_energy(q), rtol=1e-10, atol=1e-10
    )
    # the tool frames differ by the last row's constant Tx(a_n) Rx(α_n)
    X = Tx(rows[-1].a) @ Rx(rows[-1].alpha)
    np.testing.assert_allclose(mod.tool_pose(q) @ X, std.tool_pose(q), atol=1e-12)


def test_planar_2r_in_dh_is_planar_2r():
    """The lecture's arm written as DH rows, both conventions, against models.planar_2r."""
    m1, m2, l1, l2, g = 1.3, 0.8, 0.9, 0.6, 9.81
    ref = models.derive(models.planar_2r(m1=m1, m2=m2, l1=l1, l2=l2, g=g))
    # standard: DH frame i sits at the far end of link i, where the point mass is
    std = models.from_dh([dict(a=l1, mass=m1), dict(a=l2, mass=m2)], gravity=(0, -g, 0))
    # modified: frame i sits at joint i, the mass at (l_i, 0, 0)
    mod = models.from_dh(
        [dict(mass=m1, com=(l1, 0, 0)), dict(a=l1, mass=m2, com=(l2, 0, 0))],
        convention="modified",
        gravity=(0, -g, 0),
    )
    q, qd, qdd = states(2, 4, count=100)
    tau = ref.inverse_dynamics(q, qd, qdd)
    for robot in (std, mod):
        dyn = models.derive(robot)
        np.testing.assert_allclose(dyn.inverse_dynamics(q, qd, qdd), tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(dyn.link_coms(q), ref.link_coms(q), atol=1e-12)
    np.testing.assert_allclose(models.derive(std).tool_pose(q), ref.tool_pose(q), atol=1e-12)


def test_prismatic_dh_row_moves_along_z():
    """A prismatic row adds q to d: Tz(d + q) in both conventions."""
    for conv in ("standard", "modified"):
        robot = models.from_dh(
            [dict(d=0.2, theta=0.3, type="prismatic", mass=1.0)], convention=conv
        )
        T = models.derive(robot).tool_pose(np.array([[0.0], [0.5]]))
        np.testing.assert_allclose(T[:, 2, 3], [0.2, 0.7], atol=1e-15)
        np.testing.assert_allclose(T[1, :3, :3], Rz(0.3)[:3, :3], atol=1e-15)


# ---------------------------------------------------------------- PUMA 560 sanity

# Gravity torques [N·m] of Corke's mdl_puma560 (Robotics Toolbox), gravload(p560, q):
#   qz = 0:                     [0, 37.4837, 0.2489, 0, 0, 0]  (Corke, Robotics, Vision and
#                                Control, ch. 9 "Gravity term")
#   qn = (0, π/4, π, 0, π/4, 0): [0, 31.63988, 6.035138, 0, 0.0282528, 0]
#                                (RTSX gravload help page, scilab.ninja/rtsx/online-help)
PUMA_GRAVITY = [
    (np.zeros(6), [0, 37.4837, 0.2489, 0, 0, 0], 1e-4),
    (
        np.array([0, np.pi / 4, np.pi, 0, np.pi / 4, 0]),
        [0, 31.63988, 6.035138, 0, 0.0282528, 0],
        1e-5,
    ),
]


@pytest.mark.parametrize("q, expect, atol", PUMA_GRAVITY, ids=["qz", "qn"])
def test_puma560_gravity_matches_published_values(q, expect, atol):
    dyn = models.derive(models.puma560())
    np.testing.assert_allclose(dyn.gravity(q), expect, atol=atol)


def test_puma560_sanity():
    robot = models.puma560()
    assert robot.n_dof == 6 and robot.total_mass == pytest.approx(17.4 + 4.8 + 0.82 + 0.34 + 0.09)
    np.testing.assert_allclose(np.rad2deg(robot.limits.q_upper), [160, 225, 45, 170, 100, 266])
    dyn = models.derive(robot)
    # arm straight up (qr): the gravity load on joints 2, 3 is almost gone
    qr = np.array([0, np.pi / 2, -np.pi / 2, 0, 0, 0])
    assert np.abs(dyn.gravity(qr)).max() < 1.0
    # armature J_m G² dominates the wrist inertia: M_66 ≈ 33e-6·76.686² + link 6 Izz
    M = dyn.mass_matrix(np.zeros(6))
    assert M[5, 5] == pytest.approx(33e-6 * 76.686**2 + 0.04e-3, rel=1e-9)
    np.linalg.cholesky(M)
