"""Mesh refinement to a tolerance, limits on the dense samples and the verdict.

Oracles: Pinocchio's RNEA plus the URDF's damping on the 1 kHz samples (the residual),
the limits themselves sample by sample, and a solve on a 4x finer mesh (no ringing).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import models
import ocp
from ocp.collocation.refinement import default_intervals
from ocp.limit_checks import violations
from tests import robots

PI = np.pi
UR5_Q0 = [0.0, -1.57, 1.57, 0.0, 0.0, 0.0]
UR5_QT = [1.2, -0.8, 0.9, 0.6, -0.5, 1.0]
PANDA_Q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.5, 0.5])


def lecture_swing(arm):
    """The 2R swing from hanging to horizontal in 1.5 s, minimum torque."""
    return ocp.Problem(arm, T=1.5, q0=[-PI / 2, 0.0], qT=[0.0, 0.0])


def urdf_damping(path, joint_names) -> np.ndarray:
    """(n,) viscous damping of the joints as the URDF file states it [N·m·s/rad]."""
    root = ET.parse(path).getroot()
    out = {}
    for j in root.iter("joint"):
        d = j.find("dynamics")
        out[j.get("name")] = float(d.get("damping", 0.0)) if d is not None else 0.0
    return np.array([out[n] for n in joint_names])


def dense_checks(name: str, sol, tolerance: float = 1e-3) -> None:
    """On the 1 kHz samples: |τ − (RNEA + damping·q̇)| <= tolerance of each effort limit,
    and every q, q̇, τ within its limit (beyond 1e-9 relative float noise)."""
    pin = pytest.importorskip("pinocchio")
    robot, path = robots.robot(name)
    model, data = robots.pin_model(name)
    tr = sol.trajectory.resample(1000.0)
    assert tr.n_samples == 2001
    damping = urdf_damping(path, robot.joint_names)
    rnea = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(tr.q, tr.qd, tr.qdd)])
    err = np.abs(tr.tau - (rnea + damping * tr.qd)) / robot.limits.effort
    assert err.max() <= tolerance, err.max(axis=0)
    found = violations(robot.limits, tr.t, q=tr.q, qd=tr.qd, tau=tr.tau)
    assert not found, [(v.joint, v.kind, v.excess_ratio) for v in found]


# ---------------------------------------------------------------------------- UR5
@pytest.fixture(scope="module")
def ur5_reach(ur5):
    dyn = models.derive(ur5)
    return ocp.solve(ocp.Problem(dyn, T=2.0, q0=UR5_Q0, qT=UR5_QT))


def test_ur5_reach_verdict_ok_and_dense_samples_hold(ur5_reach):
    sol = ur5_reach
    assert sol.success and sol.verdict.ok, str(sol.verdict)
    assert [c.name for c in sol.verdict.checks] == ["converged", "residual", "limits"]
    assert sol.residual <= 1e-3 and sol.verdict["residual"].limit == 1e-3
    dense_checks("ur5", sol)
    # what refinement did is on record, and the last round is the solution
    hist = sol.mesh_history
    assert len(hist) >= 2 and hist[0].intervals == default_intervals(2.0) == 25
    assert hist[0].violations > 0  # the first mesh breaks limits between its nodes
    assert hist[-1].intervals == sol.method.N and hist[-1].cost == sol.cost
    assert hist[-1].violations == 0 and sol.limit_points
    assert 0.99 <= sol.peak_ratios["velocity"] <= 1.0 + 1e-9


def test_without_refinement_the_same_problem_fails_its_verdict(ur5_reach):
    """The first mesh alone misses the tolerance and breaks limits: the verdict says so."""
    sol = ocp.solve(ur5_reach.problem, max_refinements=0)
    assert sol.success and not sol.verdict.ok
    assert sol.verdict.status == "residual, limits"
    assert "tolerance" in sol.verdict["residual"].message
    assert "velocity" in sol.verdict["limits"].message
    assert sol.verdict.message.startswith("dynamics residual")


def test_resolve_starts_from_the_refined_mesh(ur5_reach):
    again = ur5_reach.resolve()
    assert again.mesh_history[0].intervals == ur5_reach.method.N
    assert len(again.mesh_history) == 1  # the refined mesh holds: no further round
    twice = ur5_reach.resolve()
    assert twice.mesh_history[0].cached  # same mesh and limit points: the NLP is reused
    assert again.verdict.ok and again.cost == pytest.approx(ur5_reach.cost, rel=1e-6)


def test_resolve_from_the_initial_mesh_is_a_fresh_solve(dyn_2r):
    pr = lecture_swing(dyn_2r)
    first = ocp.solve(pr, ocp.HermiteSimpson(10))
    assert first.method.N > 10 and first.verdict.ok
    goal = {"qT": [0.3, -0.2]}
    fresh = ocp.solve(pr.replace(**goal), ocp.HermiteSimpson(10))
    again = first.resolve(mesh="initial", initial_guess=None, **goal)
    assert again.mesh_history[0].intervals == 10 and again.mesh_history[0].cached
    assert again.cost == fresh.cost and again.method == fresh.method  # bit for bit
    with pytest.raises(ValueError, match="mesh must be 'final' or 'initial'"):
        first.resolve(mesh="coarse")


# ---------------------------------------------------------------------------- Panda
@pytest.mark.slow
def test_panda_move_dense_limits_and_no_ringing(panda):
    dyn = models.derive(panda)
    pr = ocp.Problem(dyn, T=2.0, q0=PANDA_Q0, qT=PANDA_Q0 + 0.8)
    sol = ocp.solve(pr)
    assert sol.verdict.ok, str(sol.verdict)
    dense_checks("panda", sol)
    # no ringing: the 1 kHz velocities are those of a 4x finer mesh (the same optimum:
    # warm-started from this one) within 2 % of each velocity limit
    finer = ocp.solve(
        pr,
        sol.method.split(np.full(sol.method.N, 4)),
        initial_guess=sol.trajectory,
        limit_points=sol.limit_points,
        max_refinements=0,
        options={"mu_init": 1e-4},  # start near the guess: stay at its optimum
    )
    assert finer.success
    a, b = sol.trajectory.resample(1000.0), finer.trajectory.resample(1000.0)
    gap = np.max(np.abs(a.qd - b.qd), axis=0) / panda.limits.velocity
    assert gap.max() <= 0.02, gap
    # the end torques come from the dynamics (a collocation point at each end)
    ends = dyn.inverse_dynamics(a.q[[0, -1]], a.qd[[0, -1]], a.qdd[[0, -1]])
    assert np.abs(ends - a.tau[[0, -1]]).max() <= 1e-6 * panda.limits.effort.max()


# ---------------------------------------------------------------------------- verdict
def test_radau_torque_at_t0_comes_from_the_dynamics(dyn_2r):
    """Radau has no collocation point at t = 0; refined, the polynomial there agrees with
    the dynamics to the tolerance."""
    sol = ocp.solve(lecture_swing(dyn_2r), ocp.Radau(8, 3))
    assert sol.verdict.ok
    tr = sol.trajectory
    tau0 = dyn_2r.inverse_dynamics(tr.q[0], tr.qd[0], tr.qdd[0])
    scale = np.abs(tr.tau).max(axis=0)
    assert np.all(np.abs(tau0 - tr.tau[0]) <= 1e-3 * scale)


def test_free_T_at_its_bound_is_a_failed_check_naming_the_missing_limit(dyn_2r):
    pr = ocp.Problem(dyn_2r, T=(0.5, 5.0), q0=[-PI / 2, 0.0], qT=[0.0, 0.0], objective="time")
    sol = ocp.solve(pr, max_refinements=0)
    assert sol.success and not sol.verdict.ok
    check = sol.verdict["T at bound"]
    assert not check.passed and check.value == pytest.approx(0.5) and check.limit == 0.5
    assert "lower bound" in check.message and "no effort" in check.message
    limited = pr.replace(limits={"effort": 30.0})
    ok = ocp.solve(limited)
    assert ok.verdict["T at bound"].passed and 0.5 < ok.trajectory.duration < 5.0


def test_verdict_values_and_dict():
    from ocp.verdict import Check, Verdict

    v = Verdict((Check("converged", True), Check("limits", False, 0.02, 0.0, "q̇ 2.2 > 2.175")))
    assert not v and v.status == "limits" and v.message == "q̇ 2.2 > 2.175"
    d = v.as_dict()
    assert d["ok"] is False and d["checks"][0]["value"] is None and d["checks"][1]["value"] == 0.02
    assert "FAIL limits" in str(v) and "limits" in v and "residual" not in v
    with pytest.raises(KeyError, match="the checks are"):
        v["residual"]


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"tolerance": 0.0}, "solve: tolerance"),
        ({"tolerance": "1e-3"}, "solve: tolerance"),
        ({"max_refinements": -1}, "solve: max_refinements"),
        ({"max_refinements": 1.5}, "solve: max_refinements"),
        ({"rate": -5.0}, "solve: rate"),
        ({"limit_points": [0.5]}, "solve: limit_points"),
        ({"limit_points": [(1.5, 0)]}, "solve: limit_points"),
        ({"limit_points": [(0.5, 99)]}, "solve: limit_points"),
    ],
)
def test_refinement_inputs_are_checked(dyn_2r, kw, field):
    with pytest.raises(ValueError) as e:
        ocp.solve(lecture_swing(dyn_2r), **kw)
    assert e.value.field == field


def test_non_uniform_mesh_is_a_method_value():
    m = ocp.HermiteSimpson(mesh=[1, 1, 2])
    assert m.N == 3 and not m.uniform
    np.testing.assert_allclose(m.mesh, [0.25, 0.25, 0.5])
    np.testing.assert_allclose(m.nodes, [0, 0.25, 0.5, 1.0])
    assert ocp.HermiteSimpson(mesh=[1, 1]) == ocp.HermiteSimpson(2)  # uniform is uniform
    assert m.split([1, 2, 1]).N == 4 and m.key() != ocp.HermiteSimpson(3).key()
    with pytest.raises(ValueError, match="positive finite"):
        ocp.Radau(mesh=[1, -1])
    with pytest.raises(ValueError, match="N = 4 but the mesh has 3"):
        ocp.Trapezoidal(4, mesh=[1, 1, 1])


def test_non_uniform_mesh_solution_matches_the_uniform_optimum(dyn_2r):
    """The same optimum on a graded mesh and a uniform one (the transcription is exact in
    h_k: the cost converges to the same value)."""
    pr = lecture_swing(dyn_2r)
    fine = ocp.solve(pr, ocp.HermiteSimpson(120), max_refinements=0)
    graded = ocp.solve(pr, ocp.HermiteSimpson(mesh=np.linspace(1.0, 3.0, 60)), max_refinements=0)
    assert graded.success and graded.cost == pytest.approx(fine.cost, rel=1e-4)
    t = graded.trajectory.t
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(pr.T)


def test_a_solve_that_did_not_converge_reads_not_converged():
    from ocp.verdict import Check, Verdict

    v = Verdict((Check("converged", False, message="IPOPT: Maximum_Iterations_Exceeded"),))
    assert v.status == "not converged" and v["converged"].passed is False
    both = Verdict((Check("converged", False), Check("limits", False)))
    assert both.status == "not converged, limits"
