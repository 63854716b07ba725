"""Bad spec and CLI inputs: each one stops with a SpecError (or exit status 2) that names
the field, the value and the rule; and spec options that are accepted take effect."""

from __future__ import annotations

from pathlib import Path

import pytest

UR5 = Path(__file__).resolve().parents[1] / "examples" / "robots" / "ur5_robot.urdf"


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


def test_cli_rejects_flags_that_do_not_apply(capsys):
    from ocp.experiments.cli import main

    assert main(["show", "planar_2r", "--tip", "link2"]) == 2
    assert "--tip applies to URDF models" in capsys.readouterr().err
    assert main(["show", str(UR5), "--param", "m1=2"]) == 2
    assert "--param sets built-in constructor arguments" in capsys.readouterr().err
