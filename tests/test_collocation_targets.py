"""Frame targets (FramePose, FramePosition, ToolBox(frame=)) on the UR5 and the 2R arm.

The UR5 pose targets are checked against Pinocchio's frame placement of the solution's
final configuration (same URDF, pinocchio.buildModelFromUrdf + framesForwardKinematics).
"""

from __future__ import annotations

import numpy as np
import pytest

import models
import ocp
from tests import robots

pin = pytest.importorskip("pinocchio")

PI = np.pi
UR5_Q0 = np.array([0.0, -1.57, 1.57, 0.0, 0.0, 0.0])
UR5_GOAL = np.array([1.2, -0.8, 0.9, 0.6, -0.5, 1.0])  # only its tool pose is the target


def pinocchio_tool(q: np.ndarray):
    """Pinocchio's placement of the UR5's tool0 at q (the oracle)."""
    model = pin.buildModelFromUrdf(str(robots.urdf_path("ur5")))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return data.oMf[model.getFrameId(robots.TOOL_FRAME["ur5"])]


def rotation_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def ur5_dyn(ur5):
    """The UR5 (with its joint friction), derived."""
    return models.derive(ur5)


@pytest.fixture(scope="module")
def goal_pose():
    """A reachable tool pose of the UR5 (4x4), from Pinocchio."""
    return pinocchio_tool(UR5_GOAL).homogeneous.copy()


def test_ur5_tool_pose_with_qT_free_matches_pinocchio(ur5_dyn, goal_pose):
    """Acceptance 1: a dynamics-aware IK solve: the final tool pose is the target within
    1e-6 m and 1e-6 rad, measured by Pinocchio."""
    problem = ocp.Problem(
        ur5_dyn, T=2.0, q0=UR5_Q0, qT=None, constraints=ocp.FramePose("tool", pose=goal_pose)
    )
    sol = ocp.solve(problem, ocp.HermiteSimpson(N=20))
    assert sol.verdict.ok, sol.verdict
    placed = pinocchio_tool(sol.trajectory.q[-1])
    assert np.linalg.norm(placed.translation - goal_pose[:3, 3]) < 1e-6
    angle = np.linalg.norm(pin.log3(goal_pose[:3, :3].T @ placed.rotation))
    assert angle < 1e-6


def test_ur5_position_and_axis_at_a_fraction(ur5_dyn, goal_pose):
    """FramePose with an axis only ('tool z points along d') at half the horizon, and a
    FramePosition of another link frame at the end; both against Pinocchio."""
    d = goal_pose[:3, 2]
    wrist = ur5_dyn.frame_pose("wrist_3_link", UR5_GOAL)
    cons = [
        ocp.FramePose("tool", position=goal_pose[:3, 3], axis="z", direction=d, fraction=0.5),
        ocp.FramePosition("wrist_3_link", wrist[:3, 3] + [0.0, 0.0, 0.05]),
    ]
    problem = ocp.Problem(ur5_dyn, T=2.0, q0=UR5_Q0, qT=None, constraints=cons)
    sol = ocp.solve(problem, ocp.HermiteSimpson(N=20), max_refinements=0)
    assert sol.success, sol.message
    mid = pinocchio_tool(sol.trajectory.sample([1.0]).q[0])
    assert np.linalg.norm(mid.translation - goal_pose[:3, 3]) < 1e-6
    assert np.arccos(np.clip(mid.rotation[:, 2] @ d, -1.0, 1.0)) < 1e-6
    end = ur5_dyn.frame_pose("wrist_3_link", sol.trajectory.q[-1])[:3, 3]
    np.testing.assert_allclose(end, wrist[:3, 3] + [0.0, 0.0, 0.05], atol=1e-6)


