"""Bad inputs found in review: each one must raise a ValueError (or FileNotFoundError) that
names the field, the value and the rule, never a bare CasADi/numpy error or a silent NaN."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import models
from models.validation import joint_batch, positive

UR5 = Path(__file__).resolve().parents[1] / "examples" / "robots" / "ur5_robot.urdf"


@pytest.fixture(scope="module")
def arm():
    return models.derive(models.planar_2r())


@pytest.fixture(scope="module")
def arm_p():
    return models.derive(models.planar_2r(), parameters={"payload_mass": 0.5})


# ---------------------------------------------------------------------- models.validation
@pytest.mark.parametrize("value", ["2", True, b"1"])
def test_positive_rejects_strings_and_booleans(value):
    with pytest.raises(ValueError, match=r"T must be a number, got"):
        positive("T", value)


def test_joint_batch_names_sample_and_joint():
    a = np.zeros((4, 2))
    a[2, 1] = np.inf
    with pytest.raises(ValueError, match=r"w contains NaN or inf \(inf at sample 2, joint 'b'\)"):
        joint_batch("w", a, 2, names=["a", "b"])


# ---------------------------------------------------------------------- Dynamics numpy front
def test_nan_input_names_sample_and_joint(arm):
    q = np.zeros((5, 2))
    q[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"inverse_dynamics: q .*NaN.*sample 3, joint 'joint2'"):
        arm.inverse_dynamics(q, q * 0, q * 0)


def test_batched_p_is_checked(arm_p):
    q = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"p must have shape \(1,\) or \(N, 1\).*got \(3, 2\)"):
        arm_p.inverse_dynamics(q, q, q, p=np.zeros((3, 2)))
    p = np.array([[0.1], [np.nan], [0.2]])
    with pytest.raises(
        ValueError, match=r"p\['payload_mass'\] must be finite, got nan at sample 1"
    ):
        arm_p.inverse_dynamics(q, q, q, p=p)
    p = np.array([[0.1], [0.3], [-0.2]])
    with pytest.raises(ValueError, match=r"payload_mass'\] must be >= 0 .*got -0.2 at sample 2"):
        arm_p.inverse_dynamics(q, q, q, p=p)


@pytest.mark.parametrize("p", [[-1.0], {"payload_mass": -1.0}])
def test_negative_payload_rejected(arm_p, p):
    with pytest.raises(ValueError, match=r"p\['payload_mass'\] must be >= 0 .*kg.*got -1"):
        arm_p.gravity([0.0, 0.0], p=p)


def test_negative_payload_default_rejected():
    with pytest.raises(ValueError, match=r"derive: parameter 'payload_mass' must be >= 0"):
        models.derive(models.planar_2r(), parameters={"payload_mass": -0.1})


def test_unknown_function_name_is_a_value_error(arm):
    for call in (
        lambda: arm.numeric("tau"),
        lambda: arm.call("tau"),
        lambda: arm.n_instructions("x"),
    ):
        with pytest.raises(ValueError, match=r"unknown dynamics function .*known: \['bias'"):
            call()


def test_singular_mass_matrix_is_an_error_not_inf():
    dyn = models.derive(models.from_dh([dict(a=1.0)]))  # a massless link: M = 0
    with pytest.raises(ValueError, match=r"forward_dynamics of 'dh_robot' is not finite.*singular"):
        dyn.forward_dynamics([0.0], [0.0], [1.0])
    with pytest.raises(ValueError, match=r"not finite at sample 0"):
        dyn.forward_dynamics(np.zeros((3, 1)), np.zeros((3, 1)), np.ones((3, 1)))


# ---------------------------------------------------------------------- models.derive
def test_derive_parameters_must_be_a_dict():
    with pytest.raises(
        ValueError, match=r"derive: parameters must be a dict .*got \['payload_mass'\]"
    ):
        models.derive(models.planar_2r(), parameters=["payload_mass"])


def test_derive_coulomb_smoothing_must_be_a_number():
    with pytest.raises(ValueError, match=r"derive: coulomb_smoothing must be a number, got 'x'"):
        models.derive(models.planar_2r(), coulomb_smoothing="x")


# ---------------------------------------------------------------------- models.from_urdf
def test_from_urdf_locked_must_be_a_dict():
    with pytest.raises(ValueError, match=r"from_urdf: locked must be a dict .*got list"):
        models.from_urdf(UR5, locked=["shoulder_pan_joint"])


def test_from_urdf_empty_string():
    with pytest.raises(ValueError, match=r"from_urdf: path_or_string is empty"):
        models.from_urdf("  ")


# ---------------------------------------------------------------------- ocp.Trajectory
def test_csv_units_are_per_joint_for_extras():
    import ocp

    t = np.linspace(0.0, 1.0, 3)
    z = np.zeros((3, 2))
    traj = ocp.Trajectory(
        t,
        z,
        tau=z,
        joint_names=["x", "theta"],
        joint_units=["m", "rad"],
        extra={"jerk": z, "tau_gravity": z, "power": z},
        meta={"units": {"power": "W"}},
    )
    names, _ = traj.columns()
    for want in (
        "jerk[x] [m/s^3]",
        "jerk[theta] [rad/s^3]",
        "tau_gravity[x] [N]",
        "tau_gravity[theta] [N*m]",
        "power[x] [W]",
        "power[theta] [W]",
    ):
        assert want in names, names


def test_trajectory_nan_names_sample_and_joint():
    import ocp

    q = np.zeros((4, 2))
    q[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"Trajectory: q contains NaN .*sample 2, joint 'b'"):
        ocp.Trajectory(np.arange(4.0), q, joint_names=["a", "b"])


@pytest.mark.parametrize(
    "extra, rule",
    [
        ({"jerk": "abc"}, r"extra 'jerk' must be numeric"),
        ({"jerk": np.full((3, 1), np.inf)}, r"extra 'jerk' contains NaN or inf"),
        ([1, 2, 3], r"extra must be a dict"),
    ],
)
def test_trajectory_extra_checked(extra, rule):
    import ocp

    with pytest.raises(ValueError, match=rule):
        ocp.Trajectory(np.arange(3.0), np.zeros((3, 1)), extra=extra)


def test_trajectory_sample_resample_between_errors():
    import ocp

    traj = ocp.Trajectory(np.arange(3.0), np.zeros((3, 1)))
    with pytest.raises(ValueError, match=r"t_new must be numeric times"):
        traj.sample("now")
    with pytest.raises(ValueError, match=r"rate must be a number, got 'fast'"):
        traj.resample("fast")
    with pytest.raises(ValueError, match=r"between: no samples in \[5, 6\] s"):
        traj.between(5.0, 6.0)


# ---------------------------------------------------------------------- ocp.Problem / solve
@pytest.mark.parametrize(
    "limits, rule",
    [
        ({"q_lower": np.inf}, r"limits\['q_lower'\] is inf at joint 'joint1'.*no joint value"),
        ({"q_upper": -np.inf}, r"limits\['q_upper'\] is -inf at joint 'joint1'"),
    ],
)
def test_problem_rejects_impossible_infinite_limits(arm, limits, rule):
    import ocp

    with pytest.raises(ValueError, match=rule):
        ocp.Problem(arm, T=1.0, q0=None, qT=None, limits=limits)


@pytest.mark.parametrize("T", ["2", True])
def test_problem_horizon_must_be_a_number(arm, T):
    import ocp

    with pytest.raises(ValueError, match=r"Problem: T must be a number"):
        ocp.Problem(arm, T=T, q0=[0, 0], qT=[1, 1])


def test_solve_bad_option_is_a_value_error_and_prefix_accepted():
    import ocp

    problem = ocp.Problem(models.derive(models.slider()), T=1.0, q0=[0.0], qT=[1.0])
    with pytest.raises(ValueError, match=r"ipopt solver rejects options=\{'bogus': 1\}.*bogus"):
        ocp.solve(problem, options={"bogus": 1})
    sol = ocp.solve(problem, options={"ipopt.max_iter": 50})  # CasADi's spelling
    assert sol.success and sol.cost == pytest.approx(12.0, rel=1e-8)


# ---------------------------------------------------------------------- specs and the CLI
def _spec(kind: str, opts: dict, **model) -> dict:
    return {
        "name": "review",
        "model": {"builtin": "planar_2r", **model},
        "task": {"kind": kind, kind: opts},
        "outputs": {"plots": [], "formats": []},
    }


@pytest.mark.parametrize(
    "kind, opts, key",
    [
        ("solve", {"T": 1.0, "q0": [0.0], "qT": [1.0, 1.0]}, "task.solve.q0"),
        ("solve", {"T": 1.0, "q0": [0, 0], "qT": [1, 1], "limits": {"effort": [1.0]}}, "effort"),
        ("simulate", {"q0": [0.0, 0.0], "duration": 1.0, "torque": [1.0, 2.0, 3.0]}, "torque"),
        (
            "feedforward",
            {"q0": [0, 0], "qT": [1, 1], "v_max": [1, 1, 1], "a_max": 1, "j_max": 1},
            "task.feedforward.v_max",
        ),
    ],
)
def test_spec_vectors_must_fit_the_model(kind, opts, key):
    from ocp.experiments import SpecError, validate

    with pytest.raises(SpecError, match=rf"{key}.*expected 2 values, one per joint of planar_2r"):
        validate(_spec(kind, opts))


def test_spec_bad_model_parameter_is_a_spec_error():
    from ocp.experiments import SpecError, validate

    spec = _spec("solve", {"T": 1.0, "q0": [0, 0], "qT": [1, 1]}, params={"m1": -1.0})
    with pytest.raises(SpecError, match=r"model.params.m1: planar_2r: m1 must be > 0, got -1"):
        validate(spec)


def test_cli_shape_mismatch_exits_2(tmp_path, capsys):
    from ocp.experiments.cli import main

    argv = ["solve", "planar_2r", "--q0", "0", "--qT", "1,1", "--T", "1", "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "task.solve.q0: expected 2 values" in capsys.readouterr().err
    ur5 = str(UR5)
    assert main(["show", ur5, "--lock", "shoulder_pan_joint=abc"]) == 2
    assert "--lock shoulder_pan_joint=abc: the value must be a number" in capsys.readouterr().err


def test_cli_show_prints_unlimited_bounds_as_inf(capsys):
    from ocp.experiments.cli import main

    assert main(["show", "cart_pole"]) == 0
    out = capsys.readouterr().out
    assert "None" not in out and "q [-inf, inf] m, |qd| <= inf m/s, |tau| <= inf N;" in out


def test_spec_feedforward_track_runs(tmp_path):
    """task.feedforward.track was validated but ignored; now it is simulated and reported."""
    from ocp.experiments import run_experiment

    opts = {"q0": [0.0, 0.0], "qT": [0.6, 0.3], "v_max": 2.0, "a_max": 4.0, "j_max": 20.0}
    opts["rate"] = 200.0
    res = {}
    for err in (0.0, 0.3):
        spec = _spec("feedforward", {**opts, "track": {"Kp": 100.0, "payload_error": err}})
        spec["model"]["payload_mass"] = 0.5
        r = run_experiment(spec, tmp_path / str(err), workers=1, progress=False)
        assert r.n_ok == 1, r.rows
        res[err] = r.rows[0]["tracking"]
    assert res[0.0]["max"] < 1e-5  # a perfect model tracks its own feedforward reference
    assert res[0.3]["max"] > 100 * res[0.0]["max"] and res[0.3]["payload_error"] == 0.3


def test_spec_track_payload_error_needs_a_payload():
    from ocp.experiments import SpecError, validate

    opts = {"q0": [0, 0], "qT": [1, 1], "v_max": 1, "a_max": 1, "j_max": 1}
    with pytest.raises(SpecError, match=r"track.payload_error: needs model.payload_mass"):
        validate(_spec("feedforward", {**opts, "track": {"payload_error": 0.1}}))


def test_trajectory_iterates_and_indexes_like_a_sequence():
    import ocp

    traj = ocp.Trajectory(np.arange(3.0), np.zeros((3, 1)))
    assert [s.t[0] for s in traj] == [0.0, 1.0, 2.0]  # stops at IndexError, not ValueError
    assert traj[-1].t[0] == 2.0 and traj[-3].t[0] == 0.0
    with pytest.raises(IndexError, match=r"index 3 is out of range for 3 samples"):
        traj[3]


def test_trajectory_joint_names_unique_and_load_of_other_files(tmp_path):
    import ocp

    with pytest.raises(ValueError, match=r"joint_names must be unique, 'a' appears twice"):
        ocp.Trajectory([0.0, 1.0], np.zeros((2, 2)), joint_names=["a", "a"])
    other = tmp_path / "notes.npz"
    other.write_text("not an npz")
    with pytest.raises(
        ValueError, match=r"Trajectory.load: '.*notes.npz' is not a saved Trajectory"
    ):
        ocp.Trajectory.load(other)


def test_plotting_checks_its_arguments(arm):
    import ocp
    from ocp import plotting

    traj = ocp.Trajectory([0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"plot_arm: dyn must be a models.Dynamics .*got Robot"):
        plotting.plot_arm(arm.robot, traj)
    with pytest.raises(ValueError, match=r"plot_trajectory: traj must be an ocp.Trajectory"):
        plotting.plot_trajectory(arm)
    with pytest.raises(ValueError, match=r"plot_sweep: rows is empty"):
        plotting.plot_sweep([], "task.solve.T")


def test_cli_rejects_flags_that_do_not_apply(capsys):
    from ocp.experiments.cli import main

    assert main(["show", "planar_2r", "--tip", "link2"]) == 2
    assert "--tip applies to URDF models" in capsys.readouterr().err
    assert main(["show", str(UR5), "--param", "m1=2"]) == 2
    assert "--param sets built-in constructor arguments" in capsys.readouterr().err


def test_solution_meta_carries_the_model_digest():
    import ocp

    dyn = models.derive(models.slider())
    sol = ocp.solve(ocp.Problem(dyn, T=1.0, q0=[0.0], qT=[1.0]), method=ocp.Trapezoidal(4))
    assert sol.trajectory.meta["model_digest"] == dyn.robot.digest()


def test_simulate_singular_model_is_a_simulation_error_with_time():
    import ocp

    dyn = models.derive(models.from_dh([dict(a=1.0)]))  # massless: M = 0
    with pytest.raises(
        ocp.SimulationError, match=r"acceleration became non-finite at t = 0 s"
    ) as e:
        ocp.simulate(dyn, [0.0], [0.0], [0.0, 1.0])
    assert e.value.t == 0.0


def test_controller_evaluate_names_sample_and_joint(arm):
    import ocp

    qr = np.zeros((3, 2))
    qr[1, 0] = np.nan
    z = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"evaluate: qr contains NaN .*sample 1, joint 'joint1'"):
        ocp.PD(1.0, 1.0).evaluate(arm, z, z, qr, z)
    with pytest.raises(ValueError, match=r"evaluate: qd has 2 samples, the others 3"):
        ocp.PD(1.0, 1.0).evaluate(arm, z, z[:2], z, z)


def test_sweep_axes_carry_units():
    from ocp.plotting import parameter_label, plot_sweep

    assert parameter_label("task.solve.T") == "task.solve.T [s]"
    assert parameter_label("model.payload_mass") == "model.payload_mass [kg]"
    assert parameter_label("task.solve.N") == "task.solve.N"  # a count has no unit
    rows = [{"task.solve.T": T, "cost": 1.0 / T, "status": "ok"} for T in (1.0, 2.0)]
    ax = plot_sweep(rows, "task.solve.T", value_label="cost [J]").axes[0]
    assert ax.get_xlabel() == "task.solve.T [s]" and ax.get_ylabel() == "cost [J]"
