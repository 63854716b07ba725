"""The regressor Y (τ = Y π) and the base parameters.

Oracles: Pinocchio's computeJointTorqueRegressor and Inertia.toDynamicParameters (same URDF;
our link frames are Pinocchio's joint frames, tested in test_pinocchio.py), our own
inverse_dynamics with friction and armature, and an SVD rank of the stacked regressor.
"""

from __future__ import annotations

import numpy as np
import pytest

import models
from models.errors import InputError
from models.identifiability import pivoted_qr_diagonal
from models.regressor import pseudo_inertia, robot_with_parameters
from tests import robots

pin = pytest.importorskip("pinocchio")

N = 100
NAMES = ["panda", "ur5"]


@pytest.fixture(scope="module", params=NAMES)
def case(request):
    name = request.param
    robot, _ = robots.robot(name, friction=False)
    return name, robot, models.derive(robot)


def test_regressor_vs_pinocchio(case):
    name, robot, dyn = case
    model, data = robots.pin_model(name)
    q, qd, qdd = robots.random_states(robot, N, seed=11)
    Y = dyn.regressor(q, qd, qdd)
    n = robot.n_dof
    assert Y.shape == (N, n, 13 * n)
    ref = np.array(
        [pin.computeJointTorqueRegressor(model, data, q[k], qd[k], qdd[k]) for k in range(N)]
    )
    np.testing.assert_allclose(Y[:, :, : 10 * n], ref, rtol=0, atol=1e-9)
    pi_pin = np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, n + 1)])
    np.testing.assert_allclose(dyn.inertial_parameters()[: 10 * n], pi_pin, rtol=0, atol=1e-12)
    # single state: (n, 13n)
    np.testing.assert_allclose(dyn.regressor(q[0], qd[0], qdd[0]), Y[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_regressor_times_parameters_is_inverse_dynamics(name):
    robot, _ = robots.robot(name, friction=True)
    n = robot.n_dof
    for i, j in enumerate(robot.joint_names):
        robot = robot.replace_joint(
            j, viscous=0.1 + 0.05 * i, coulomb=0.5 + 0.2 * i, armature=0.02 * (i + 1)
        )
    dyn = models.derive(robot, coulomb_smoothing=0.05)
    q, qd, qdd = robots.random_states(robot, N, seed=12)
    qd[:5] *= 0.01  # inside the Coulomb smoothing band too
    tau = np.einsum("kij,j->ki", dyn.regressor(q, qd, qdd), dyn.inertial_parameters())
    np.testing.assert_allclose(tau, dyn.inverse_dynamics(q, qd, qdd), rtol=0, atol=1e-10)
    names = dyn.inertial_parameter_names
    assert len(names) == 13 * n and names[10 * n :][:3] == tuple(
        f"{robot.joint_names[0]}.{k}" for k in ("viscous", "coulomb", "armature")
    )


def test_payload_parameter_folds_into_the_last_link():
    robot, _ = robots.ur5(friction=True)
    dyn = models.derive(robot, parameters={"payload_mass": 0.0})
    q, qd, qdd = robots.random_states(robot, 20, seed=13)
    Y = dyn.regressor(q, qd, qdd)
    pi = dyn.inertial_parameters({"payload_mass": 1.5})
    tau = dyn.inverse_dynamics(q, qd, qdd, p={"payload_mass": 1.5})
    np.testing.assert_allclose(np.einsum("kij,j->ki", Y, pi), tau, rtol=0, atol=1e-10)
    assert dyn.parameter_names == ("payload_mass",)  # the two parameter sets stay apart


def test_robot_with_parameters_round_trip(case):
    _, robot, dyn = case
    pi = dyn.inertial_parameters()
    again = models.derive(robot_with_parameters(robot, pi))
    np.testing.assert_allclose(again.inertial_parameters(), pi, rtol=0, atol=1e-12)
    for i in range(robot.n_dof):
        assert np.linalg.eigvalsh(pseudo_inertia(pi[10 * i : 10 * i + 10])).min() > 0
    bad = pi.copy()
    bad[10] = -1.0
    with pytest.raises(InputError, match="mass"):
        robot_with_parameters(robot, bad)


@pytest.mark.parametrize("name", NAMES)
def test_base_parameter_count_is_the_numerical_rank(name):
    robot, _ = robots.robot(name, friction=True)
    dyn = models.derive(robot)
    bp = models.base_parameters(dyn)
    # independent states, an SVD rank (numpy's own tolerance)
    rng = np.random.default_rng(99)
    q = rng.uniform(-np.pi, np.pi, size=(150, robot.n_dof))
    qd, qdd = rng.normal(size=(2, 150, robot.n_dof))
    W = dyn.regressor(q, qd, qdd).reshape(-1, 13 * robot.n_dof)
    assert bp.rank == np.linalg.matrix_rank(W) == len(bp.names) == len(bp.independent)
    # the base regressor reproduces τ, and the unidentifiable directions move nothing
    pi = dyn.inertial_parameters()
    Y = dyn.regressor(q, qd, qdd)
    np.testing.assert_allclose(bp.regressor(Y) @ bp.of(pi), Y @ pi, rtol=0, atol=1e-9)
    Nsp = bp.null_space
    assert Nsp.shape == (13 * robot.n_dof, 13 * robot.n_dof - bp.rank)
    assert np.abs(W @ Nsp).max() < 1e-9 * np.abs(W).max()
    assert np.linalg.matrix_rank(bp.regressor(W)) == bp.rank


def test_base_parameters_of_the_planar_2r_are_the_closed_form_ones():
    """The lecture arm (joints about z, gravity in the plane): Khalil's regrouping."""
    dyn = models.derive(models.planar_2r())
    bp = models.base_parameters(dyn)
    L1 = dyn.robot.joints[1].origin_xyz[0]
    assert bp.rank == 11
    assert bp.names[0] == f"link1.mcx + {'' if L1 == 1 else f'{L1:g}·'}link2.m"
    assert "link1.Izz" in bp.names[2] and "joint1.armature" in bp.names[2]


def test_pivoted_qr_matches_the_singular_values():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(30, 8)) @ np.diag([1, 1, 1, 1, 1, 0, 0, 0.0]) @ rng.normal(size=(8, 8))
    d, perm = pivoted_qr_diagonal(A)
    assert sorted(perm) == list(range(8))
    assert np.count_nonzero(d > 1e-10 * d[0]) == 5 == np.linalg.matrix_rank(A)


def test_base_parameters_input_errors(case):
    _, _, dyn = case
    with pytest.raises(InputError, match="dyn"):
        models.base_parameters("ur5")
    with pytest.raises(InputError, match="n_states"):
        models.base_parameters(dyn, n_states=3)
    with pytest.raises(InputError, match="tol"):
        models.base_parameters(dyn, tol=-1.0)


def test_compiled_regressor_matches_the_vm(tmp_path):
    dyn = models.derive(models.planar_2r().with_joint_values(viscous=0.1, coulomb=0.2))
    q, qd, qdd = np.random.default_rng(5).normal(size=(3, 50, 2))
    vm = dyn.regressor(q, qd, qdd)
    dyn.compile(["regressor"], cache_dir=tmp_path)
    if not dyn.compiled:
        pytest.skip("no C compiler")
    np.testing.assert_allclose(dyn.regressor(q, qd, qdd), vm, rtol=0, atol=1e-12)
