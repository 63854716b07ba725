"""Cross-validation against Pinocchio on Panda (fingers locked, 7 dof) and UR5 (6 dof).

Same URDF file on both sides, 100 random states each, 1e-9 absolute. Our side is evaluated
in one batched call; Pinocchio (the oracle) is called per state.
"""

from __future__ import annotations

import numpy as np
import pytest

import models
from tests import robots

pin = pytest.importorskip("pinocchio")

N = 100
TOL = 1e-9
NAMES = ["panda", "ur5"]


@pytest.fixture(scope="module", params=NAMES)
def case(request):
    name = request.param
    robot, _ = robots.robot(name, friction=False)
    dyn = models.derive(robot)
    model, data = robots.pin_model(name)
    assert list(model.names)[1:] == robot.joint_names
    q, qd, qdd = robots.random_states(robot, N, seed=1)
    return name, robot, dyn, model, data, (q, qd, qdd)


def test_inverse_dynamics_vs_rnea(case):
    _, _, dyn, model, data, (q, qd, qdd) = case
    ours = dyn.inverse_dynamics(q, qd, qdd)
    ref = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(N)])
    np.testing.assert_allclose(ours, ref, rtol=0, atol=TOL)


def test_mass_matrix_vs_crba(case):
    _, _, dyn, model, data, (q, _, _) = case
    ours = dyn.mass_matrix(q)
    ref = []
    for k in range(N):
        M = pin.crba(model, data, q[k]).copy()
        ref.append(np.triu(M) + np.triu(M, 1).T)  # crba fills the upper triangle
    np.testing.assert_allclose(ours, np.array(ref), rtol=0, atol=TOL)


def test_gravity_vs_pinocchio(case):
    _, _, dyn, model, data, (q, _, _) = case
    ours = dyn.gravity(q)
    ref = np.array([pin.computeGeneralizedGravity(model, data, q[k]) for k in range(N)])
    np.testing.assert_allclose(ours, ref, rtol=0, atol=TOL)


def test_forward_dynamics_vs_aba(case):
    _, _, dyn, model, data, (q, qd, qdd) = case
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(N)])
    ours = dyn.forward_dynamics(q, qd, tau)
    ref = np.array([pin.aba(model, data, q[k], qd[k], tau[k]) for k in range(N)])
    np.testing.assert_allclose(ours, ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(ours, qdd, rtol=0, atol=1e-8)


def test_tool_frame_vs_frame_placement(case):
    name, _, dyn, model, data, (q, _, _) = case
    fid = model.getFrameId(robots.TOOL_FRAME[name])
    ours = dyn.tool_pose(q)
    ref = []
    for k in range(N):
        pin.forwardKinematics(model, data, q[k])
        pin.updateFramePlacements(model, data)
        ref.append(data.oMf[fid].homogeneous.copy())
    np.testing.assert_allclose(ours, np.array(ref), rtol=0, atol=TOL)


def test_link_frames_vs_joint_placements(case):
    _, _, dyn, model, data, (q, _, _) = case
    ours = dyn.forward_kinematics(q[:10])
    for k in range(10):
        pin.forwardKinematics(model, data, q[k])
        ref = np.array([data.oMi[i].homogeneous for i in range(1, model.njoints)])
        np.testing.assert_allclose(ours[k], ref, rtol=0, atol=TOL)


def test_tool_jacobian_vs_frame_jacobian(case):
    """tool_jacobian is Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian: the tool origin's
    linear velocity and the angular velocity, both in world axes (linear rows first)."""
    name, _, dyn, model, data, (q, _, _) = case
    fid = model.getFrameId(robots.TOOL_FRAME[name])
    ours = dyn.tool_jacobian(q)
    ref = []
    for k in range(N):
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        ref.append(pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED).copy())
    np.testing.assert_allclose(ours, np.array(ref), rtol=0, atol=TOL)


