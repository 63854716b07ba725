"""ocp.experiments.cli and arguments: ocp show, --out, negative values and weighted
objectives on the command line, the report, ocp models, the run flags and interrupts."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

import ocp.experiments.runner
from ocp.experiments.cli import main
from tests.experiments_helpers import SOLVE, write

pytestmark = pytest.mark.usefixtures("no_work")


def test_show_validates_like_run(cli_refused):
    cli_refused(
        ["show", "planar_nr"],
        "ocp show: model.params.n: missing: planar_nr needs n (an integer)",
        "--param n=VALUE",
    )
    cli_refused(
        ["show", "planar_2r", "--param", "bogus=1"],
        "model.params.bogus: unknown parameter of planar_2r",
    )
    cli_refused(  # the equations print L1; the parameter is l1
        ["show", "planar_2r", "--param", "L1=2"],
        'model.params.L1: unknown parameter of planar_2r (did you mean "l1"?)',
    )
    cli_refused(
        ["show", "planar_2r", "--param", "m1=heavy"],
        'model.params.m1: expected a number, got "heavy"',
    )


def test_out_that_is_a_file_or_cannot_be_created_exits_2(cli_refused, tmp_path):
    spec = write(tmp_path, SOLVE)
    (tmp_path / "afile").write_text("x")
    cli_refused(
        ["run", str(spec), "--out", str(tmp_path / "afile")], "afile: exists and is not a folder"
    )
    cli_refused(
        ["run", str(spec), "--out", str(tmp_path / "afile" / "sub")], "cannot create the folder"
    )


def test_negative_joint_values_on_the_command_line(tmp_path, monkeypatch, capsys):
    seen = {}

    def fake(spec, out, **kw):
        seen["spec"] = spec
        return SimpleNamespace(rows=[], n_ok=0, n_failed=0, n_skipped=0, out_dir=Path(out))

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", fake)

    monkeypatch.setattr(ocp.experiments.runner, "run_single", fake)
    out = str(tmp_path / "o")
    argv = ["solve", "planar_2r", "--q0", "-1.57,0", "--qT", "0,-0.5", "--T", "1"]
    assert main([*argv, "--qd0", "-.1", "--out", out]) == 0
    solve = seen["spec"].data["task"]["solve"]
    assert solve["q0"] == [-1.57, 0.0] and solve["qT"] == [0.0, -0.5] and solve["qd0"] == -0.1
    assert main(["solve", "planar_2r", "--q0=-1,0", "--qT", "0,0", "--T", "1", "--out", out]) == 0
    assert seen["spec"].data["task"]["solve"]["q0"] == [-1.0, 0.0]


def test_report_keeps_messages_and_counts_skipped_apart(capsys):
    from ocp.experiments.cli import _report

    long = "the solver gave up: " + "very " * 40 + "long message; hint: try a longer T"
    rows = [
        {"case_id": "a1", "status": "ok", "cost": 1.5, "parameters": {"task.solve.T": 1.0}},
        {"case_id": "b2", "status": "failed", "cost": 9.0, "message": long, "parameters": {}},
    ]
    res = SimpleNamespace(rows=rows, n_ok=1, n_failed=1, n_skipped=2, out_dir=Path("o"))
    assert _report(res) == 1
    cap = capsys.readouterr()
    assert "2 case(s): 1 ok, 1 failed (0 run now, 2 skipped: already done" in cap.out
    assert "hint: try a longer T" in cap.out.replace("\n      ", " ")
    assert "task.solve.T = 1.0" in cap.out  # parameters in TOML syntax
    assert "--retry-failed reruns them" in cap.err


def test_models_shows_first_sentences(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "Planar n-link revolute arm in the x-y plane, gravity along -y.\n" in out
    assert "relative to link 1.\n" in out  # planar_2r's sentence in full
    assert "n (required, an integer)" in out and "friction = false" in out


def test_solve_flags_and_default_workers(tmp_path, monkeypatch):
    seen = {}

    def fake(spec, out, **kw):
        seen.update(kw, spec=spec)
        return SimpleNamespace(rows=[], n_ok=0, n_failed=0, n_skipped=0, out_dir=Path(out))

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", fake)

    monkeypatch.setattr(ocp.experiments.runner, "run_single", fake)
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0}, raising=False)
    argv = ["solve", "planar_2r", "--q0", "0,0", "--qT", "1,1", "--T", "1", "--qdT", "0.5"]
    argv += ["--velocity", "2,3", "--solver", "fatrop", "--max-iter", "50"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    solve = seen["spec"].data["task"]["solve"]
    assert solve["qdT"] == 0.5 and solve["limits"] == {"velocity": [2.0, 3.0]}
    assert solve["solver"] == "fatrop" and solve["max_iter"] == 50
    # issue 19: a one-off command runs its one case in this process, no sweep machinery
    assert "workers" not in seen and "retry_failed" not in seen


def test_weighted_objective_on_the_command_line_as_in_a_spec(tmp_path, monkeypatch):
    seen = []

    def fake(spec, out, **kw):
        seen.append(spec)
        return SimpleNamespace(rows=[], n_ok=0, n_failed=0, n_skipped=0, out_dir=Path(out))

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", fake)

    monkeypatch.setattr(ocp.experiments.runner, "run_single", fake)
    argv = ["solve", "planar_2r", "--q0", "0,0", "--qT", "0.5,0.5", "--T", "1", "--N", "5"]
    out = ["--out", str(tmp_path / "o")]
    assert main([*argv, "--objective", "torque=1,acceleration=0.01", *out]) == 0
    assert main([*argv, "--objective", " torque = 1 , jerk=.5", *out]) == 0
    assert main([*argv, "--objective", "acceleration", *out]) == 0
    assert main([*argv, *out]) == 0
    got = [s.data["task"]["solve"]["objective"] for s in seen]
    assert got[:2] == [{"torque": 1.0, "acceleration": 0.01}, {"torque": 1.0, "jerk": 0.5}]
    assert got[2:] == ["acceleration", "torque"]  # a plain name, and the default
    # the same value as a spec's table of weights
    spec = SOLVE.replace("N = 5", "N = 5\nobjective = { torque = 1, acceleration = 0.01 }")
    assert main(["run", str(write(tmp_path, spec)), *out]) == 0
    assert seen[-1].data["task"]["solve"]["objective"] == got[0]


@pytest.mark.parametrize(
    "objective, words",
    [
        ("tork", ['got "tork" (did you mean "torque"?)', "(set with --objective)"]),
        (
            "torque=1,acclereation=0.01",
            ["task.solve.objective", 'unknown term acclereation (did you mean "acceleration"?)'],
        ),
        (
            "torque=heavy",
            ["task.solve.objective.torque: expected a number >= 0", 'got "heavy"', "--objective"],
        ),
        ("torque=-1", ["objective.torque: expected a number >= 0, got -1.0", "--objective"]),
        ("torque=nan", ["objective.torque: expected a number >= 0, got nan", "--objective"]),
        ("torque=1,jerk", ["--objective: expected NAME=WEIGHT pairs", "'torque=1,jerk'"]),
        ("torque=1,", ["--objective: expected NAME=WEIGHT pairs", "(an empty entry)"]),
        ("=1", ["--objective: expected NAME=WEIGHT pairs", "got '=1'"]),
        ("torque=1,torque=2", ["--objective: term 'torque' is given twice"]),
    ],
)
def test_bad_objective_on_the_command_line(tmp_path, cli_refused, objective, words):
    argv = ["solve", "planar_2r", "--q0", "0,0", "--qT", "0.5,0.5", "--T", "1"]
    err = cli_refused([*argv, "--objective", objective, "--out", str(tmp_path)], *words)
    assert err.count("\n") == 1  # one line


def test_objective_argument_errors_carry_field_value_and_rule():
    from ocp.experiments.arguments import UsageError, _objective

    with pytest.raises(UsageError) as e:
        _objective("torque=1,jerk")
    assert (e.value.field, e.value.value) == ("--objective", "torque=1,jerk")
    assert e.value.rule == "a term name, or NAME=WEIGHT pairs separated by commas"
    with pytest.raises(UsageError) as e:
        _objective("jerk=1,jerk=1")
    assert e.value.rule == "each term once"


def test_retry_failed_is_passed_on(tmp_path, monkeypatch):
    seen = {}

    def fake(spec, out, **kw):
        seen.update(kw)
        return SimpleNamespace(rows=[], n_ok=0, n_failed=0, n_skipped=0, out_dir=Path(out))

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", fake)

    monkeypatch.setattr(ocp.experiments.runner, "run_single", fake)
    spec = write(tmp_path, SOLVE)
    assert main(["run", str(spec), "--out", str(tmp_path / "o"), "--retry-failed"]) == 0
    assert seen["retry_failed"] is True


def test_interrupt_exits_130_with_one_line(tmp_path, monkeypatch, capsys):
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", interrupted)

    monkeypatch.setattr(ocp.experiments.runner, "run_single", interrupted)
    assert main(["run", str(write(tmp_path, SOLVE)), "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err
    assert err == "interrupted: rerun the same command to resume; finished cases are kept\n"


def test_tolerance_and_max_refinements_flags_reach_the_spec(tmp_path, monkeypatch):
    seen = []

    def fake(spec, out, **kw):
        seen.append(spec.data["task"]["solve"])
        return SimpleNamespace(rows=[], n_ok=0, n_failed=0, n_skipped=0, out_dir=Path(out))

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", fake)

    monkeypatch.setattr(ocp.experiments.runner, "run_single", fake)
    argv = ["solve", "planar_2r", "--q0", "0,0", "--qT", "1,1", "--T", "1", "--out", str(tmp_path)]
    assert main([*argv, "--tolerance", "1e-4", "--max-refinements", "0"]) == 0
    assert main(argv) == 0
    assert (seen[0]["tolerance"], seen[0]["max_refinements"]) == (1e-4, 0)
    assert "tolerance" not in seen[1] and "max_refinements" not in seen[1]  # solve's defaults


@pytest.mark.parametrize(
    "flag, value, words",
    [
        ("--tolerance", "0", ["task.solve.tolerance: expected a number > 0 and <= 1, got 0.0"]),
        ("--tolerance", "2", ["task.solve.tolerance: expected a number > 0 and <= 1, got 2.0"]),
        ("--tolerance", "nan", ["task.solve.tolerance: expected a number > 0", "got nan"]),
        (
            "--max-refinements",
            "-1",
            ["task.solve.max_refinements: expected an integer >= 0 and <= 100, got -1"],
        ),
        ("--max-refinements", "101", ["task.solve.max_refinements: expected", "got 101"]),
    ],
)
def test_bad_refinement_flags_name_the_flag_value_and_rule(cli_refused, flag, value, words):
    argv = ["solve", "planar_2r", "--q0", "0,0", "--qT", "1,1", "--T", "1", flag, value]
    cli_refused(argv, *words, f"(set with {flag})")


def test_bad_refinement_fields_in_a_spec(refused):
    integer = "task.solve.max_refinements: expected an integer >= 0 and <= 100, got"
    for spec, message in [
        (
            SOLVE.replace("N = 5", "N = 5\ntolerance = -0.1"),
            "task.solve.tolerance: expected a number > 0 and <= 1, got -0.1",
        ),
        (SOLVE.replace("N = 5", "N = 5\nmax_refinements = 1.5"), f"{integer} 1.5"),
        (
            SOLVE + '[sweep]\ngrid = { "task.solve.max_refinements" = [2, "many"] }\n',
            f'{integer} "many"',
        ),
    ]:
        refused(spec, message)


def test_refinement_of_a_case_and_the_table_rate():
    from ocp.experiments.cases import _refinement

    assert _refinement({"rate": 250.0}) == {}  # no table: solve's default rate
    assert _refinement({"rate": 250.0, "feedforward": False, "tolerance": 0.01}) == {
        "tolerance": 0.01
    }
    assert _refinement({"rate": 250.0, "feedforward": True, "max_refinements": 0}) == {
        "max_refinements": 0,
        "rate": 250.0,
    }


def test_cost_units_of_objectives_and_joints():
    from models.units import display_unit, objective_unit
    from ocp.experiments.cases import _cost_unit

    assert objective_unit("torque", ["rad", "rad"]) == "N^2*m^2*s"
    assert objective_unit("torque", ["m"]) == "N^2*s"
    assert objective_unit("torque", ["rad", "m"]) is None  # no single unit
    assert objective_unit("power", ["rad", "m"]) == "W^2*s"
    assert objective_unit("time", []) == "s"
    assert display_unit(objective_unit("jerk", ["rad"])) == "rad²/s⁵"
    joints = [SimpleNamespace(type="prismatic"), SimpleNamespace(type="revolute")]
    cart_pole = SimpleNamespace(robot=SimpleNamespace(joints=joints), actuated=[True, False])
    assert _cost_unit(cart_pole, "torque") == "N^2*s"  # the passive pole has no torque
    assert _cost_unit(cart_pole, {"torque": 2.0}) == "N^2*s"
    assert _cost_unit(cart_pole, "acceleration") is None
    assert _cost_unit(cart_pole, {"torque": 1.0, "time": 1.0}) is None  # the weights' units


def test_one_line_result_of_solve():
    from ocp.experiments.cli import _solve_line

    row = {
        "case_id": "abc",
        "status": "ok",
        "cost": 722.3812,
        "cost_unit": "N^2*m^2*s",
        "total_iterations": 52,
        "iterations": 3,
        "total_time": 3.14,
        "residual": 4e-4,
        "peak_effort_ratio": 0.4811,
        "peak_velocity_ratio": 0.999999,
        "verdict": {"ok": True},
    }
    assert _solve_line(row, Path("out/solve_ur5")) == (  # issue 19: the folder itself
        "ok  cost 722.381 N²·m²·s  52 iterations  3.1 s  peak effort 0.48, velocity 1.00"
        " of limits  → out/solve_ur5/"
    )
    over = {**row, "status": "limits", "peak_velocity_ratio": 1.000000012}
    assert "peak effort 0.48, velocity 1.000000012 of limits" in _solve_line(over, Path("o"))
    weighted = {
        **row,
        "cost_unit": None,
        "peak_effort_ratio": None,
        "spec": {"task": {"solve": {"objective": {"torque": 1.0, "acceleration": 0.01}}}},
    }
    line = _solve_line(weighted, Path("o"))
    assert "cost 722.381 (weighted sum of torque, acceleration: no single unit)" in line
    assert "peak velocity 1.00 of limits" in line  # (no "done in an earlier run": no resume)
    failed = {"case_id": "f", "status": "failed", "cost": None, "iterations": 1000}
    assert (
        _solve_line(failed, Path("o")) == "failed  no cost (not converged)  1000 iterations  → o/"
    )


def test_version_from_the_command_and_from_python_m(capsys):
    import subprocess
    import sys
    from importlib.metadata import version

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"ocp {version('robot-ocp')}"
    r = subprocess.run(
        [sys.executable, "-m", "ocp", "--version"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0 and r.stdout.strip() == f"ocp {version('robot-ocp')}", r.stderr


def test_dir_lists_the_lazy_names_before_their_first_use():
    import subprocess
    import sys

    code = (
        "import sys, models, ocp; "
        "print('from_urdf' in dir(models), 'equations' in dir(models), 'derive' in dir(models),"
        " 'solve' in dir(ocp), 'models.urdf' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.split() == ["True", "True", "True", "True", "False"], r.stderr


def _usage_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    return capsys.readouterr().err


def test_mistyped_flag_gives_the_subcommands_usage_and_a_suggestion(capsys):
    err = _usage_error(
        capsys, ["solve", "planar_2r", "--metod", "radau", "--q0", "0,0", "--qT", "1,1", "--T", "1"]
    )
    assert err.startswith("usage: ocp solve") and "ocp solve: error:" in err, err
    assert "--metod: did you mean --method?" in err and "radau:" not in err, err
    err = _usage_error(capsys, ["run", "--wrokers", "2"])
    assert err.startswith("usage: ocp run") and "did you mean --workers?" in err, err
    err = _usage_error(capsys, ["run", "a.toml", "b.toml"])
    assert "b.toml: ocp run takes no such argument" in err, err


def test_space_separated_vector_says_vectors_are_comma_separated(capsys):
    argv = ["solve", "planar_2r", "--q0", "0", "0", "--qT", "1", "-1", "--T", "1"]
    err = _usage_error(capsys, argv)
    assert "--q0 0 0: vectors are comma-separated, one argument: --q0 0,0" in err, err
    assert "--qT 1 -1: vectors are comma-separated, one argument: --qT 1,-1" in err, err


def test_a_list_entry_names_its_flag_not_its_index():
    from ocp.experiments.arguments import _flag_of

    assert _flag_of("task.identify.data.0") == "--data"  # was "--0"
    assert _flag_of("task.solve.limits.velocity") == "--velocity"
    assert _flag_of("task.solve.qT.1") == "--qT"
