"""ocp.simulate and the controllers, against physical laws and closed forms.

Oracles: energy conservation / dissipation, the pendulum period (small-angle and elliptic),
the closed-form solution of a double integrator, Runge-Kutta order, the linear error
dynamics of computed torque, and inverse dynamics run forwards (round trip).
"""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

import models
import ocp
from models import JointLimits
from ocp import PD, ComputedTorque, GravityCompensatedPD, SimulationError, Trajectory, simulate


@pytest.fixture(scope="module")
def chain7():
    return models.derive(models.random_chain(7))


@pytest.fixture(scope="module")
def chain3():
    return models.derive(models.random_chain(3, seed=1))


@pytest.fixture(scope="module")
def pendulum():
    return models.derive(models.pendulum(l=0.7))


@pytest.fixture(scope="module")
def slider():
    return models.derive(models.slider(m=2.0))


def _energy_drift(dyn, tr):
    """max |E(t) − E(0)| relative to the largest kinetic energy of the run (a scale that,
    unlike E(0), does not depend on the arbitrary zero of the potential) and to |E(0)|."""
    E = dyn.energy(tr.q, tr.qd)
    dE = np.abs(E - E[0]).max()
    return dE / dyn.kinetic_energy(tr.q, tr.qd).max(), dE / abs(E[0])


# ---------------------------------------------------------------------- 1. energy
@pytest.mark.parametrize(
    "which, q0",
    [
        pytest.param("dyn_2r", [0.3, -0.2], id="two_r-q00"),
        pytest.param("chain7", np.full(7, 0.3), id="chain7-q01"),
    ],
)
def test_passive_energy_is_conserved(request, which, q0):
    dyn = request.getfixturevalue(which)
    t = np.linspace(0.0, 10.0, 10001)
    tr = simulate(dyn, q0, 0.0, t, method="cvodes", rtol=1e-10, atol=1e-12)
    drift_k, drift_e0 = _energy_drift(dyn, tr)
    assert drift_k < 1e-8, (drift_k, drift_e0)
    assert drift_e0 < 3e-8  # CVODES drifts ~100-250 rtol when its steps span many samples
    assert tr.meta["method"] == "cvodes" and tr.meta["rtol"] == 1e-10
    # internal steps capped at the 1 ms output spacing: below 1e-8 on either scale
    # (measured: 2R 7.6e-10 and 4.0e-9 of |E(0)|, chain7 1.6e-9 and 4.4e-9)
    capped = simulate(dyn, q0, 0.0, t, method="cvodes", rtol=1e-10, atol=1e-12, max_step=1e-3)
    drift_k, drift_e0 = _energy_drift(dyn, capped)
    assert drift_k < 1e-8 and drift_e0 < 1e-8, (drift_k, drift_e0)
    assert capped.meta["max_step"] == 1e-3
    # the arm really moved (energy exchanged between K and P)
    assert dyn.kinetic_energy(tr.q, tr.qd).max() > 1.0


def test_energy_high_energy_start_and_rk4(dyn_2r):
    t = np.linspace(0.0, 10.0, 10001)
    tr = simulate(dyn_2r, [1.0, 0.5], 0.0, t, rtol=1e-11, atol=1e-12)  # chaotic, fast
    assert _energy_drift(dyn_2r, tr)[0] < 1e-8
    tr4 = simulate(dyn_2r, [0.3, -0.2], 0.0, t, method="rk4")  # 1 kHz fixed step
    assert _energy_drift(dyn_2r, tr4)[0] < 1e-8


@pytest.mark.parametrize(
    "robot",
    [
        models.planar_2r().with_joint_values(viscous=0.3),
        models.random_chain(7, friction=True),
    ],
    ids=["2r_viscous", "chain7_viscous_coulomb"],
)
def test_friction_dissipates(robot):
    dyn = models.derive(robot)
    t = np.linspace(0.0, 5.0, 5001)
    tr = simulate(dyn, np.full(robot.n_dof, 0.4), 0.0, t, rtol=1e-10, atol=1e-12)
    E = dyn.energy(tr.q, tr.qd)
    assert np.all(np.diff(E) <= 1e-9 * abs(E).max())  # non-increasing at every sample
    assert E[0] - E[-1] > 0.1  # and it really dissipated
    # dE/dt = −q̇ᵀ τ_friction: the energy lost equals the friction work (trapezoid at 1 kHz)
    power = np.sum(tr.qd * dyn.friction(tr.qd), axis=1)
    work = np.concatenate([[0.0], np.cumsum(np.diff(t) * (power[1:] + power[:-1]) / 2)])
    np.testing.assert_allclose(E[0] - E, work, atol=1e-5 * (E[0] - E[-1]))


