"""Identification: the fit (WLS, standard errors, the physically consistent NLP), the
zero-phase differentiation and the excitation design.

Oracles: the analytic derivatives of a Fourier series, torques from an independently
derived "true" model (inverse_dynamics of a UR5 with a payload parameter and friction, not
the regressor), a NumPy least-squares solution, the closed-form sign of a base parameter
(link2.Izz of the planar arm is ∫(x² + y²) dm > 0 for any realisable link), and the
condition numbers of random Fourier trajectories within the same limits.
"""

from __future__ import annotations

import numpy as np
import pytest

import models
import ocp
from models.errors import InputError
from models.regressor import link_parameters, pseudo_inertia
from ocp.identification.excitation_design import (
    _checked_limits,
    condition_number,
    fourier_trajectory,
    random_excitation,
)
from ocp.identification.filtering import differentiate
from tests import robots

SIGMA = 0.5  # N·m


def _random_fourier(robot, limits, T, rate, seed, harmonics=5):
    bounds = _checked_limits(limits, robot.n_dof)
    q0, C = random_excitation(robot.n_dof, T, bounds, harmonics, np.random.default_rng(seed))
    H = harmonics
    return fourier_trajectory(q0, C[:H].T, C[H:].T, T, rate=rate, joint_names=robot.joint_names)


@pytest.fixture(scope="module")
def ur5_case():
    nominal, _ = robots.ur5(friction=False)
    true = nominal
    for i, j in enumerate(nominal.joint_names):
        true = true.replace_joint(j, viscous=0.5 + 0.1 * i, coulomb=1.0 + 0.3 * i)
    dyn_true = models.derive(true, parameters={"payload_mass": 1.5})  # unknown to the model
    dyn = models.derive(nominal)
    limits = nominal.limits.replace(velocity=1.5, acceleration=5.0)
    rng = np.random.default_rng(7)

    def measured(seed):
        tr = _random_fourier(nominal, limits, 10.0, 500.0, seed)
        tau = dyn_true.inverse_dynamics(tr.q, tr.qd, tr.qdd)
        return tr.replace(tau=tau + rng.normal(0.0, SIGMA, tau.shape))

    return nominal, dyn, measured(1), measured(2)


def _payload_directions(robot):
    """Columns: 1 kg at the tool frame origin (last link), then each friction coefficient."""
    n = robot.n_dof
    D = np.zeros((13 * n, 1 + 2 * n))
    D[10 * (n - 1) : 10 * n, 0] = link_parameters(1.0, robot.tool_xyz, np.zeros((3, 3)))
    for k in range(n):
        D[10 * n + 3 * k, 1 + 2 * k] = 1.0  # viscous
        D[10 * n + 3 * k + 1, 2 + 2 * k] = 1.0  # Coulomb
    return D


def _oracle_wls(Yb, tau, w):
    A = (Yb * w[None, :, None]).reshape(-1, Yb.shape[-1])
    b = (tau * w).reshape(-1)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    r = b - A @ x
    s2 = r @ r / (A.shape[0] - A.shape[1])
    return x, np.sqrt(np.diag(s2 * np.linalg.inv(A.T @ A)))


