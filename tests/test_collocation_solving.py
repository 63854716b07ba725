"""Solving: cart-pole swing-up, 2R swing and verify, minimum time, infeasibility, re-solves,
path constraints, objectives and fatrop."""

import importlib

import numpy as np
import pytest

import models
import ocp

solve_module = importlib.import_module("ocp.collocation.solving")
PI = np.pi


@pytest.fixture(scope="module")
def cart_pole():
    return models.derive(models.cart_pole(1.0, 0.3, 0.5))


def swing_up(dyn):
    """Kelly (2017), section 6: distance 1 m, T = 2 s, |u| <= 20 N, |x| <= 2 m, min ∫u²."""
    return ocp.Problem(
        dyn,
        T=2.0,
        q0=[0.0, 0.0],
        qT=[1.0, PI],
        limits={"effort": 20.0, "q_lower": [-2.0, -np.inf], "q_upper": [2.0, np.inf]},
    )


CART_POLE_METHODS = [ocp.Trapezoidal(50), ocp.HermiteSimpson(25), ocp.Radau(15, degree=3)]


@pytest.fixture(scope="module")
def swing_up_solutions(cart_pole):
    pr = swing_up(cart_pole)
    return {
        (repr(m), f): ocp.solve(pr, m, formulation=f)
        for m in CART_POLE_METHODS
        for f in ("inverse", "forward")
    }


def test_cart_pole_swing_up_every_method_and_formulation(swing_up_solutions):
    ref = ocp.solve(
        swing_up_solutions[(repr(CART_POLE_METHODS[1]), "inverse")].problem, ocp.HermiteSimpson(60)
    )
    assert ref.success
    for (m, f), sol in swing_up_solutions.items():
        assert sol.success, (m, f, sol.message)
        # same NLP solution for both formulations; all methods agree within their error
        twin = swing_up_solutions[(m, "forward" if f == "inverse" else "inverse")]
        assert sol.cost == pytest.approx(twin.cost, rel=1e-6)
        assert sol.cost == pytest.approx(ref.cost, rel=0.01), (m, f)
        tr = sol.trajectory
        np.testing.assert_allclose(tr.q[-1], [1.0, PI], atol=1e-8)
        assert np.all(np.abs(tr.tau[:, 1]) == 0.0)  # the pole is passive
        assert np.max(np.abs(tr.tau[:, 0])) <= 20.0 + 1e-6
        assert np.max(np.abs(tr.q[:, 0])) <= 2.0 + 1e-6
    # Kelly reports about 58.8 N²·s for this problem
    assert ref.cost == pytest.approx(58.8, abs=0.3)


def test_cart_pole_verify_passive_joint(swing_up_solutions):
    sol = swing_up_solutions[(repr(CART_POLE_METHODS[1]), "inverse")]
    v = sol.verify()
    assert v.residual < 0.5  # N between nodes, on a 25-interval grid
    assert v.simulated is not None and v.note == ""


def lecture_swing(arm):
    return ocp.Problem(arm, T=1.5, q0=[-PI / 2, 0.0], qT=[0.0, 0.0])


@pytest.mark.parametrize(
    "method", [ocp.Trapezoidal(50), ocp.HermiteSimpson(50), ocp.Radau(50, degree=3)], ids=repr
)
def test_2r_minimum_torque_swing_and_verify(dyn_2r, method):
    sol = ocp.solve(lecture_swing(dyn_2r), method)
    assert sol.success, sol.message
    assert sol.cost == pytest.approx(239.34, rel=0.01)
    v = sol.verify()
    if isinstance(method, ocp.Trapezoidal):
        assert v.max_deviation < 0.05  # second order only
    else:
        assert v.max_deviation < 1e-3, v
        assert v.residual < 0.1
    assert len(v.deviation) == 2 and v.max_deviation == max(v.deviation)


def test_verify_detects_wrong_dynamics(dyn_2r):
    """A solution verified against a heavier arm deviates: verify can fail."""
    sol = ocp.solve(lecture_swing(dyn_2r), ocp.HermiteSimpson(30))
    heavy = models.derive(models.planar_2r(m2=1.5))
    wrong = ocp.Solution(**{**vars(sol), "problem": lecture_swing(heavy)})
    assert wrong.verify().max_deviation > 100 * sol.verify().max_deviation
    assert wrong.verify().residual > 1.0