# ---------------------------------------------------------------------- 2. period and order
def test_small_angle_pendulum_period(pendulum):
    from scipy.special import ellipk

    l, g, th0 = 0.7, 9.81, 1e-3
    t = np.linspace(0.0, 10.0, 10001)
    tr = simulate(pendulum, [th0], [0.0], t, rtol=1e-10, atol=1e-14)
    q = tr.q[:, 0]
    i = np.flatnonzero(np.sign(q[:-1]) != np.sign(q[1:]))
    tz = t[i] + q[i] / (q[i] - q[i + 1]) * (t[i + 1] - t[i])  # zero crossings
    period = 2 * np.mean(np.diff(tz))
    assert len(tz) >= 10
    small = 2 * np.pi * np.sqrt(l / g)
    assert abs(period / small - 1) < 1e-6
    exact = 4 * np.sqrt(l / g) * ellipk(np.sin(th0 / 2) ** 2)  # the nonlinear period
    assert abs(period / exact - 1) < 1e-8


def test_rk4_is_fourth_order(pendulum):
    T = 2.0
    ref = simulate(pendulum, [1.0], [0.0], [0.0, T], rtol=1e-13, atol=1e-13)
    x_ref = np.r_[ref.q[-1], ref.qd[-1]]
    err = []
    for N in (50, 100, 200):
        tr = simulate(pendulum, [1.0], [0.0], np.linspace(0, T, N + 1), method="rk4")
        err.append(np.abs(np.r_[tr.q[-1], tr.qd[-1]] - x_ref).max())
    ratios = np.array(err[:-1]) / np.array(err[1:])
    assert np.all(np.abs(ratios - 16) < 3), ratios
    # max_step subdivides the output grid: same result as the fine grid
    coarse = simulate(pendulum, [1.0], [0.0], np.linspace(0, T, 11), method="rk4", max_step=T / 200)
    assert np.abs(np.r_[coarse.q[-1], coarse.qd[-1]] - x_ref).max() == pytest.approx(
        err[-1], rel=1e-6
    )
    assert coarse.meta["n_steps"] == 200 and coarse.n_samples == 11