def test_least_squares_on_the_ur5_with_an_unknown_payload(ur5_case):
    robot, dyn, train, val = ur5_case
    ident = ocp.identify(dyn, train, physically_consistent=False)
    # the NumPy oracle, with the two-step weights redone here
    bp = models.base_parameters(dyn)
    Yb = bp.regressor(dyn.regressor(train.q, train.qd, train.qdd))
    x0, _ = _oracle_wls(Yb, train.tau, np.ones(6))
    w = 1.0 / np.sqrt(np.mean((train.tau - Yb @ x0) ** 2, axis=0))
    x, se = _oracle_wls(Yb, train.tau, w)
    np.testing.assert_allclose(ident.weights, w, rtol=1e-9)
    scale = np.abs(x).max()
    assert np.abs(ident.least_squares - x).max() <= 1e-6 * scale
    np.testing.assert_allclose(ident.standard_errors, se, rtol=1e-6)
    # the fit explains the data to the noise, on a fresh trajectory too
    np.testing.assert_array_less(ident.residual_rms, 1.05 * SIGMA)
    rms = np.sqrt(np.mean((ident.predict(val.q, val.qd, val.qdd) - val.tau) ** 2, axis=0))
    np.testing.assert_array_less(rms, 1.2 * SIGMA)
    # the payload mass implied by the base parameters (with the friction changes)
    a, err = ident.change_along(_payload_directions(robot))
    assert abs(a[0] - 1.5) <= 0.05 * 1.5 and err[0] < 0.01
    np.testing.assert_allclose(a[1::2], 0.5 + 0.1 * np.arange(6), atol=0.05)  # viscous
    np.testing.assert_allclose(a[2::2], 1.0 + 0.3 * np.arange(6), atol=0.05)  # Coulomb
    assert ident.condition_number > 1 and ident.n_samples == train.n_samples


def test_consistent_fit_on_the_ur5_is_realisable_and_as_good(ur5_case):
    robot, dyn, train, val = ur5_case
    ident = ocp.identify(dyn, [train])
    assert ident.physically_consistent and ident.realisable
    rms = np.sqrt(np.mean((ident.predict(val.q, val.qd, val.qdd) - val.tau) ** 2, axis=0))
    np.testing.assert_array_less(rms, 1.2 * SIGMA)
    a, _ = ident.change_along(_payload_directions(robot))
    assert abs(a[0] - 1.5) <= 0.05 * 1.5
    # .robot is a model like any other: derive it and compare with the fit's prediction
    dyn_id = models.derive(ident.robot)
    tau = dyn_id.inverse_dynamics(val.q[::50], val.qd[::50], val.qdd[::50])
    pred = ident.predict(val.q[::50], val.qd[::50], val.qdd[::50])
    np.testing.assert_allclose(tau, pred, rtol=0, atol=1e-8)


def _planar_case(seed):
    """A 2R arm whose second link is nearly centred on its joint (link2.Izz = 3.5e-3 kg·m²),
    moved little and measured with σ = 0.5 N·m noise: plain least squares can go negative."""
    robot = models.planar_2r()
    robot = robot.replace_link("link1", com=[0.5, 0.0, 0.0], inertia=np.diag([1e-3, 0.08, 0.08]))
    robot = robot.replace_link("link2", com=[0.05, 0.0, 0.0], inertia=np.diag([1e-3] * 3))
    dyn = models.derive(robot)
    limits = robot.limits.replace(velocity=1.0, acceleration=2.0)
    tr = _random_fourier(robot, limits, 2.0, 100.0, seed, harmonics=2)
    rng = np.random.default_rng(seed)
    tau = dyn.inverse_dynamics(tr.q, tr.qd, tr.qdd) + rng.normal(0.0, SIGMA, tr.q.shape)
    return dyn, tr.replace(tau=tau)


def test_consistent_fit_repairs_a_non_physical_least_squares_fit():
    dyn, data = _planar_case(seed=4)
    bp = models.base_parameters(dyn)
    k = bp.names.index("link2.Izz")
    plain = ocp.identify(dyn, data, physically_consistent=False)
    # link2.Izz = ∫(x² + y²) dm about joint 2: negative means no realisable link fits
    assert plain.least_squares[k] < 0
    assert not plain.realisable
    with pytest.raises(InputError):
        plain.robot  # noqa: B018 - the property raises
    fit = ocp.identify(dyn, data, physically_consistent=True)
    assert fit.realisable and fit.values[k] > 0
    for i in range(dyn.n_dof):
        p = fit.parameters[10 * i : 10 * i + 10]
        assert p[0] > 0 and np.linalg.eigvalsh(pseudo_inertia(p)).min() > 0
    models.derive(fit.robot)  # a physical Robot
    # the constrained fit costs little: the residuals barely grow
    assert np.all(fit.residual_rms <= plain.residual_rms * 1.05)