def minimum_time(arm, effort, method, **solve_options):
    pr = ocp.Problem(
        arm,
        T=(0.1, 5.0),
        q0=[-PI / 2, 0.0],
        qT=[0.0, 0.0],
        objective={"time": 1.0},
        limits={"effort": effort},
    )
    return ocp.solve(pr, method, **solve_options)


@pytest.mark.parametrize(
    "method", [ocp.Trapezoidal(40), ocp.HermiteSimpson(30), ocp.Radau(20)], ids=repr
)
def test_minimum_time_bang_bang_and_monotone(dyn_2r, method):
    T_star = []
    for effort in (20.0, 30.0, 45.0):
        sol = minimum_time(dyn_2r, effort, method, max_refinements=0)  # points on the mesh
        assert sol.success, sol.message
        tau = sol.trajectory.tau
        if isinstance(method, ocp.Radau):
            tau = tau[1:]  # t = 0 is no Radau point: there τ is the polynomial extrapolated
        # bang-bang-like: each joint sits on a torque limit at >= 90 % of the points
        assert np.all(np.mean(np.abs(tau) > 0.98 * effort, axis=0) >= 0.9)
        assert np.max(np.abs(tau)) <= effort + 1e-6
        assert sol.trajectory.duration == pytest.approx(sol.cost)
        T_star.append(sol.trajectory.duration)
    assert T_star[0] > T_star[1] > T_star[2]


def test_infeasible_short_horizon_returns_failure(dyn_2r):
    pr = ocp.Problem(dyn_2r, T=0.05, q0=[-PI / 2, 0.0], qT=[PI / 2, 0.0], limits={"effort": 10.0})
    sol = ocp.solve(pr, ocp.HermiteSimpson(20))
    assert not sol.success and not sol
    assert sol.status == "Infeasible_Problem_Detected"
    assert sol.message.startswith("infeasible:") and "T = 0.05 s" in sol.message


def test_infeasible_gravity_message_names_the_joint(dyn_2r):
    pr = ocp.Problem(dyn_2r, T=2.0, q0=[0.0, 0.0], qT=[PI / 2, 0.0], limits={"effort": [30.0, 5.0]})
    sol = ocp.solve(pr, ocp.HermiteSimpson(20))
    assert not sol.success
    # Not a proof of infeasibility (the arm may pass q0 at rest), so a note after the hint.
    assert sol.message.startswith("infeasible: no motion satisfies")
    assert (
        "note: joint 'joint2' torque limit 5 N·m is below the gravity torque at q0" in sol.message
    )
    assert any("joint2" in issue for issue in solve_module.diagnose(pr))


def test_gravity_note_is_not_called_the_cause(dyn_2r):
    """A torque limit below the gravity torque at qT does not make a problem infeasible:
    the arm can arrive at rest with q̈(T) ≠ 0 (review finding). A solvable such problem
    succeeds, and a short horizon's failure blames the horizon first."""
    lim = {"effort": 15.0}
    qT = [PI / 6, PI / 3]
    g = dyn_2r.gravity(np.array(qT))
    assert np.abs(g).max() > 15.0  # the note's premise holds
    ok = ocp.solve(
        ocp.Problem(dyn_2r, T=2.0, q0=[-PI / 2, 0.0], qT=qT, limits=lim), ocp.HermiteSimpson(30)
    )
    assert ok.success and np.max(np.abs(ok.trajectory.tau)) <= 15.0 + 1e-6
    short = ocp.solve(
        ocp.Problem(dyn_2r, T=0.05, q0=[-PI / 2, 0.0], qT=qT, limits=lim), ocp.HermiteSimpson(30)
    )
    assert not short.success
    assert "T = 0.05 s it may be too short" in short.message
    assert short.message.index("too short") < short.message.index("note: joint")


def test_not_converged_is_a_result(dyn_2r):
    sol = ocp.solve(lecture_swing(dyn_2r), ocp.HermiteSimpson(20), options={"max_iter": 2})
    assert not sol.success and sol.status == "Maximum_Iterations_Exceeded"
    assert "iteration limit" in sol.message and sol.iterations == 2