def test_2r_frame_targets_on_the_plane(dyn_2r):
    """On the planar arm the rotation is about z only: a reachable rotation is met (one
    error row), and FramePosition of the tool is ToolPosition; ToolBox(frame=) boxes the
    elbow."""
    q_goal = np.array([0.4, 0.9])
    T_goal = dyn_2r.frame_pose("tool", q_goal)
    cons = [
        ocp.FramePose("tool", rotation=T_goal[:3, :3]),
        ocp.FramePosition("tool", T_goal[:3, 3], fraction=1.0),
        ocp.ToolBox([-2.0, -2.0, -1.0], [2.0, 0.8, 1.0], frame="link2"),
    ]
    problem = ocp.Problem(dyn_2r, T=1.5, q0=[-PI / 2, 0.0], qT=None, constraints=cons)
    sol = ocp.solve(problem, ocp.HermiteSimpson(N=15), max_refinements=0)
    assert sol.success, sol.message
    np.testing.assert_allclose(sol.trajectory.q[-1], q_goal, atol=1e-7)
    elbow = dyn_2r.frame_pose("link2", sol.trajectory.q)[:, :3, 3]
    assert elbow[:, 1].max() <= 0.8 + 1e-7
    same = ocp.Problem(
        dyn_2r,
        T=1.5,
        q0=[-PI / 2, 0.0],
        qT=None,
        constraints=[ocp.ToolPosition(T_goal[:3, 3], fraction=1.0)],
    )
    other = ocp.Problem(
        dyn_2r,
        T=1.5,
        q0=[-PI / 2, 0.0],
        qT=None,
        constraints=[ocp.FramePosition("tool", T_goal[:3, 3])],
    )
    a = ocp.solve(same, ocp.HermiteSimpson(N=15), max_refinements=0)
    b = ocp.solve(other, ocp.HermiteSimpson(N=15), max_refinements=0)
    assert a.cost == pytest.approx(b.cost, rel=1e-9)


@pytest.mark.parametrize(
    "make, field, words",
    [
        (lambda: ocp.FramePose("tool", rotation=np.diag([1.0, 1.0, 1.1])), "rotation", "RᵀR"),
        (lambda: ocp.FramePose("tool", rotation=np.diag([1.0, 1.0, -1.0])), "rotation", "det"),
        (lambda: ocp.FramePose("tool", rotation=np.eye(2)), "rotation", "shape"),
        (lambda: ocp.FramePose("tool", pose=np.eye(3)), "pose", "shape"),
        (lambda: ocp.FramePose("tool", pose=np.diag([1, 1, 1, 2.0])), "pose", "last row"),
        (lambda: ocp.FramePose("tool", position=[0, 0, 1], at="middle"), "at", "'end'"),
        (lambda: ocp.FramePose("tool", position=[0, 0, 1], at=-1.0), "at", ">= 0"),
        (lambda: ocp.FramePose("tool", position=[0, 0, 1], at=True), "at", "'start'"),
        (lambda: ocp.FramePose("tool", position=[0, 0, 1], at=1.0, fraction=0.5), "at", "not"),
        (lambda: ocp.FramePose("tool", position=[0, 0, 1], fraction=2.0), "fraction", "[0, 1]"),
        (lambda: ocp.FramePose("tool"), "pose", "give a position"),
        (lambda: ocp.FramePose("tool", axis="z"), "direction", "together"),
        (lambda: ocp.FramePose("tool", axis="w", direction=[0, 0, 1]), "axis", "'x'"),
        (lambda: ocp.FramePose("tool", axis="z", direction=[0, 0, 0]), "direction", "zero"),
        (lambda: ocp.FramePose(3, position=[0, 0, 1]), "frame", "frame name"),
        (lambda: ocp.FramePosition("tool", [0, 0]), "position", "shape"),
        (lambda: ocp.FramePosition("tool", [0, 0, np.nan]), "position", "finite"),
        (lambda: ocp.ToolBox([0, 0, 0], [1, 1, 1], frame=""), "frame", "frame name"),
    ],
)
def test_bad_target_inputs_name_the_field(make, field, words):
    with pytest.raises(models.InputError, match=words) as e:
        make()
    assert e.value.field.endswith(field), e.value.field
    assert e.value.rule


@pytest.mark.parametrize(
    "con, field, words",
    [
        (ocp.FramePose("hand", position=[1, 0, 0]), "frame", "unknown frame 'hand'"),
        (ocp.ToolBox([0, 0, 0], [1, 1, 1], frame="elbow"), "frame", "unknown frame 'elbow'"),
        (ocp.FramePosition("link2", [1.0, 0.0, 0.5]), "FramePosition)", "frame's z is always 0"),
        (ocp.FramePose("tool", rotation=rotation_z(0.3) @ np.diag([1, -1, -1])), "rotation", "z"),
        (ocp.FramePose("tool", axis="x", direction=[1, 0, 0]), "axis", "all three"),
        (ocp.FramePose("tool", position=[1, 1, 0], at=2.0), "t", "beyond the horizon"),
    ],
)
def test_targets_the_robot_cannot_meet(dyn_2r, con, field, words):
    with pytest.raises(models.InputError, match=words) as e:
        ocp.Problem(dyn_2r, T=1.5, q0=[0.0, 0.0], qT=None, constraints=[con])
    assert e.value.field.endswith(field), e.value.field
    assert "constraints[0]" in e.value.field


