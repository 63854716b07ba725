"""Problem and path-constraint validation: every class of bad input raises a clear ValueError."""

import numpy as np
import pytest

import models
import ocp


def make(dyn, **kw):
    args = dict(T=1.0, q0=[0.0, 0.0], qT=[1.0, 0.5])
    args.update(kw)
    return ocp.Problem(dyn, **args)


def test_defaults_and_free_entries(dyn_2r):
    pr = make(dyn_2r, q0=[0.0, None], qdT=[np.nan, 0.0])
    assert np.isnan(pr.q0[1]) and pr.q0[0] == 0.0
    assert np.isnan(pr.qdT[0]) and pr.qd0.tolist() == [0.0, 0.0]
    assert pr.objective.keys() == {"torque"} and pr.objective["torque"].tolist() == [1.0, 1.0]
    assert not pr.free_T and pr.T == 1.0
    free = make(dyn_2r, T=(0.5, 2.0), objective={"time": 1.0, "torque": [0.1, 0.2]})
    assert free.free_T and free.T_bounds == (0.5, 2.0)
    # limits override the robot's (which has none)
    lim = make(dyn_2r, limits={"effort": 30.0, "q_lower": -3.0}).limits
    assert lim.effort.tolist() == [30.0, 30.0] and lim.q_upper.tolist() == [np.inf, np.inf]


def test_structure_ignores_values_but_not_shape(dyn_2r):
    a = make(dyn_2r)
    assert a.structure() == make(dyn_2r, T=2.0, qT=[0.3, 0.1], limits={"effort": 9.0}).structure()
    assert a.structure() != make(dyn_2r, T=(0.5, 2.0)).structure()
    assert a.structure() != make(dyn_2r, objective={"torque": 1.0, "jerk": 0.1}).structure()
    wp = [ocp.Waypoint([0.5, 0.2], fraction=0.5)]
    assert make(dyn_2r, constraints=wp).structure() != a.structure()


def test_replace(dyn_2r):
    a = make(dyn_2r)
    b = a.replace(qT=[0.2, 0.2], T=3.0)
    assert b.qT.tolist() == [0.2, 0.2] and b.T == 3.0 and a.T == 1.0
    with pytest.raises(ValueError, match="unknown field 'q1'"):
        a.replace(q1=[0, 0])


@pytest.mark.parametrize(
    "kw, msg",
    [
        (dict(T=0.0), "T must be > 0"),
        (dict(T=-1.0), "T must be > 0"),
        (dict(T=float("nan")), "T must be finite"),
        (dict(T="long"), "T must be a number"),
        (dict(T=(1.0,)), r"\(T_min, T_max\)"),
        (dict(T=(2.0, 1.0)), "T_min = 2.0 exceeds T_max"),
        (dict(T=(0.0, 1.0)), "T_min must be > 0"),
        (dict(q0=[0.0]), r"q0 must have shape \(2,\)"),
        (dict(qT=[[1.0, 2.0]]), r"qT must have shape \(2,\)"),
        (dict(q0=["a", 0.0]), "q0 must be numeric"),
        (dict(qd0=[np.inf, 0.0]), "qd0 must be finite or free"),
        (dict(objective="energy"), "unknown objective term 'energy'"),
        (dict(objective={}), "non-empty dict"),
        (dict(objective=3), "objective must be a term name"),
        (dict(objective={"torque": -1.0}), "must be finite and >= 0"),
        (dict(objective={"torque": [1.0, 2.0, 3.0]}), r"shape \(2,\)"),
        (dict(objective={"power": [1.0, 2.0]}), "must be a number"),
        (dict(objective={"time": 1.0}), "needs a free horizon"),
        (dict(limits=[1, 2]), "limits must be a dict"),
        (dict(limits={"torque": 5.0}), "unknown limits key 'torque'"),
        (dict(limits={"effort": 0.0}), r"limits\['effort'\] must be > 0"),
        (dict(limits={"velocity": [1.0, -1.0]}), r"limits\['velocity'\] must be > 0"),
        (dict(limits={"effort": [1.0, 2.0, 3.0]}), r"shape \(2,\)"),
        (dict(limits={"q_lower": np.nan}), "is NaN"),
        (dict(limits={"q_lower": 1.0, "q_upper": 0.0}), "q_lower 1.0 > q_upper 0.0"),
        (dict(limits={"q_upper": 0.5}), "qT: joint 'joint1' value 1 is outside its limits"),
        (dict(q0=[-1.0, 0.0], limits={"q_lower": -0.5}), "q0: joint 'joint1' value -1"),
        (dict(qd0=[2.0, 0.0], limits={"velocity": 1.0}), "qd0: joint 'joint1'"),
        (dict(p=[1.0]), "has no parameters"),
        (dict(constraints=[3]), r"constraints\[0\] must be ocp.Waypoint"),
        (dict(constraints=5), "constraints must be a list"),
    ],
)
def test_problem_bad_inputs(dyn_2r, kw, msg):
    with pytest.raises(ValueError, match=msg):
        make(dyn_2r, **kw)


def test_problem_bad_dyn_and_parameters(dyn_2r_payload):
    with pytest.raises(ValueError, match="dyn must be a models.Dynamics"):
        ocp.Problem(models.planar_2r(), T=1.0, q0=[0, 0], qT=[1, 1])
    with pytest.raises(ValueError, match="unknown model parameter 'mass'"):
        make(dyn_2r_payload, p={"mass": 1.0})
    assert make(dyn_2r_payload, p={"payload_mass": 2.0}).p.tolist() == [2.0]