def test_zero_phase_differentiation_of_a_fourier_series():
    robot = models.planar_2r()
    limits = robot.limits.replace(velocity=1.0, acceleration=2.0)
    tr = _random_fourier(robot, limits, 10.0, 1000.0, seed=4)
    tau = np.sin(tr.t)[:, None] * np.ones(2)
    t, q, qd, qdd, tau_f = differentiate(tr.t, tr.q, also=tau)
    h = (tr.n_samples - t.size) // 2
    assert h == 25 and np.allclose(t, tr.t[h:-h])
    np.testing.assert_allclose(q, tr.q[h:-h], rtol=0, atol=1e-8)
    np.testing.assert_allclose(qd, tr.qd[h:-h], rtol=0, atol=1e-6 * np.abs(tr.qd).max())
    np.testing.assert_allclose(qdd, tr.qdd[h:-h], rtol=0, atol=1e-5 * np.abs(tr.qdd).max())
    np.testing.assert_allclose(tau_f, tau[h:-h], rtol=0, atol=1e-7)  # zero phase: no delay


def test_identify_differentiates_q_when_qd_is_missing(ur5_case):
    robot, dyn, train, _ = ur5_case
    full = ocp.identify(dyn, train, physically_consistent=False)
    filtered = ocp.identify(dyn, train.replace(qd=None, qdd=None), physically_consistent=False)
    assert filtered.n_samples == train.n_samples - 2 * 12  # 0.05 s at 500 Hz: 25 samples
    a, _ = filtered.change_along(_payload_directions(robot))
    assert abs(a[0] - 1.5) <= 0.05 * 1.5
    # τ is smoothed by the same kernel, so the residual is below the raw noise
    np.testing.assert_array_less(filtered.residual_rms, full.residual_rms)


@pytest.mark.slow  # about 25 s here: two NLP solves on the UR5
def test_excitation_beats_random_fourier_trajectories():
    """Acceptance 5 (figure in the README): limits at 1 kHz, q̇ = 0 at both ends, and a
    condition number ≥ 3x below the median of random ones within the same limits."""
    robot, _ = robots.ur5(friction=False)
    dyn = models.derive(robot)
    bp = models.base_parameters(dyn)
    limits = robot.limits.replace(velocity=3.14, acceleration=4.0)
    traj = ocp.excitation(dyn, T=10.0, limits=limits, harmonics=5, base=bp)
    assert traj.t[-1] == pytest.approx(10.0) and np.allclose(np.diff(traj.t), 1e-3)
    assert np.abs(traj.qd[[0, -1]]).max() < 1e-12
    assert np.all(traj.q >= limits.q_lower) and np.all(traj.q <= limits.q_upper)
    assert np.all(np.abs(traj.qd) <= limits.velocity)
    assert np.all(np.abs(traj.qdd) <= limits.acceleration)
    kappa = condition_number(dyn, traj, bp)
    assert kappa == pytest.approx(traj.meta["condition_number"])
    random = [
        condition_number(dyn, _random_fourier(robot, limits, 10.0, 100.0, seed), bp, samples=500)
        for seed in range(100, 115)
    ]
    assert kappa * 3 <= np.median(random)


def test_input_errors(ur5_case):
    robot, dyn, train, _ = ur5_case
    with pytest.raises(InputError, match="data"):
        ocp.identify(dyn, [])
    with pytest.raises(InputError, match="tau"):
        ocp.identify(dyn, train.replace(tau=None))
    with pytest.raises(InputError, match="weights"):
        ocp.identify(dyn, train, weights=[1.0, 2.0])
    with pytest.raises(InputError, match="dyn"):
        ocp.identify(robot, train)
    with pytest.raises(InputError, match="acceleration"):
        ocp.excitation(dyn, T=5.0, limits=robot.limits)  # the URDF has no acceleration bound
    with pytest.raises(InputError, match="T"):
        ocp.excitation(dyn, T=-1.0, limits=robot.limits.replace(acceleration=5.0))
    with pytest.raises(InputError, match="uniform"):
        differentiate(np.array([0.0, 0.1, 0.3, 0.4]), np.zeros((4, 1)), window=0.2, order=2)


