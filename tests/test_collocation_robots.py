"""Real robots (URDF): Panda and UR5 rest to rest, T = 2 s, N = 50, trapezoidal, min ∫τᵀτ."""

import numpy as np
import pytest

import models
import ocp

CASES = {
    "panda": (
        [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        [0.8, -0.3, 0.4, -1.8, 0.3, 2.0, 0.0],
    ),
    "ur5": (
        [0.0, -np.pi / 2, np.pi / 2, 0.0, np.pi / 2, 0.0],
        [1.0, -1.0, 1.0, -0.5, 1.0, 0.5],
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_rest_to_rest_with_urdf_limits(request, name):
    q0, qT = CASES[name]
    robot = request.getfixturevalue(name)  # the conftest fixture `panda` or `ur5`
    dyn = models.derive(robot)
    pr = ocp.Problem(dyn, T=2.0, q0=q0, qT=qT, objective="torque")
    sol = ocp.solve(pr, ocp.Trapezoidal(50), max_refinements=0)  # limits at the nodes
    assert sol.success, sol.message
    tr = sol.trajectory
    np.testing.assert_allclose(tr.q[[0, -1]], [q0, qT], atol=1e-8)
    np.testing.assert_allclose(tr.qd[[0, -1]], 0.0, atol=1e-8)
    assert np.all(tr.q >= robot.limits.q_lower - 1e-7) and np.all(
        tr.q <= robot.limits.q_upper + 1e-7
    )
    assert np.all(np.abs(tr.qd) <= robot.limits.velocity + 1e-7)
    assert np.all(np.abs(tr.tau) <= robot.limits.effort + 1e-6)
    # the optimal torques are the model's inverse dynamics at the nodes
    np.testing.assert_allclose(dyn.inverse_dynamics(tr.q, tr.qd, tr.qdd), tr.tau, atol=1e-6)
    # a second solve from new boundary states reuses the NLP
    again = sol.resolve(qT=np.asarray(qT) * 0.8)
    assert again.success and again.mesh_history[0].cached  # its first round
    v = sol.verify()
    assert v.residual < 5.0  # N·m between nodes, second-order method on 50 intervals