@pytest.mark.parametrize(
    "make_con, msg",
    [
        (lambda: ocp.Waypoint([0, 0]), "give the time t"),
        (lambda: ocp.Waypoint([0, 0], t=0.5, fraction=0.5), "not both"),
        (lambda: ocp.Waypoint([0, 0], fraction=1.5), r"fraction must lie in \[0, 1\]"),
        (lambda: ocp.Waypoint([0, 0], t=-1.0), "t must be finite and >= 0"),
        (lambda: ocp.Waypoint([0, np.nan], t=0.5), "q must be finite"),
        (
            lambda: ocp.Waypoint([0, 1], t=0.5, joints=["joint1"]),
            "joints has 1 entries but q has 2",
        ),
        (lambda: ocp.Waypoint([0, 1], t=0.5, joints=["joint1", "joint1"]), "must not repeat"),
        (lambda: ocp.Waypoint([], t=0.5), "must not be empty"),
        (lambda: ocp.ToolPosition([0, 0], t=0.5), r"target must have shape \(3,\)"),
        (lambda: ocp.ToolPosition([0, 0, 0]), "give the time t"),
        (lambda: ocp.ToolBox([0, 0, 1], [1, 1, 0]), "lower\\[2\\] = 1.0 exceeds upper"),
        (lambda: ocp.ToolBox([0, 0], [1, 1, 1]), r"lower must have shape \(3,\)"),
        (lambda: ocp.ToolBox([0, 0, np.nan], [1, 1, 1]), "lower must be finite"),
    ],
)
def test_constraint_bad_inputs(make_con, msg):
    with pytest.raises(ValueError, match=msg):
        make_con()


@pytest.mark.parametrize(
    "kw, cons, msg",
    [
        ({}, [ocp.Waypoint([0, 0, 0], t=0.5)], "q must have 2 entries"),
        ({}, [ocp.Waypoint([0.1], t=0.5, joints=["elbow"])], "unknown joint 'elbow'"),
        ({}, [ocp.Waypoint([0.1], t=0.5, joints=[2])], "joint index 2 out of range"),
        ({}, [ocp.Waypoint([0.1, 0.2], t=0.5, joints=[0, "joint1"])], "same joint twice"),
        ({}, [ocp.Waypoint([0, 0], t=1.5)], "beyond the horizon"),
        (dict(T=(0.5, 2.0)), [ocp.Waypoint([0, 0], t=0.5)], "give fraction, not t"),
        (
            dict(limits={"q_upper": 2.0}),
            [ocp.Waypoint([3.0, 0.0], fraction=0.5)],
            "outside its limits",
        ),
        ({}, [ocp.ToolPosition([1.0, 1.0, 0.3], t=0.5)], "tool's z is always 0 m"),
        ({}, [ocp.ToolBox([-1, -1, 0.1], [1, 1, 1])], "tool's z is always 0 m"),
    ],
)
def test_constraints_checked_against_the_robot(dyn_2r, kw, cons, msg):
    with pytest.raises(ValueError, match=msg):
        make(dyn_2r, constraints=cons, **kw)


def test_solve_bad_inputs(dyn_2r):
    pr = make(dyn_2r)
    with pytest.raises(ValueError, match="problem must be an ocp.Problem"):
        ocp.solve("problem")
    with pytest.raises(ValueError, match="method must be"):
        ocp.solve(pr, "trapezoidal")
    with pytest.raises(ValueError, match="formulation must be one of"):
        ocp.solve(pr, formulation="lagrange")
    with pytest.raises(ValueError, match="solver must be one of"):
        ocp.solve(pr, solver="snopt")
    with pytest.raises(ValueError, match="initial_guess must be None or an ocp.Trajectory"):
        ocp.solve(pr, initial_guess=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="initial_guess has 1 joints"):
        ocp.solve(pr, initial_guess=ocp.Trajectory([0, 1], q=[[0.0], [1.0]]))
    with pytest.raises(ValueError, match="positive duration"):
        ocp.solve(pr, initial_guess=ocp.Trajectory([0], q=[[0.0, 0.0]]))
    with pytest.raises(ValueError, match="options must be a dict"):
        ocp.solve(pr, options=["max_iter", 3])
    with pytest.raises(ValueError, match="option names must be strings"):
        ocp.solve(pr, options={1: 2})


def test_solution_method_bad_inputs(dyn_2r):
    sol = ocp.solve(make(dyn_2r), ocp.Trapezoidal(5))
    with pytest.raises(ValueError, match="points_per_interval"):
        sol.verify(points_per_interval=0)
    with pytest.raises(ValueError, match="unknown field 'Tf'"):
        sol.resolve(Tf=2.0)
    with pytest.raises(ValueError, match="T must be > 0"):
        sol.resolve(T=-2.0)


# -------------------- bad inputs: an error that names the field, the value and the rule
@pytest.mark.parametrize(
    "limits, rule",
    [
        ({"q_lower": np.inf}, r"limits\['q_lower'\] is inf at joint 'joint1'.*no joint value"),
        ({"q_upper": -np.inf}, r"limits\['q_upper'\] is -inf at joint 'joint1'"),
    ],
)
def test_problem_rejects_impossible_infinite_limits(dyn_2r, limits, rule):
    import ocp

    with pytest.raises(ValueError, match=rule):
        ocp.Problem(dyn_2r, T=1.0, q0=None, qT=None, limits=limits)


@pytest.mark.parametrize("T", ["2", True])
def test_problem_horizon_must_be_a_number(dyn_2r, T):
    import ocp

    with pytest.raises(ValueError, match=r"Problem: T must be a number"):
        ocp.Problem(dyn_2r, T=T, q0=[0, 0], qT=[1, 1])