@pytest.mark.parametrize("method", ["cvodes", "idas", "rk", "collocation", "rk4"])
def test_methods_agree(pendulum, method):
    t = np.linspace(0.0, 2.0, 201)
    ref = simulate(pendulum, [1.0], [0.0], t, rtol=1e-12, atol=1e-12)
    tr = simulate(pendulum, [1.0], [0.0], t, method=method, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(tr.q, ref.q, atol=1e-6)
    np.testing.assert_allclose(tr.qd, ref.qd, atol=1e-6)
    assert tr.meta["method"] == method


# ---------------------------------------------------------------------- 3. controllers
def _sine_reference(t, n, offset=0.0):
    A = np.linspace(0.5, 0.3, n)
    w = np.linspace(1.0, 1.6, n)
    tt = t[:, None]
    return Trajectory(
        t, offset + A * np.sin(w * tt), A * w * np.cos(w * tt), -A * w**2 * np.sin(w * tt)
    )


@pytest.mark.parametrize("method", ["cvodes", "rk4"])
def test_computed_torque_perfect_model_tracks(chain3, method):
    t = np.linspace(0.0, 5.0, 5001)
    ref = _sine_reference(t, 3)
    tr = simulate(
        chain3,
        ref.q[0],
        ref.qd[0],
        t,
        controller=ComputedTorque(100, 20),
        reference=ref,
        method=method,
        rtol=1e-10,
    )
    assert tr.meta["tracking_error"]["max"] < 1e-6
    np.testing.assert_allclose(tr.extra["tracking_error"], ref.q - tr.q)
    # the applied torque is the inverse dynamics of the reference (e ≈ 0)
    np.testing.assert_allclose(tr.tau, chain3.inverse_dynamics(ref.q, ref.qd, ref.qdd), atol=1e-4)
    assert tr.meta["controller"]["type"] == "ComputedTorque"


def test_computed_torque_error_dynamics(chain3):
    """With a perfect model each joint obeys ë + Kd ė + Kp e = 0: critically damped
    (Kp = ω², Kd = 2ω) from e(0) = e0, ė(0) = 0, e(t) = e0 (1 + ωt) e^{−ωt}."""
    t = np.linspace(0.0, 3.0, 3001)
    ref = _sine_reference(t, 3)
    e0 = np.array([0.05, -0.03, 0.02])
    om = 6.0
    tr = simulate(
        chain3,
        ref.q[0] - e0,
        ref.qd[0],
        t,
        controller=ComputedTorque(om**2, 2 * om),
        reference=ref,
        rtol=1e-10,
        atol=1e-12,
    )
    expect = e0 * ((1 + om * t) * np.exp(-om * t))[:, None]
    np.testing.assert_allclose(tr.extra["tracking_error"], expect, atol=1e-6)


def test_computed_torque_payload_mismatch_is_bounded_and_reported():
    robot = models.random_chain(3, seed=1)
    plant = models.derive(robot, parameters={"payload_mass": 1.0})
    t = np.linspace(0.0, 6.0, 3001)
    ref = _sine_reference(t, 3)
    ctrl = ComputedTorque(100, 20, model=plant, p=[0.8])  # the model believes 0.8 kg: −20 %
    tr = simulate(
        plant, ref.q[0], ref.qd[0], t, controller=ctrl, reference=ref, p={"payload_mass": 1.0}
    )
    rep = tr.meta["tracking_error"]
    e = np.abs(ref.q - tr.q)
    assert rep["max"] == pytest.approx(e.max())
    assert rep["max_per_joint"] == pytest.approx(e.max(axis=0).tolist())
    assert 1e-4 < rep["max"] < 0.05  # visible, but bounded
    half = t.size // 2
    assert e[half:].max() < 2 * e[:half].max()  # not growing
    assert tr.meta["controller"]["p_model"] == [0.8] and tr.meta["p"] == [1.0]
    perfect = simulate(
        plant, ref.q[0], ref.qd[0], t, controller=ComputedTorque(100, 20), reference=ref, p=[1.0]
    )
    assert perfect.meta["tracking_error"]["max"] < 1e-6  # model=None: the plant itself


def test_gravity_compensated_pd_and_pd_steady_state(dyn_2r):
    t = np.linspace(0.0, 8.0, 801)
    goal = np.array([-1.0, 0.5])
    ref = Trajectory(t, np.tile(goal, (t.size, 1)), np.zeros((t.size, 2)))
    g = simulate(
        dyn_2r, [-1.5, 0.0], 0.0, t, controller=GravityCompensatedPD(200, 40), reference=ref
    )
    assert np.abs(g.q[-1] - goal).max() < 1e-4  # exact gravity compensation: no offset
    pd = simulate(dyn_2r, [-1.5, 0.0], 0.0, t, controller=PD([200, 100], 40), reference=ref)
    qf = pd.q[-1]
    # plain PD settles where Kp (q_r − q) = g(q): a steady-state offset
    np.testing.assert_allclose(np.array([200, 100]) * (goal - qf), dyn_2r.gravity(qf), atol=1e-3)
    assert np.abs(goal - qf).max() > 0.01


def test_controller_evaluate_matches_formulas(chain3):
    rng = np.random.default_rng(0)
    q, qd, qr, qdr, qddr = (rng.normal(size=(5, 3)) for _ in range(5))
    Kp, Kd = np.array([10.0, 20.0, 30.0]), 3.0
    np.testing.assert_allclose(
        PD(Kp, Kd).evaluate(chain3, q, qd, qr, qdr), Kp * (qr - q) + Kd * (qdr - qd)
    )
    np.testing.assert_allclose(
        GravityCompensatedPD(Kp, Kd).evaluate(chain3, q, qd, qr, qdr),
        Kp * (qr - q) + Kd * (qdr - qd) + chain3.gravity(q),
    )
    v = qddr + Kd * (qdr - qd) + Kp * (qr - q)
    ct = ComputedTorque(Kp, Kd).evaluate(chain3, q, qd, qr, qdr, qddr)
    np.testing.assert_allclose(
        ct, np.einsum("kij,kj->ki", chain3.mass_matrix(q), v) + chain3.bias(q, qd)
    )
    assert ComputedTorque(Kp, Kd).evaluate(chain3, q[0], qd[0], qr[0], qdr[0], qddr[0]).shape == (
        3,
    )


# ---------------------------------------------------------------------- 4. round trip
def test_round_trip_inverse_dynamics_table(dyn_2r):
    """τ = ID(q, q̇, q̈) of a smooth motion, sampled at 2 kHz and held linearly, applied open
    loop, reproduces the motion (the hold's O(h²) error is the limit: 1.4e-7 rad here)."""
    t = np.linspace(0.0, 2.0, 4001)
    A, w = np.array([0.6, 0.4]), np.array([1.5, 2.1])
    tt = t[:, None]
    q, qd, qdd = -np.pi / 2 + A * np.sin(w * tt), A * w * np.cos(w * tt), -A * w**2 * np.sin(w * tt)
    torque = Trajectory(t, tau=dyn_2r.inverse_dynamics(q, qd, qdd))
    for method in ("cvodes", "rk4"):
        tr = simulate(dyn_2r, q[0], qd[0], t, torque=torque, method=method, rtol=1e-10, atol=1e-12)
        assert np.abs(tr.q - q).max() < 1e-6, method
        assert tr.meta["torque"] == "trajectory" and tr.meta["hold"] == "linear"
        np.testing.assert_allclose(tr.tau, torque.tau, atol=1e-12)  # the applied torque


def test_round_trip_symbolic_torque(chain3):
    """The same with τ(t) given as a CasADi-compatible callable: integrated symbolically."""
    A, w = np.array([0.5, 0.3, 0.4]), np.array([1.0, 1.3, 0.7])

    def motion(t, lib):
        s, c = lib.sin(w * t), lib.cos(w * t)
        return A * s, A * w * c, -A * w**2 * s

    def tau(t, q, qd):
        if isinstance(t, cs.SX):
            qs = [
                cs.vertcat(*[a * f(wi * t) for a, wi in zip(coef, w)])
                for coef, f in ((A, cs.sin), (A * w, cs.cos), (-A * w**2, cs.sin))
            ]
            return chain3.call("inverse_dynamics", *qs)
        return chain3.inverse_dynamics(*motion(t, np))

    t = np.linspace(0.0, 2.0, 2001)
    q, qd, _ = motion(t[:, None], np)
    for method in ("cvodes", "rk4"):
        tr = simulate(
            chain3,
            q[0],
            qd[0],
            t,
            torque=tau,
            method=method,
            rtol=1e-10,
            atol=1e-12,
            reference=Trajectory(t, q, qd),
        )
        assert tr.meta["torque"] == "symbolic"
        assert tr.meta["tracking_error"]["max"] < 1e-6, method


# ---------------------------------------------------------------------- closed forms (slider)
def _slider_exact(knots, values, t, m, hold):
    """x(t) of m ẍ = τ(t) from rest, τ piecewise linear (or constant) through knots."""
    x = np.zeros_like(t)
    for k, tk in enumerate(t):
        X = V = 0.0
        for j in range(len(knots) - 1):
            a, b = knots[j], min(knots[j + 1], tk)
            if b <= a:
                break
            h = b - a
            f0 = values[j]
            slope = (
                0.0 if hold == "zoh" else (values[j + 1] - values[j]) / (knots[j + 1] - knots[j])
            )
            X += V * h + f0 * h**2 / 2 / m + slope * h**3 / 6 / m
            V += f0 * h / m + slope * h**2 / 2 / m
        x[k] = X
    return x


@pytest.mark.parametrize("hold", ["linear", "zoh"])
@pytest.mark.parametrize("method", ["rk4", "cvodes"])
def test_torque_table_hold_is_exact(slider, hold, method):
    knots = np.array([0.0, 0.35, 0.75, 1.0])  # not on the output grid: inserted
    values = np.array([1.0, -2.0, 0.5, 3.0])
    torque = Trajectory(knots, tau=values[:, None])
    t = np.linspace(0.0, 1.0, 11)
    tr = simulate(
        slider, [0.0], [0.0], t, torque=torque, hold=hold, method=method, rtol=1e-12, atol=1e-14
    )
    exact = _slider_exact(knots, values, t, 2.0, hold)
    np.testing.assert_allclose(tr.q[:, 0], exact, atol=1e-12 if method == "rk4" else 1e-9)
    assert tr.meta["n_steps"] == 12  # 10 output intervals + 2 inserted knots
    held = torque.replace(interpolation=hold).sample(t).tau
    np.testing.assert_allclose(tr.tau, held)
    np.testing.assert_allclose(tr.qdd, held / 2.0)


def test_constant_and_python_callable_torque(slider):
    t = np.linspace(0.0, 1.0, 11)
    c = simulate(slider, [0.0], [1.0], t, torque=[4.0])
    np.testing.assert_allclose(c.q[:, 0], t + t**2, atol=1e-9)
    np.testing.assert_allclose(c.tau, 4.0)
    assert c.meta["torque"] == "constant"

    def bang(t, q, qd):  # a Python `if` on the time: not CasADi-compatible
        return np.array([1.0 if t < 0.5 else -1.0])

    for method in ("rk4", "cvodes"):
        b = simulate(slider, [0.0], [0.0], t, torque=bang, method=method, rtol=1e-12, atol=1e-14)
        assert b.meta["torque"] == "callable"
        exact = _slider_exact(np.array([0, 0.5, 1.0]), np.array([1.0, -1.0, -1.0]), t, 2.0, "zoh")
        np.testing.assert_allclose(b.q[:, 0], exact, atol=1e-10)  # held over each step
        np.testing.assert_allclose(b.tau[:, 0], np.where(t < 0.5, 1.0, -1.0))


def test_symbolic_damping_callable(slider):
    t = np.linspace(0.0, 2.0, 201)
    tr = simulate(
        slider, [0.0], [1.0], t, torque=lambda t, q, qd: -3.0 * qd, rtol=1e-12, atol=1e-14
    )
    assert tr.meta["torque"] == "symbolic"
    np.testing.assert_allclose(tr.q[:, 0], 2.0 / 3.0 * (1 - np.exp(-1.5 * t)), atol=1e-9)
    np.testing.assert_allclose(tr.tau[:, 0], -3.0 * tr.qd[:, 0])


# ---------------------------------------------------------------------- 5. divergence
def test_divergence_names_the_time():
    light = models.derive(models.planar_2r(m1=0.01, m2=0.01))
    t = np.linspace(0.0, 10.0, 101)
    with pytest.raises(SimulationError, match=r"non-finite at t = 0\.2 s") as info:
        simulate(light, [0, 0], [0, 0], t, torque=[1e6, 0.0], method="rk4")
    err = info.value
    assert isinstance(err, ValueError) and err.t == pytest.approx(0.2)
    assert err.last_state.t == pytest.approx(0.1)
    assert np.all(np.isfinite(err.last_state.q)) and np.all(np.isfinite(err.last_state.qd))
    with pytest.raises(
        SimulationError, match=r"integrator 'cvodes' failed .* at t = 0\.1 s"
    ) as info:
        simulate(light, [0, 0], [0, 0], t, torque=[1e6, 0.0], method="cvodes")
    assert info.value.last_state.t == 0.0


def test_divergence_of_a_callable_torque_run():
    light = models.derive(models.planar_2r(m1=0.01, m2=0.01))
    with pytest.raises(SimulationError, match="non-finite"):
        simulate(
            light,
            [0, 0],
            [0, 0],
            np.linspace(0, 10, 101),
            torque=lambda t, q, qd: np.array([1e6 if t >= 0 else 0.0, 0.0]),
            method="rk4",
        )


# ---------------------------------------------------------------------- reports
def test_limit_violations_are_reported(pendulum):
    robot = models.pendulum(l=0.7).replace_joint("pivot", limits=JointLimits(-0.2, 0.3, 1.0, 1.5))
    dyn = models.derive(robot)
    t = np.linspace(0.0, 2.0, 201)
    tr = simulate(dyn, [0.0], [0.0], t, torque=[2.0])
    v = {e["kind"]: e for e in tr.meta["limit_violations"]}
    assert set(v) == {"position_upper", "velocity", "effort"}
    q = tr.q[:, 0]
    up = v["position_upper"]
    assert up["joint"] == "pivot" and up["limit"] == 0.3
    assert up["t_first"] == t[np.flatnonzero(q > 0.3)[0]]
    assert up["worst"] == pytest.approx(q.max()) and up["excess"] == pytest.approx(q.max() - 0.3)
    assert up["n_samples"] == int(np.sum(q > 0.3 + 1e-9))
    assert v["effort"]["worst"] == 2.0 and v["effort"]["excess"] == pytest.approx(0.5)
    assert v["velocity"]["excess"] == pytest.approx(np.abs(tr.qd).max() - 1.0)
    quiet = simulate(dyn, [0.0], [0.0], t, torque=[0.1])
    assert quiet.meta["limit_violations"] == []


def test_passive_joint_torque_is_dropped():
    dyn = models.derive(models.cart_pole())
    t = np.linspace(0.0, 1.0, 101)
    tr = simulate(dyn, [0.0, 0.1], [0.0, 0.0], t, torque=[1.0, 5.0])
    assert np.all(tr.tau[:, 1] == 0.0) and np.all(tr.tau[:, 0] == 1.0)
    assert tr.meta["passive_torque_dropped"] == 5.0
    ref = simulate(dyn, [0.0, 0.1], [0.0, 0.0], t, torque=[1.0, 0.0])
    np.testing.assert_allclose(tr.q, ref.q)


def test_result_is_a_complete_trajectory(tmp_path, dyn_2r):
    t = np.linspace(0.0, 1.0, 101)
    tr = simulate(dyn_2r, [0.1, 0.2], [0.0, 0.0], t, reference=_sine_reference(t, 2))
    assert tr.joint_names == ["joint1", "joint2"] and tr.interpolation == "hermite"
    np.testing.assert_allclose(tr.qdd, dyn_2r.forward_dynamics(tr.q, tr.qd, tr.tau))
    assert np.all(tr.tau == 0.0) and tr.meta["torque"] == "none"
    for key in ("source", "model", "method", "rtol", "atol", "limit_violations", "tracking_error"):
        assert key in tr.meta
    assert tr.meta["source"] == "simulate" and tr.meta["model"] == "planar_2r"
    back = Trajectory.load(tr.save(tmp_path / "sim.npz"))  # meta is JSON-serialisable
    assert back.meta["tracking_error"] == tr.meta["tracking_error"]
    np.testing.assert_array_equal(back.extra["tracking_error"], tr.extra["tracking_error"])
    assert "simulate" in ocp.__all__ and ocp.simulate is simulate


# ---------------------------------------------------------------------- bad inputs
@pytest.fixture(scope="module")
def ref2():
    return _sine_reference(np.linspace(0.0, 1.0, 11), 2)


T = np.linspace(0.0, 1.0, 11)


@pytest.mark.parametrize(
    "args, kwargs, match",
    [
        (("robot", [0, 0], [0, 0], T), {}, "dyn must be a models.Dynamics"),
        ((None, [0, 0, 0], [0, 0], T), {}, r"q0 must have shape \(2,\)"),
        ((None, [0, np.nan], [0, 0], T), {}, "q0 must be finite, got nan at joint 'joint2'"),
        ((None, [0, 0], "fast", T), {}, "qd0 must be numeric"),
        ((None, [0, 0], [0, 0], [0.0, 1.0, 1.0]), {}, "strictly increasing"),
        ((None, [0, 0], [0, 0], [0.0]), {}, "at least 2"),
        ((None, [0, 0], [0, 0], np.zeros((3, 2))), {}, "1-D"),
        ((None, [0, 0], [0, 0], [0.0, np.inf]), {}, "NaN or inf"),
        ((None, [0, 0], [0, 0], ["a", "b"]), {}, "t must be a numeric"),
        ((None, [0, 0], [0, 0], T), {"method": "euler"}, "unknown method 'euler'"),
        ((None, [0, 0], [0, 0], T), {"rtol": 0.0}, "rtol must be > 0"),
        ((None, [0, 0], [0, 0], T), {"atol": np.nan}, "atol must be finite"),
        ((None, [0, 0], [0, 0], T), {"hold": "cubic"}, "hold must be one of"),
        ((None, [0, 0], [0, 0], T), {"max_step": -1.0}, "max_step must be > 0"),
        ((None, [0, 0], [0, 0], T), {"p": [1.0]}, "has no parameters"),
        ((None, [0, 0], [0, 0], T), {"options": "fast"}, "options must be a dict"),
        ((None, [0, 0], [0, 0], T), {"torque": [1, 2, 3]}, r"torque must have shape \(2,\)"),
        ((None, [0, 0], [0, 0], T), {"torque": [1, np.nan]}, "torque must be finite"),
        ((None, [0, 0], [0, 0], T), {"torque": Trajectory(T, q=np.zeros((11, 2)))}, "has no tau"),
        ((None, [0, 0], [0, 0], T), {"torque": Trajectory(T, tau=np.zeros((11, 3)))}, "3 joints"),
        (
            (None, [0, 0], [0, 0], T),
            {"torque": Trajectory(T[:5], tau=np.zeros((5, 2)))},
            r"torque covers \[0, 0.4\] s",
        ),
        (
            (None, [0, 0], [0, 0], T),
            {"torque": [1, 1], "controller": PD(1, 1)},
            "torque or controller, not both",
        ),
        ((None, [0, 0], [0, 0], T), {"controller": PD(1, 1)}, "needs a reference"),
        (
            (None, [0, 0], [0, 0], T),
            {"controller": "pd", "reference": "REF"},
            "must be an ocp controller",
        ),
        (
            (None, [0, 0], [0, 0], T),
            {"controller": PD(1, 1), "reference": np.zeros((11, 2))},
            "reference must be an ocp.Trajectory",
        ),
        (
            (None, [0, 0], [0, 0], T),
            {
                "controller": ComputedTorque(1, 1),
                "reference": Trajectory(T, np.zeros((11, 2)), np.zeros((11, 2))),
            },
            r"lacks \['qdd'\], needed by ComputedTorque",
        ),
        (
            (None, [0, 0], [0, 0], T),
            {
                "controller": PD(1, 1),
                "reference": Trajectory(T, np.zeros((11, 3)), np.zeros((11, 3))),
            },
            "reference has 3 joints",
        ),
        (
            (None, [0, 0], [0, 0], np.linspace(0, 2, 5)),
            {"controller": PD(1, 1), "reference": "REF"},
            r"reference covers \[0, 1\] s but t spans \[0, 2\] s",
        ),
        (
            (None, [0, 0], [0, 0], T),
            {"controller": PD([1, 2, 3], 1), "reference": "REF"},
            r"Kp must have shape \(2,\)",
        ),
        (
            (None, [0, 0], [0, 0], T),
            {
                "controller": ComputedTorque(1, 1, model=models.derive(models.pendulum())),
                "reference": "REF",
            },
            "has 1 joints, the plant 'planar_2r' has 2",
        ),
        (
            (None, [0, 0], [0, 0], T),
            {"torque": lambda t, q, qd: np.zeros(3)},
            r"must return shape \(2,\)",
        ),
        (
            (None, [0, 0], [0, 0], T),
            {
                "torque": lambda t, q, qd: np.array([np.nan, 0.0]) if t > 0.5 else np.zeros(2),
                "method": "rk4",
            },
            "returned NaN or inf at t = 0.6 s",
        ),
    ],
)
def test_bad_inputs(dyn_2r, ref2, args, kwargs, match):
    args = tuple(dyn_2r if a is None else a for a in args)
    kwargs = {k: (ref2 if isinstance(v, str) and v == "REF" else v) for k, v in kwargs.items()}
    with pytest.raises(ValueError, match=match):
        simulate(*args, **kwargs)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: PD(-1.0, 1.0), "Kp must be >= 0"),
        (lambda: PD(1.0, np.nan), "Kd must be finite"),
        (lambda: PD(np.eye(2), 1.0), "scalar or an"),
        (lambda: PD("stiff", 1.0), "Kp must be a number"),
        (lambda: ComputedTorque(1, 1, model="dyn"), "model must be a models.Dynamics"),
        (lambda: ComputedTorque(1, 1, p=[1.0]), "without a model"),
        (
            lambda: ComputedTorque(1, 1, model=models.derive(models.pendulum()), p=[1.0]),
            "has no parameters",
        ),
        (
            lambda: GravityCompensatedPD(
                1,
                1,
                model=models.derive(models.pendulum(), parameters={"payload_mass": 0.0}),
                p={"mass": 1},
            ),
            "unknown model parameter 'mass'",
        ),
    ],
)
def test_bad_controllers(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_parameters():
    dyn = models.derive(models.pendulum(), parameters={"payload_mass": 0.0})
    with pytest.raises(ValueError, match="unknown model parameter 'mass'"):
        simulate(dyn, [0.1], [0.0], T, p={"mass": 1.0})
    with pytest.raises(ValueError, match="finite"):
        simulate(dyn, [0.1], [0.0], T, p=[np.nan])


def test_compiled_rk4_matches_the_vm(tmp_path, monkeypatch):
    """compiled=True runs the rk4 step and the torque law as generated C (per-user cache)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    dyn = models.derive(models.planar_2r())
    t = np.linspace(0.0, 2.0, 2001)
    ref = _sine_reference(t, 2)
    kw = dict(controller=ComputedTorque(100, 20), reference=ref, method="rk4")
    vm = simulate(dyn, [0.3, -0.2], [0.0, 0.0], t, compiled=False, **kw)
    with_c = simulate(dyn, [0.3, -0.2], [0.0, 0.0], t, compiled=True, **kw)
    assert vm.meta["compiled"] is False
    if with_c.meta["compiled"]:  # False only without a C compiler (one warning)
        assert list((tmp_path / "robot-ocp").glob("*.so"))
    np.testing.assert_allclose(with_c.q, vm.q, atol=1e-12)
    np.testing.assert_allclose(with_c.tau, vm.tau, atol=1e-9)


def test_example_simulate_pendulum(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, str(root / "examples" / "simulate_pendulum.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=root,
        check=True,
    ).stdout
    diff = float(out.split("rel. diff")[1].split()[0])
    assert abs(diff) < 1e-6
    right = float(out.split("right payload (1.0 kg): max tracking error =")[1].split()[0])
    wrong = float(out.split("wrong payload (0.8 kg): max tracking error =")[1].split()[0])
    assert right < 1e-6 < 1e-3 < wrong < 0.1
    back = np.loadtxt(tmp_path / "ct_payload.csv", delimiter=",", skiprows=2)
    assert back.shape == (5001, 1 + 4 * 2 + 2)  # t, q, qd, qdd, tau, tracking_error


def test_rk4_chunks_are_seamless(dyn_2r, monkeypatch):
    """Long rk4 runs go in chunks of mapaccum calls (last one padded with h = 0 steps)."""
    import importlib

    sim_mod = importlib.import_module("ocp.simulation.integrators")
    t = np.linspace(0.0, 2.5, 2501)
    torque = Trajectory(t, tau=np.sin(t)[:, None] * [1.0, 2.0])
    chunked = simulate(dyn_2r, [0.3, -0.2], 0.0, t, method="rk4", torque=torque)
    monkeypatch.setattr(sim_mod, "_CHUNK", 10**6)
    whole = simulate(dyn_2r, [0.3, -0.2], 0.0, t, method="rk4", torque=torque)
    np.testing.assert_array_equal(chunked.q, whole.q)
    np.testing.assert_array_equal(chunked.qd, whole.qd)


def test_max_step_caps_adaptive_steps_on_long_output_intervals(dyn_2r):
    """max_step both refines the grid and caps cvodes/idas steps, so a long output interval
    is no reason to run out of steps, and a callable torque is held per max_step."""
    for method in ("cvodes", "idas"):
        tr = simulate(dyn_2r, [0.3, -0.2], 0.0, [0.0, 1.0], method=method, max_step=1e-4)
        ref = simulate(dyn_2r, [0.3, -0.2], 0.0, np.linspace(0, 1, 1001), method=method)
        np.testing.assert_allclose(tr.q[-1], ref.q[-1], atol=1e-6)
    calls = []

    def feedback(t, q, qd):
        calls.append(t)
        return -np.asarray(qd)

    simulate(dyn_2r, [0.3, -0.2], 0.0, [0.0, 0.5, 1.0], torque=feedback, max_step=1e-2)
    assert len(calls) >= 100  # zero-order held per 10 ms step, not per output interval


# -------------------- bad inputs: an error that names the field, the value and the rule
def test_simulate_singular_model_is_a_simulation_error_with_time():
    import ocp

    dyn = models.derive(models.from_dh([dict(a=1.0)]))  # massless: M = 0
    with pytest.raises(
        ocp.SimulationError, match=r"acceleration became non-finite at t = 0 s"
    ) as e:
        ocp.simulate(dyn, [0.0], [0.0], [0.0, 1.0])
    assert e.value.t == 0.0


def test_controller_evaluate_names_sample_and_joint(dyn_2r):
    import ocp

    qr = np.zeros((3, 2))
    qr[1, 0] = np.nan
    z = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"evaluate: qr contains NaN .*sample 1, joint 'joint1'"):
        ocp.PD(1.0, 1.0).evaluate(dyn_2r, z, z, qr, z)
    with pytest.raises(ValueError, match=r"evaluate: qd has 2 samples, the others 3"):
        ocp.PD(1.0, 1.0).evaluate(dyn_2r, z, z[:2], z, z)


# -------------------- stiff joint friction: the default settings must integrate it
def _stiff_chain():
    """A light planar 3R chain with URDF-like friction (damping 5, friction 1): the smoothed
    Coulomb term (slope 1/ε at rest) on links of 10 g makes the dynamics stiff (~1e5 /s)."""
    r = models.planar_nr(3, masses=(0.01,) * 3, lengths=(0.2,) * 3)
    return models.derive(r.with_joint_values(viscous=5.0, coulomb=1.0))


def test_stiff_friction_chain_integrates_with_default_settings():
    dyn = _stiff_chain()
    t = np.linspace(0.0, 1.0, 101)
    tr = simulate(dyn, [0.5, 0.2, 0.1], 0.0, t)  # Adams/functional: CV_TOO_MUCH_WORK at 0.01 s
    assert np.all(np.isfinite(tr.q))
    stiff = tr.meta["stiffness"]
    assert stiff["stiff"] is True and stiff["spectral_radius"] > stiff["threshold"]
    assert tr.meta["integrator_options"]["linear_multistep_method"] == "bdf"
    assert tr.meta["integrator_options"]["nonlinear_solver_iteration"] == "newton"
    E = dyn.energy(tr.q, tr.qd)  # friction only dissipates: the energy never rises
    assert np.all(np.diff(E) <= 1e-9 * abs(E).max()) and E[-1] < E[0]
    # the same motion from the other implicit integrator (IDAS, BDF with Newton)
    ref = simulate(dyn, [0.5, 0.2, 0.1], 0.0, t, method="idas")
    np.testing.assert_allclose(tr.q, ref.q, atol=1e-5)


def test_stiffness_missed_by_the_estimate_is_retried_with_bdf(monkeypatch):
    import importlib

    sim_mod = importlib.import_module("ocp.simulation.integrators")
    monkeypatch.setattr(sim_mod, "STIFF_RHO", float("inf"))  # the estimate never fires
    tr = simulate(_stiff_chain(), [0.5, 0.2, 0.1], 0.0, np.linspace(0.0, 0.2, 21))
    assert np.all(np.isfinite(tr.q))
    assert "adams/functional failed" in tr.meta["stiffness"]["handled"]
    assert "CV_TOO_MUCH_WORK" in tr.meta["stiffness"]["handled"]
    assert tr.meta["integrator_options"]["linear_multistep_method"] == "bdf"


def test_non_stiff_run_keeps_adams_and_says_so(dyn_2r):
    tr = simulate(dyn_2r, [0.3, -0.2], 0.0, np.linspace(0.0, 1.0, 11))
    assert tr.meta["stiffness"]["stiff"] is False
    assert tr.meta["integrator_options"]["linear_multistep_method"] == "adams"


def test_explicit_options_are_not_overridden():
    dyn = _stiff_chain()
    opts = {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"}
    with pytest.raises(SimulationError, match="CV_TOO_MUCH_WORK"):
        simulate(dyn, [0.5, 0.2, 0.1], 0.0, [0.0, 0.01], options=opts)


def test_xarm7_passive_with_urdf_friction_integrates_one_second():
    """example-robot-data's xarm7 (damping 2-10, friction 1) stopped with CV_TOO_MUCH_WORK at
    t = 0.01 s under the default cvodes settings."""
    from tests import robots

    try:
        path = robots.urdf_path("xarm7")
    except Exception as e:  # example-robot-data not installed (or without xarm7)
        pytest.skip(f"example-robot-data xarm7 unavailable: {e}")
    dyn = models.derive(models.from_urdf(path))
    t = np.linspace(0.0, 1.0, 101)
    tr = simulate(dyn, np.zeros(7), 0.0, t)
    assert np.all(np.isfinite(tr.q)) and tr.meta["stiffness"]["stiff"] is True
    assert tr.meta["wall_time"] < 10.0


def test_output_grid_is_capped_by_the_sample_count_before_any_work(dyn_2r, monkeypatch):
    """Issue 15 item 10: simulate refuses output times t of more than MAX_SAMPLES samples
    (InputError naming t and the count) before setting up or integrating anything."""
    from models.errors import InputError
    from ocp.simulation import integrators
    from ocp.trajectory import MAX_SAMPLES

    def no_setup(*a, **k):
        raise AssertionError("set up before the cap was checked")

    monkeypatch.setattr(integrators, "_setup", no_setup)
    t = np.linspace(0.0, 1.0, MAX_SAMPLES + 1)
    with pytest.raises(InputError) as err:
        simulate(dyn_2r, [0, 0], [0, 0], t)
    assert err.value.field == "simulate: t" and err.value.value == MAX_SAMPLES + 1
    assert f"{MAX_SAMPLES + 1} samples" in str(err.value) and f"{MAX_SAMPLES}" in str(err.value)
    with pytest.raises(AssertionError, match="set up before"):  # at the cap: accepted
        simulate(dyn_2r, [0, 0], [0, 0], t[:MAX_SAMPLES])