# ---------------------------------------------------------------- path constraints, objectives
def tool_height(dyn):
    """The tool frame's world z [m] as a path-constraint function (CasADi symbols)."""
    return lambda q, qd, qdd, tau, t: dyn.frame_pose("tool", q)[2, 3]


def test_ur5_tool_height_holds_on_the_1khz_samples(ur5_dyn):
    """Acceptance 3: unconstrained, the UR5's tool dips below 0.2 m on this move; with the
    PathConstraint the solution's 1 kHz samples keep it above (Pinocchio measures), and the
    verdict's dense check says so."""
    height = ocp.PathConstraint(tool_height(ur5_dyn), lower=0.2, name="tool height")
    problem = ocp.Problem(ur5_dyn, T=2.0, q0=UR5_Q0, qT=UR5_GOAL, constraints=[height])
    free = ocp.solve(problem.replace(constraints=[]), ocp.HermiteSimpson(N=20), max_refinements=0)
    z_free = ur5_dyn.frame_pose("tool", free.trajectory.resample(1000.0).q)[:, 2, 3]
    assert z_free.min() < 0.19  # the constraint binds
    sol = ocp.solve(problem, ocp.HermiteSimpson(N=20))
    assert sol.verdict.ok, sol.verdict
    dense = sol.trajectory.resample(1000.0)
    z = np.array([pinocchio_tool(q).translation[2] for q in dense.q[::10]])
    assert z.min() >= 0.2
    assert ur5_dyn.frame_pose("tool", dense.q)[:, 2, 3].min() >= 0.2
    assert 0.0 <= sol.residual <= 1e-3


def test_broken_path_constraint_fails_the_verdict_by_name(dyn_2r):
    """Without refinement, a path constraint broken between the collocation points fails
    the verdict's limits check, which names it; refinement splits and mends it. (Free,
    the tool rises to y = -1.21 m on this swing.)"""
    low = ocp.PathConstraint(
        lambda q, qd, qdd, tau, t: dyn_2r.frame_pose("tool", q)[1, 3], upper=-1.3, name="low"
    )
    problem = ocp.Problem(
        dyn_2r, T=1.0, q0=[-PI / 2 - 0.8, 0.0], qT=[-PI / 2 + 0.8, 0.0], constraints=low
    )
    once = ocp.solve(problem, ocp.Trapezoidal(N=6), max_refinements=0)
    assert once.success
    assert not once.verdict["limits"].passed
    assert "path constraint 'low'" in once.verdict["limits"].message
    refined = ocp.solve(problem, ocp.Trapezoidal(N=6))
    assert refined.verdict.ok, refined.verdict
    assert refined.method.N > 6
    y = dyn_2r.frame_pose("tool", refined.trajectory.resample(1000.0).q)[:, 1, 3]
    assert y.max() <= -1.3


def test_custom_objectives_equal_the_named_and_the_closed_form(dyn_2r):
    """An integral Objective ∫ q̈ᵀq̈ dt is the named "acceleration" term; a terminal one
    w (q1(T) − a)² with q(T) free gives the closed form of the rest-to-rest cubic:
    min 12 x²/T³ + w (x − a)² at x = w a / (w + 12/T³)."""
    import casadi as cs

    kw = dict(T=1.0, q0=[0.0, 0.0], qd0=0.0, qdT=0.0)
    acc = ocp.Objective(lambda q, qd, qdd, tau, t: cs.sumsqr(qdd), name="acc")
    method = ocp.HermiteSimpson(N=10)
    named = ocp.solve(ocp.Problem(dyn_2r, qT=[0.7, -0.2], objective="acceleration", **kw), method)
    mine = ocp.solve(ocp.Problem(dyn_2r, qT=[0.7, -0.2], objective=acc, **kw), method)
    assert mine.cost == pytest.approx(named.cost, rel=1e-8)
    np.testing.assert_allclose(mine.trajectory.q, named.trajectory.q, atol=1e-7)
    a, w = 0.8, 12.0
    pull = ocp.Objective(lambda q, qd, qdd, tau, t: (q[0] - a) ** 2, weight=w, kind="terminal")
    problem = ocp.Problem(dyn_2r, qT=None, objective=["acceleration", pull], **kw)
    sol = ocp.solve(problem, method)
    assert sol.success, sol.message
    x = w * a / (w + 12.0)
    assert sol.trajectory.q[-1, 0] == pytest.approx(x, abs=1e-7)
    assert sol.trajectory.q[-1, 1] == pytest.approx(0.0, abs=1e-7)
    assert sol.cost == pytest.approx(12 * x**2 + w * (x - a) ** 2, rel=1e-7)
    heavier = sol.resolve(
        objective=["acceleration", ocp.Objective(pull.function, weight=2 * w, kind="terminal")]
    )
    assert heavier.trajectory.q[-1, 0] == pytest.approx(2 * w * a / (2 * w + 12.0), abs=1e-7)