def test_resolve_reuses_the_nlp(dyn_2r_payload):
    pr = ocp.Problem(dyn_2r_payload, T=1.5, q0=[-PI / 2, 0.0], qT=[0.0, 0.0])
    first = ocp.solve(pr, ocp.HermiteSimpson(20), max_refinements=0)
    assert first.success
    n_built = len(solve_module._CACHE)
    costs = []
    for mass in (0.0, 0.5, 1.0):
        sol = first.resolve(p={"payload_mass": mass})
        assert sol.success and sol.stats["cached"] and sol.stats["build_time"] == 0.0
        costs.append(sol.cost)
    assert costs[0] == pytest.approx(first.cost, rel=1e-6) and costs[0] < costs[1] < costs[2]
    other = first.resolve(q0=[-1.0, 0.5], qT=[0.5, -0.5], T=2.0, limits={"effort": 100.0})
    assert other.success and other.stats["cached"]
    np.testing.assert_allclose(other.trajectory.q[[0, -1]], [[-1.0, 0.5], [0.5, -0.5]], atol=1e-9)
    assert other.trajectory.duration == pytest.approx(2.0)
    assert len(solve_module._CACHE) == n_built
    # a fresh solve of the same problem gives the same optimum as the re-solve
    fresh = ocp.solve(
        pr.replace(p={"payload_mass": 1.0}), ocp.HermiteSimpson(20), max_refinements=0
    )
    assert fresh.cost == pytest.approx(costs[2], rel=1e-6)
    # weights are parameters too
    w = first.resolve(objective={"torque": [2.0, 2.0]})
    assert w.stats["cached"] and w.cost == pytest.approx(2 * first.cost, rel=1e-6)


def test_stats_and_solution_fields(dyn_2r):
    sol = ocp.solve(lecture_swing(dyn_2r), ocp.Radau(10, degree=4), max_refinements=0)
    st = sol.stats
    for k in (
        "build_time",
        "solve_time",
        "eval_time",
        "solver_time",
        "n_variables",
        "n_constraints",
    ):
        assert k in st
    assert st["eval_time"] > 0 and st["solve_time"] >= st["eval_time"]
    assert sol.iterations > 0 and np.isfinite(sol.cost)
    tr = sol.trajectory
    assert tr.joint_names == ["joint1", "joint2"] and tr.meta["degree"] == 4
    assert tr.n_samples == 10 * 4 + 1  # t = 0 and the 4 Radau points of each interval
    assert "Solution(success=True" in repr(sol)


def test_initial_guess_from_a_trajectory(dyn_2r):
    pr = lecture_swing(dyn_2r)
    base = ocp.solve(pr, ocp.HermiteSimpson(25), max_refinements=0)
    warm = ocp.solve(pr, ocp.HermiteSimpson(25), initial_guess=base.trajectory, max_refinements=0)
    assert warm.success and warm.iterations < base.iterations
    assert warm.cost == pytest.approx(base.cost, rel=1e-6)
    # a q-only guess on another time scale is differentiated and stretched
    t = np.linspace(0.0, 3.0, 31)
    q = np.stack([-PI / 2 + (PI / 2) * t / 3.0, np.zeros_like(t)], axis=1)
    other = ocp.solve(
        pr, ocp.HermiteSimpson(25), initial_guess=ocp.Trajectory(t, q=q), max_refinements=0
    )
    assert other.success and other.cost == pytest.approx(base.cost, rel=1e-6)


def test_partially_free_boundary(dyn_2r):
    pr = ocp.Problem(dyn_2r, T=1.5, q0=[-PI / 2, 0.0], qT=[0.0, None], qdT=[0.0, None])
    sol = ocp.solve(pr, ocp.HermiteSimpson(25))
    assert sol.success
    assert sol.trajectory.q[-1, 0] == pytest.approx(0.0, abs=1e-9)
    assert sol.cost < ocp.solve(lecture_swing(dyn_2r), ocp.HermiteSimpson(25)).cost