def test_spec_task_identify_writes_the_identification(tmp_path):
    """[task.identify] through ocp.run_experiment: the report and the identified Robot."""
    import json

    from ocp.experiments.runner import run_experiment

    robot = models.planar_2r().replace_link("link2", com=[0.5, 0.0, 0.0])
    dyn = models.derive(robot)
    limits = robot.limits.replace(velocity=2.0, acceleration=5.0)
    paths = []
    for seed in (1, 2):
        tr = _random_fourier(robot, limits, 5.0, 200.0, seed)
        tau = dyn.inverse_dynamics(tr.q, tr.qd, tr.qdd)
        tau = tau + np.random.default_rng(seed).normal(0.0, 0.05, tau.shape)
        paths.append(str(tr.replace(qd=None, qdd=None, tau=tau).save(tmp_path / f"m{seed}.npz")))
    spec = {
        "name": "ident",
        "model": {"builtin": "planar_2r"},
        "task": {"kind": "identify", "identify": {"data": paths[:1], "validation": paths[1:]}},
        "outputs": {"plots": [], "formats": ["npz"]},
    }
    res = run_experiment(spec, tmp_path / "out", workers=1, progress=False)
    assert res.n_ok == 1 and res.n_failed == 0
    (case,) = [p for p in (tmp_path / "out" / "cases").iterdir() if not p.name.startswith(".")]
    report = json.loads((case / "identification.json").read_text())
    assert report["realisable"] and len(report["names"]) == 11
    assert max(report["validation_rms"]) < 0.06  # the noise is 0.05 N·m
    assert (case / "robot.json").is_file()


def test_ocp_identify_command(tmp_path, capsys, monkeypatch):
    from ocp.experiments.cli import main

    monkeypatch.chdir(tmp_path)
    robot = models.planar_2r()
    dyn = models.derive(robot)
    tr = _random_fourier(robot, robot.limits.replace(velocity=2.0, acceleration=5.0), 5.0, 200.0, 1)
    tr.replace(tau=dyn.inverse_dynamics(tr.q, tr.qd, tr.qdd)).save(tmp_path / "m.npz")
    code = main(["identify", "planar_2r", "--data", "m.npz", "--no-consistent", "--out", "o"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "11 base parameters" in out
    case = tmp_path / "o"  # a one-off command writes into its folder (no case store)
    assert (case / "identification.json").is_file()


def test_data_that_do_not_excite_the_robot_is_an_input_error():
    """A newcomer's trial: a robot at rest gave numpy's LinAlgError from inside the fit."""
    dyn = models.derive(models.planar_2r())
    N = 500
    t = np.linspace(0.0, 1.0, N)
    still = ocp.Trajectory(
        t, np.zeros((N, 2)), tau=np.ones((N, 2)), joint_names=["joint1", "joint2"]
    )
    with pytest.raises(models.InputError, match="do not excite") as e:
        ocp.identify(dyn, still)
    assert e.value.field == "identify: data"


def test_identification_has_a_verdict_like_a_solution():
    robot = models.planar_2r()
    dyn = models.derive(robot)
    tr = _random_fourier(robot, robot.limits.replace(velocity=2.0, acceleration=5.0), 5.0, 200.0, 1)
    noise = np.random.default_rng(0).normal(0.0, 0.1, tr.q.shape)
    tr = tr.replace(tau=dyn.inverse_dynamics(tr.q, tr.qd, tr.qdd) + noise)
    plain = ocp.identify(dyn, tr, physically_consistent=False)
    assert plain.verdict.ok and plain.verdict.checks == ()
    fit = ocp.identify(dyn, tr)
    names = [c.name for c in fit.verdict.checks]
    assert names == ["realisable", "converged"] and fit.verdict["realisable"].passed
    converged = fit.solver["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert fit.verdict["converged"].passed is converged
    assert fit.verdict.ok is converged  # realisable: the verdict is IPOPT's word