@pytest.mark.parametrize(
    "function, kw, field, words",
    [
        (lambda q, qd, qdd, tau, t: q[0] * np.eye(2), {}, "function", "scalar or a vector"),
        (lambda q, qd, qdd, tau, t: None, {}, "function", "got NoneType"),
        (lambda q: q, {}, "function", "failed on CasADi symbols"),
        (lambda q, qd, qdd, tau, t: q[0] + cs_sym("z"), {}, "function", "other than"),
        (lambda q, qd, qdd, tau, t: q, {"lower": [0, 0, 0]}, "lower", "broadcast to"),
        (lambda q, qd, qdd, tau, t: q[0], {"lower": 1.0, "upper": 0.0}, "lower", "exceeds upper"),
    ],
)
def test_bad_path_constraints_name_the_constraint(dyn_2r, function, kw, field, words):
    con = ocp.PathConstraint(function, name="mine", **kw)
    with pytest.raises(models.InputError, match=words) as e:
        ocp.Problem(dyn_2r, T=1.0, q0=[0.0, 0.0], qT=[1.0, 0.0], constraints=[con])
    assert "constraints[0] (PathConstraint 'mine')" in e.value.field
    assert e.value.field.endswith(field) and e.value.rule


def cs_sym(name: str):
    import casadi as cs

    return cs.SX.sym(name)


def test_unknown_frame_inside_a_path_function_names_both(dyn_2r):
    con = ocp.PathConstraint(lambda q, qd, qdd, tau, t: dyn_2r.frame_pose("hand", q)[1, 3])
    with pytest.raises(models.InputError, match="unknown frame 'hand'") as e:
        ocp.Problem(dyn_2r, T=1.0, q0=[0.0, 0.0], qT=[1.0, 0.0], constraints=con)
    assert e.value.field == "Problem: constraints[0] (PathConstraint 'PathConstraint'): function"


def test_nan_at_the_initial_guess_is_refused_before_solving(dyn_2r):
    import casadi as cs

    root = ocp.PathConstraint(lambda q, qd, qdd, tau, t: cs.sqrt(q[0] - 10.0), name="root")
    problem = ocp.Problem(dyn_2r, T=1.0, q0=[0.0, 0.0], qT=[1.0, 0.0], constraints=root)
    with pytest.raises(models.InputError, match="nan at the initial guess") as e:
        ocp.solve(problem, ocp.HermiteSimpson(N=5))
    assert e.value.field == "Problem: constraints[0] (PathConstraint 'root'): function"
    log = ocp.Objective(lambda q, qd, qdd, tau, t: cs.log(q[1] - 1.0), name="log")
    problem = ocp.Problem(dyn_2r, T=1.0, q0=[0.0, 0.0], qT=[1.0, 0.0], objective=["torque", log])
    with pytest.raises(models.InputError, match="at the initial guess") as e:
        ocp.solve(problem, ocp.HermiteSimpson(N=5))
    assert e.value.field == "Problem: objective[1] (Objective 'log'): function"


@pytest.mark.parametrize(
    "make, field, words",
    [
        (lambda: ocp.PathConstraint("q", lower=0), "function", "callable"),
        (lambda: ocp.PathConstraint(abs, lower=np.nan), "lower", "not NaN"),
        (lambda: ocp.PathConstraint(abs, upper="high"), "upper", "numeric"),
        (lambda: ocp.Objective(abs, weight=-1.0), "weight", ">= 0"),
        (lambda: ocp.Objective(abs, kind="final"), "kind", "one of"),
        (lambda: ocp.Objective(abs, name=""), "name", "non-empty"),
    ],
)
def test_bad_custom_term_arguments(make, field, words):
    with pytest.raises(models.InputError, match=words) as e:
        make()
    assert e.value.field.endswith(field)


def test_objective_must_be_scalar_and_lists_checked(dyn_2r):
    vec = ocp.Objective(lambda q, qd, qdd, tau, t: q, name="vec")
    with pytest.raises(models.InputError, match="must return a scalar") as e:
        ocp.Problem(dyn_2r, T=1.0, q0=[0.0, 0.0], qT=[1.0, 0.0], objective=vec)
    assert e.value.field == "Problem: objective[0] (Objective 'vec'): function"
    with pytest.raises(models.InputError, match="objective\\[1\\]"):
        ocp.Problem(dyn_2r, T=1.0, q0=[0.0, 0.0], qT=[1.0, 0.0], objective=["torque", 3])