@pytest.mark.parametrize(
    "method", [ocp.Trapezoidal(20), ocp.HermiteSimpson(12), ocp.Radau(8, 3)], ids=repr
)
def test_path_constraints_hold_at_their_times(dyn_2r, method):
    cons = [
        ocp.Waypoint([-1.0, 0.5], fraction=0.37),
        ocp.Waypoint([0.3], t=0.9, joints=["joint2"]),
        ocp.ToolPosition([1.0, -1.2, 0.0], fraction=0.75),
        ocp.ToolBox([0.0, -2.1, -1.0], [2.1, 0.1, 1.0]),
    ]
    pr = ocp.Problem(dyn_2r, T=1.5, q0=[-PI / 2, 0.0], qT=[0.0, 0.0], constraints=cons)
    sol = ocp.solve(pr, method)
    assert sol.success, sol.message
    tr = sol.trajectory
    np.testing.assert_allclose(tr.sample([0.37 * 1.5]).q[0], [-1.0, 0.5], atol=1e-8)
    assert tr.sample([0.9]).q[0, 1] == pytest.approx(0.3, abs=1e-8)
    xyz = dyn_2r.tool_pose(tr.sample([0.75 * 1.5]).q[0])[:3, 3]
    np.testing.assert_allclose(xyz, [1.0, -1.2, 0.0], atol=1e-8)
    xy = dyn_2r.tool_pose(tr.q)[:, :2, 3]
    assert xy[:, 0].min() >= -1e-7 and xy[:, 1].max() <= 0.1 + 1e-7
    free = ocp.solve(lecture_swing(dyn_2r), method)
    assert free.cost < sol.cost
    assert dyn_2r.tool_pose(free.trajectory.q)[:, 0, 3].min() < -0.05  # the box binds


@pytest.mark.parametrize(
    "objective",
    [
        {"torque": 1.0, "power": 0.1},
        {"torque": 1.0, "jerk": 1e-3},
        {"acceleration": 1.0},
        {"torque": 0.1, "abs_power": 1.0},
    ],
    ids=lambda o: "+".join(o),
)
def test_objective_terms(dyn_2r, objective):
    pr = ocp.Problem(dyn_2r, T=1.5, q0=[-PI / 2, 0.0], qT=[0.0, 0.0], objective=objective)
    sol = ocp.solve(pr, ocp.Radau(12, degree=3))
    assert sol.success, sol.message
    base = ocp.solve(lecture_swing(dyn_2r), ocp.Radau(12, degree=3))
    if "torque" in objective and objective["torque"] == 1.0:
        assert sol.cost > base.cost  # an extra non-negative term
    if objective == {"acceleration": 1.0}:
        # min ∫q̈² rest to rest: the cubic, whatever the dynamics
        t = np.linspace(0, 1.5, 7)
        s = t / 1.5
        np.testing.assert_allclose(
            sol.trajectory.sample(t).q[:, 0], -PI / 2 * (1 - 3 * s**2 + 2 * s**3), atol=1e-6
        )


def test_fatrop_agrees_with_ipopt(cart_pole, dyn_2r):
    pr = swing_up(cart_pole)
    for m in (ocp.Trapezoidal(30), ocp.Radau(10, 3)):
        a = ocp.solve(pr, m, max_refinements=0)
        b = ocp.solve(pr, m, solver="fatrop", formulation="forward", max_refinements=0)
        assert b.success, b.message
        assert b.cost == pytest.approx(a.cost, rel=1e-6)
    cons = [
        ocp.Waypoint([-1.0, 0.5], fraction=0.37),
        ocp.ToolPosition([1.0, -1.2, 0.0], fraction=0.75),
        ocp.ToolBox([0.0, -2.1, -1.0], [2.1, 0.1, 1.0]),
    ]
    pr = ocp.Problem(
        dyn_2r,
        T=1.5,
        q0=[-PI / 2, 0.0],
        qT=[0.0, 0.0],
        constraints=cons,
        objective={"torque": 1.0, "jerk": 1e-3},
    )
    a = ocp.solve(pr, ocp.HermiteSimpson(12), max_refinements=0)
    b = ocp.solve(pr, ocp.HermiteSimpson(12), solver="fatrop", max_refinements=0)
    assert b.success, b.message
    assert b.cost == pytest.approx(a.cost, rel=1e-6)
    mt = minimum_time(dyn_2r, 30.0, ocp.HermiteSimpson(20), max_refinements=0)
    mt_f = ocp.solve(mt.problem, ocp.HermiteSimpson(20), solver="fatrop", max_refinements=0)
    assert mt_f.success and mt_f.trajectory.duration == pytest.approx(
        mt.trajectory.duration, rel=1e-5
    )