def test_every_frame_pose_and_jacobian_vs_pinocchio(case):
    """dyn.frame_pose / frame_jacobian of each link frame and of "tool" (batched) are
    Pinocchio's frame placement and LOCAL_WORLD_ALIGNED frame Jacobian."""
    name, _, dyn, model, data, (q, _, _) = case
    q = q[:20]
    for frame in dyn.frame_names:
        fid = model.getFrameId(robots.TOOL_FRAME[name] if frame == "tool" else frame)
        poses, jacobians = dyn.frame_pose(frame, q), dyn.frame_jacobian(frame, q)
        assert poses.shape == (20, 4, 4) and jacobians.shape == (20, 6, dyn.n_dof)
        for k in range(20):
            pin.computeJointJacobians(model, data, q[k])
            pin.framesForwardKinematics(model, data, q[k])
            ref = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(poses[k], data.oMf[fid].homogeneous, rtol=0, atol=TOL)
            np.testing.assert_allclose(jacobians[k], ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(dyn.frame_pose("tool", q[0]), dyn.tool_pose(q[0]), atol=0)


def test_coriolis_vs_pinocchio(case):
    """C q̇ agrees with Pinocchio's computeCoriolisMatrix (both are Christoffel matrices,
    so the matrices themselves agree, not only their product with q̇)."""
    _, _, dyn, model, data, (q, qd, _) = case
    ours = dyn.coriolis(q[:20], qd[:20])
    for k in range(20):
        ref = pin.computeCoriolisMatrix(model, data, q[k], qd[k])
        np.testing.assert_allclose(ours[k], ref, rtol=0, atol=TOL)


@pytest.mark.parametrize("name", NAMES)
def test_with_armature_both_sides_agree(name):
    robot, _ = robots.robot(name, friction=False)
    armature = np.linspace(0.05, 0.3, robot.n_dof)
    for i, j in enumerate(robot.joint_names):
        robot = robot.replace_joint(j, armature=armature[i])
    dyn = models.derive(robot)
    model, data = robots.pin_model(name, armature=armature)
    q, qd, qdd = robots.random_states(robot, N, seed=2)
    tau = dyn.inverse_dynamics(q, qd, qdd)
    ref = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(N)])
    np.testing.assert_allclose(tau, ref, rtol=0, atol=TOL)
    M = dyn.mass_matrix(q)
    for k in range(N):
        Mp = pin.crba(model, data, q[k])
        np.testing.assert_allclose(np.triu(M[k]), np.triu(Mp), rtol=0, atol=TOL)
    ref_fd = np.array([pin.aba(model, data, q[k], qd[k], tau[k]) for k in range(N)])
    np.testing.assert_allclose(dyn.forward_dynamics(q, qd, tau), ref_fd, rtol=0, atol=TOL)


def test_urdf_friction_adds_to_rnea():
    """The Panda's <dynamics damping> is viscous friction on top of the rigid-body torque."""
    robot, _ = robots.panda()
    assert robot.joints[0].viscous > 0
    dyn = models.derive(robot)
    model, data = robots.pin_model("panda")
    q, qd, qdd = robots.random_states(robot, 20, seed=3)
    tau = dyn.inverse_dynamics(q, qd, qdd) - dyn.friction(qd)
    ref = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(20)])
    np.testing.assert_allclose(tau, ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(dyn.friction(qd), 0.003 * qd, rtol=0, atol=1e-15)


def test_joint_locked_inside_the_chain():
    """A locked joint between moving ones folds into the next origin (Panda joint 4 at -1.5)."""
    locked = {**robots.PANDA_LOCKED, "panda_joint4": -1.5}
    robot = models.from_urdf(robots.urdf_path("panda"), tip="panda_hand_tcp", locked=locked)
    robot = robot.with_joint_values(viscous=0.0, coulomb=0.0)
    assert robot.n_dof == 6
    full = pin.buildModelFromUrdf(str(robots.urdf_path("panda")))
    q_lock = pin.neutral(full)
    q_lock[full.joints[full.getJointId("panda_joint4")].idx_q] = -1.5
    ids = [full.getJointId(j) for j in locked]
    model = pin.buildReducedModel(full, ids, q_lock)
    data = model.createData()
    dyn = models.derive(robot)
    q, qd, qdd = robots.random_states(robot, 20, seed=8)
    ref = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(20)])
    np.testing.assert_allclose(dyn.inverse_dynamics(q, qd, qdd), ref, rtol=0, atol=TOL)
    fid = model.getFrameId("panda_hand_tcp")
    pin.forwardKinematics(model, data, q[0])
    pin.updateFramePlacements(model, data)
    np.testing.assert_allclose(dyn.tool_pose(q[0]), data.oMf[fid].homogeneous, atol=TOL)