def test_resolve_initial_guess_choices(dyn_2r):
    first = ocp.solve(lecture_swing(dyn_2r), ocp.HermiteSimpson(20), max_refinements=0)
    new_goal = dict(qT=[0.3, -0.2])
    fresh = ocp.solve(
        lecture_swing(dyn_2r).replace(**new_goal), ocp.HermiteSimpson(20), max_refinements=0
    )
    auto = first.resolve(**new_goal)  # boundary changed: straight-line guess, like a fresh solve
    assert auto.cost == pytest.approx(fresh.cost, rel=1e-9) and auto.iterations == fresh.iterations
    warm = first.resolve(**new_goal, initial_guess="previous")
    assert warm.success and warm.cost == pytest.approx(fresh.cost, rel=1e-6)
    same_bc = first.resolve(T=1.6)  # boundary unchanged: warm start from the solution
    cold = first.resolve(T=1.6, initial_guess=None)
    assert same_bc.iterations < cold.iterations and same_bc.cost == pytest.approx(
        cold.cost, rel=1e-6
    )
    with pytest.raises(ValueError, match="initial_guess must be 'auto', 'previous'"):
        first.resolve(initial_guess="warm")


# -------------------- bad inputs: an error that names the field, the value and the rule
def test_solve_bad_option_is_a_value_error_and_prefix_accepted():
    import ocp

    problem = ocp.Problem(models.derive(models.slider()), T=1.0, q0=[0.0], qT=[1.0])
    with pytest.raises(ValueError, match=r"ipopt solver rejects options=\{'bogus': 1\}.*bogus"):
        ocp.solve(problem, options={"bogus": 1})
    sol = ocp.solve(problem, options={"ipopt.max_iter": 50})  # CasADi's spelling
    assert sol.success and sol.cost == pytest.approx(12.0, rel=1e-8)


def test_solution_meta_carries_the_model_digest():
    import ocp

    dyn = models.derive(models.slider())
    sol = ocp.solve(ocp.Problem(dyn, T=1.0, q0=[0.0], qT=[1.0]), method=ocp.Trapezoidal(4))
    assert sol.trajectory.meta["model_digest"] == dyn.robot.digest()


@pytest.mark.parametrize(
    "method", [ocp.HermiteSimpson(N=6), ocp.Radau(N=5, degree=4)], ids=["hs", "radau"]
)
def test_saved_solution_samples_exactly_and_warm_starts(dyn_2r, tmp_path, method):
    """Issue 19: a solution's .npz lost its collocation interpolant when reloaded."""
    problem = ocp.Problem(dyn_2r, T=1.0, q0=[0.0, 0.0], qT=[1.0, 0.5])
    sol = ocp.solve(problem, method=method, max_refinements=2)
    assert sol.success and len(sol.mesh_history) >= 2  # a refined, non-uniform mesh
    path = sol.save(tmp_path / "sol.npz")
    back = ocp.Solution.load(path)
    a, b = sol.trajectory.resample(1000.0), back.trajectory.resample(1000.0)
    for k in ("q", "qd", "qdd", "tau"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    hermite = ocp.Trajectory.load(path).replace(interpolation="hermite").resample(1000.0)
    assert np.abs(hermite.qdd - a.qdd).max() > 1e-6  # Hermite alone would not be exact
    assert back.method == sol.method and back.limit_points == sol.limit_points
    assert back.verdict.status == sol.verdict.status and back.cost == sol.cost
    assert back.mesh_history == sol.mesh_history and back.problem is None
    with pytest.raises(ocp.InputError, match="problem"):
        back.warm_start()
    again = back.warm_start(problem)
    assert again.success and again.mesh_history[0].iterations <= sol.mesh_history[-1].iterations
    assert again.cost == pytest.approx(sol.cost, rel=1e-6)


def test_solution_load_of_a_plain_trajectory_file_says_so(dyn_2r, tmp_path):
    traj = ocp.reference([0.0, 0.0], [1.0, 0.5], v_max=1.0, a_max=2.0, j_max=10.0, rate=100.0)
    path = traj.save(tmp_path / "ref.npz")
    with pytest.raises(ocp.InputError, match="Solution.save"):
        ocp.Solution.load(path)


def test_solution_load_of_a_missing_file_names_solution_load(tmp_path):
    with pytest.raises(ocp.InputError, match="Solution.load: path") as e:
        ocp.Solution.load(tmp_path / "nosuch.npz")
    assert e.value.field == "Solution.load: path"
