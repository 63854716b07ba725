"""Review findings on ocp/spec.py and ocp/cli.py: each bad spec or argument exits 2 with a
message naming the key path (in TOML/flag syntax) before any work; sweeps over list
elements, table entries and built-in parameters work; the report and the run flags."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest

import ocp.experiments.runner
from ocp.experiments.cli import main
from ocp.experiments import case_id
from ocp.experiments import SpecError, load_spec, validate

UR5 = Path(__file__).resolve().parents[1] / "examples" / "robots" / "ur5_robot.urdf"

SOLVE = """
[model]
builtin = "planar_2r"
[task]
kind = "solve"
[task.solve]
T = 1.0
q0 = [0.0, 0.0]
qT = [0.5, 0.5]
N = 5
"""

SIMULATE = """
[model]
builtin = "pendulum"
[task]
kind = "simulate"
[task.simulate]
q0 = [0.3]
duration = 0.05
rate = 100.0
"""


def ur5_solve(dof: int, model: str = "") -> str:
    """A solve spec of the UR5 up to tool0 with ``dof`` joints; ``model`` adds [model] lines."""
    rest = ", 0.0" * (dof - 1)
    return f"""
[model]
urdf = "{UR5}"
tip = "tool0"
{model}[task]
kind = "solve"
[task.solve]
T = 1.0
q0 = [0.0{rest}]
qT = [0.1{rest}]
"""


@pytest.fixture(autouse=True)
def no_work(monkeypatch):
    """No test here runs an experiment unless it says so: validation must stop first."""

    def refuse(*a, **k):
        raise AssertionError("run_experiment was called: the spec should have been refused")

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", refuse)


def write(tmp_path, text, name="spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def refused(tmp_path, capsys, text, *words, args=()):
    """`ocp run` of the spec ``text`` exits 2 before any work; the message has ``words``."""
    path = write(tmp_path, text)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert str(path) in err and err.count("\n") == 1, err  # one line, no traceback
    for w in words:
        assert w in err, err
    assert not (tmp_path / "out").exists()
    return err


def cli_refused(capsys, argv, *words):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, err
    return err


# ---------------------------------------------------------------------- 1. sweep paths
def test_sweep_into_a_single_value_exits_2(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.T.x" = [1.0] }\n',
        'sweep.grid."task.solve.T.x"',
        "task.solve.T is a single value",
    )


def test_sweep_list_element_out_of_range_or_not_an_index_exits_2(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.qT.2" = [1.0] }\n',
        'sweep.grid."task.solve.qT.2"',
        "task.solve.qT has 2 entries (0 to 1)",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.qT.first" = [1.0] }\n',
        "numbered 0, 1, ...",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.qT.1" = ["x"] }\n',
        'sweep.grid."task.solve.qT.1"',
        'got "x"',
    )


def test_sweep_list_elements_and_table_entries_resolve(tmp_path):
    spec = load_spec(
        write(
            tmp_path,
            SOLVE
            + "[sweep]\n"
            + 'grid = { "task.solve.qT.1" = [0.2, 0.7], "model.viscous.joint1" = [0, 0.1],'
            + ' "model.params.m2" = [1, 2] }\n',
        )
    )
    cases = spec.cases()
    assert len(cases) == 8
    overrides, resolved = cases[-1]
    assert overrides == {
        "task.solve.qT.1": 0.7,
        "model.viscous.joint1": 0.1,
        "model.params.m2": 2.0,
    }
    assert resolved["task"]["solve"]["qT"] == [0.5, 0.7]  # the other entry kept
    assert resolved["model"]["viscous"] == {"joint1": 0.1}
    assert resolved["model"]["params"] == {"m2": 2.0}
    assert len({case_id(r) for _, r in cases}) == 8


def test_sweep_locked_joint_of_a_urdf(tmp_path):
    text = ur5_solve(5) + '[sweep]\ngrid = { "model.locked.elbow_joint" = [0.0, 0.5] }\n'
    cases = load_spec(write(tmp_path, text)).cases()
    assert [r["model"]["locked"] for _, r in cases] == [
        {"elbow_joint": 0.0},
        {"elbow_joint": 0.5},
    ]


def test_sweep_list_element_runs(tmp_path, monkeypatch):
    monkeypatch.undo()  # this one runs (a 5-step pendulum simulation per case)
    from ocp.experiments import run_experiment

    spec = load_spec(
        write(
            tmp_path,
            SIMULATE + '[sweep]\ngrid = { "task.simulate.q0.0" = [0.1, 0.2] }\n'
            '[outputs]\nplots = []\nformats = ["npz"]\n',
        )
    )
    res = run_experiment(spec, tmp_path / "o", workers=1, progress=False)
    assert res.n_ok == 2
    starts = sorted(r["spec"]["task"]["simulate"]["q0"][0] for r in res.rows)
    assert starts == [0.1, 0.2]


# ---------------------------------------------------------------------- 2./7. task.kind
def test_sweep_of_task_kind_exits_2(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.kind" = ["solve", "simulate"] }\n',
        'sweep.grid."task.kind"',
        "task.kind cannot be swept",
    )


# ---------------------------------------------------------------------- 3. builtin params
def test_sweep_of_builtin_params_is_checked_against_the_builtin(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "model.params.mm2" = [1.0] }\n',
        "model.params.mm2: unknown parameter of planar_2r",
        'did you mean "m2"',
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "model.params.m2" = [1.0, -1.0] }\n',
        "model.params.m2: planar_2r: m2 must be > 0",
        "(in sweep case model.params.m2 = -1.0)",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "model.params.m2" = [true] }\n',
        "model.params.m2: expected a number, got true",
    )


def test_sweep_cases_with_builtin_params(tmp_path):
    text = SOLVE.replace('builtin = "planar_2r"', 'builtin = "planar_2r"\nparams = { m1 = 3 }')
    text += "[[sweep.cases]]\nmodel.params.m2 = 2\n[[sweep.cases]]\n'model.params.m2' = 4.0\n"
    cases = load_spec(write(tmp_path, text)).cases()
    assert [r["model"]["params"] for _, r in cases] == [
        {"m1": 3.0, "m2": 2.0},
        {"m1": 3.0, "m2": 4.0},
    ]


# ---------------------------------------------------------------------- 4. [sweep] keys
def test_unknown_or_empty_sweep_exits_2(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrd = { "task.solve.T" = [1.0] }\n',
        "sweep.grd: unknown key",
        'did you mean "grid"',
    )
    refused(tmp_path, capsys, SOLVE + "[sweep]\n", "sweep: empty")


# ---------------------------------------------------------------------- 5./6. whole cases
def test_swept_field_checked_against_the_rest_of_the_spec(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.simulate.duration" = [1.0] }\n',
        'task.simulate: options for "simulate" given, but task.kind is "solve"',
        "(in sweep case task.simulate.duration = 1.0)",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + f'[[sweep.cases]]\n"model.urdf" = "{UR5}"\n',
        "model: give exactly one of model.builtin or model.urdf",
        "(in sweep.cases[0]: model.urdf = ",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "model.builtin" = ["planar_2r", "pendulum"] }\n',
        "task.solve.q0: expected 1 value, one per joint of pendulum",
        '(in sweep case model.builtin = "pendulum")',
    )


def test_swept_urdf_is_relative_to_the_spec_folder(tmp_path, monkeypatch):
    (tmp_path / "robots").mkdir()
    shutil.copy(UR5, tmp_path / "robots" / "ur5.urdf")
    (tmp_path / "specs").mkdir()
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    text = ur5_solve(6) + '[sweep]\ngrid = { "model.urdf" = ["../robots/ur5.urdf"] }\n'
    ((overrides, resolved),) = load_spec(write(tmp_path / "specs", text)).cases()
    want = str((tmp_path / "robots" / "ur5.urdf").resolve())
    assert resolved["model"]["urdf"] == want and overrides == {"model.urdf": want}


# ---------------------------------------------------------------------- 8. booleans
def test_boolean_builtin_params_in_toml_and_on_the_command_line(tmp_path, capsys):
    text = SOLVE.replace('builtin = "planar_2r"', 'builtin = "random_chain"\nparams = { n = 2 }')
    for value, on in (("true", True), ("false", False)):
        spec = load_spec(write(tmp_path, text.replace("n = 2", f"n = 2, friction = {value}")))
        assert spec.data["model"]["params"] == {"n": 2, "friction": on}
    argv = ["show", "random_chain", "--param", "n=1", "--param", "friction=false"]
    assert main(argv) == 0
    assert "viscous 0, coulomb 0 N*m" in capsys.readouterr().out
    assert main(["show", "random_chain", "--param", "n=1", "--param", "friction=true"]) == 0
    assert "viscous 0, coulomb 0 N*m" not in capsys.readouterr().out


# ---------------------------------------------------------------------- 9. ocp show
def test_show_validates_like_run(capsys):
    cli_refused(
        capsys,
        ["show", "planar_nr"],
        "ocp show: model.params.n: missing: planar_nr needs n (an integer)",
        "--param n=VALUE",
    )
    cli_refused(
        capsys,
        ["show", "planar_2r", "--param", "bogus=1"],
        "model.params.bogus: unknown parameter of planar_2r",
    )
    cli_refused(
        capsys,
        ["show", "planar_2r", "--param", "m1=heavy"],
        'model.params.m1: expected a number, got "heavy"',
    )


# ---------------------------------------------------------------------- 10. --out
def test_out_that_is_a_file_or_cannot_be_created_exits_2(tmp_path, capsys):
    spec = write(tmp_path, SOLVE)
    (tmp_path / "afile").write_text("x")
    cli_refused(
        capsys,
        ["run", str(spec), "--out", str(tmp_path / "afile")],
        "afile: exists and is not a folder",
    )
    cli_refused(
        capsys,
        ["run", str(spec), "--out", str(tmp_path / "afile" / "sub")],
        "cannot create the folder",
    )


# ---------------------------------------------------------------------- 11. work size
def test_work_size_is_bounded(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE.replace("N = 5", "N = 100000000000"),
        "task.solve.N: expected an integer >= 1 and <= 10000, got 100000000000",
    )
    cli_refused(
        capsys,
        ["feedforward", "planar_2r", "--q0", "0,0", "--qT", "1,1", "--v-max", "1"]
        + ["--a-max", "2", "--j-max", "10", "--rate", "1e9"],
        "task.feedforward.rate: expected a number > 0 and <= 1000000",
        "--rate",
    )
    cli_refused(  # within the rate bound, but 100 s of motion at 100 kHz
        capsys,
        ["feedforward", "planar_2r", "--q0", "0,0", "--qT", "100,0", "--v-max", "1"]
        + ["--a-max", "2", "--j-max", "10", "--rate", "1e5"],
        "task.feedforward.rate: a motion of 100 s or more at 100000 Hz",
        "at most 1000000",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE.replace("T = 1.0", "T = 1e5"),
        "task.solve.T: plotting 100000 s at 200 Hz gives 20000001 samples",
    )
    refused(
        tmp_path,
        capsys,
        SIMULATE.replace("duration = 0.05", "duration = 1e5"),
        "task.simulate.rate: 100000 s at 100 Hz gives 10000001 samples",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.T" = [1.0, 2.0], "task.solve.N" = '
        f'{list(range(1, 501))}, "task.solve.q0.0" = {[i / 1000 for i in range(101)]} }}\n',
        "sweep.grid: 101000 cases; at most 100000",
    )


# ---------------------------------------------------------------------- 12. negative values
def test_negative_joint_values_on_the_command_line(tmp_path, monkeypatch, capsys):
    seen = {}

    def fake(spec, out, **kw):
        seen["spec"] = spec
        return SimpleNamespace(rows=[], n_ok=0, n_failed=0, n_skipped=0, out_dir=Path(out))

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", fake)
    out = str(tmp_path / "o")
    argv = ["solve", "planar_2r", "--q0", "-1.57,0", "--qT", "0,-0.5", "--T", "1"]
    assert main([*argv, "--qd0", "-.1", "--out", out]) == 0
    solve = seen["spec"].data["task"]["solve"]
    assert solve["q0"] == [-1.57, 0.0] and solve["qT"] == [0.0, -0.5] and solve["qd0"] == -0.1
    assert main(["solve", "planar_2r", "--q0=-1,0", "--qT", "0,0", "--T", "1", "--out", out]) == 0
    assert seen["spec"].data["task"]["solve"]["q0"] == [-1.0, 0.0]


# ---------------------------------------------------------------------- 13. run-time failures
@pytest.mark.parametrize(
    "text, words",
    [
        (
            SIMULATE + "[task.simulate.controller]\nKp = 10\n",
            ['task.simulate.controller.type: missing: expected one of "pd"'],
        ),
        (
            SOLVE + "[task.solve.limits]\nq_lower = 1.0\nq_upper = -1.0\n",
            ['task.solve.limits.q_lower: joint "joint1" has q_lower 1 > q_upper -1'],
        ),
        (
            SOLVE.replace("q0 = [0.0, 0.0]", "q0 = [3.0, 0.0]")
            + "[task.solve.limits]\nq_lower = -1.0\nq_upper = 1.0\n",
            ['task.solve.q0: joint "joint1" value 3 is outside its limits [-1, 1]'],
        ),
        (
            SIMULATE.replace("rate = 100.0", "rate = 0.5").replace("0.05", "1"),
            ["task.simulate.rate: 1 s at 0.5 Hz is not one time step"],
        ),
    ],
)
def test_runtime_failures_are_spec_errors(tmp_path, capsys, text, words):
    refused(tmp_path, capsys, text, *words)


def test_single_waypoint_and_urdf_limits(tmp_path, capsys):
    ff = """
[model]
builtin = "planar_2r"
[task]
kind = "feedforward"
[task.feedforward]
waypoints = [[0.0, 0.0]]
v_max = 1
a_max = 1
j_max = 1
"""
    refused(tmp_path, capsys, ff, "task.feedforward.waypoints: expected a list of at least 2")
    ur5 = ff.replace('builtin = "planar_2r"', f'urdf = "{UR5}"\ntip = "tool0"').replace(
        "waypoints = [[0.0, 0.0]]", "q0 = [0, 0, 4.0, 0, 0, 0]\nqT = [0, 0, 0, 0, 0, 0]"
    )
    refused(
        tmp_path,
        capsys,
        ur5,
        'task.feedforward.q0: joint "elbow_joint" value 4 is outside its limits',
        "(the limits of ur5)",
    )


# ---------------------------------------------------------------------- 14. ignored fields
def test_fields_that_would_be_ignored_are_errors(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SIMULATE + "[task.simulate.reference]\nqT = [1.0]\n",
        "task.simulate.reference: a reference needs a controller",
    )
    ff = """
[model]
builtin = "planar_2r"
[task]
kind = "feedforward"
[task.feedforward]
q0 = [0.0, 0.0]
qT = [0.5, 0.5]
waypoints = [[0.0, 0.0], [1.0, 1.0]]
v_max = 1
a_max = 1
j_max = 1
"""
    refused(tmp_path, capsys, ff, "task.feedforward: give q0 and qT, or waypoints, not both")
    refused(
        tmp_path,
        capsys,
        SOLVE + '[outputs]\nplots = ["terms", "trajectory"]\n',
        'outputs.plots: "terms" (the torque-term breakdown) needs a feedforward table',
    )
    with_table = SOLVE.replace("N = 5", "N = 5\nfeedforward = true")
    assert load_spec(write(tmp_path, with_table + '[outputs]\nplots = ["terms"]\n'))


def test_torque_on_a_passive_joint_is_an_error(tmp_path, capsys):
    out = str(tmp_path / "o")
    base = ["simulate", "cart_pole", "--q0", "0,0", "--duration", "1", "--out", out]
    cli_refused(
        capsys,
        [*base, "--torque", "1,1"],
        'task.simulate.torque: joint "pole" is passive (no actuator): its torque must be 0',
        "(set with --torque)",
    )
    cli_refused(capsys, [*base, "--torque", "1"], "one number applies to every joint")


# ---------------------------------------------------------------------- 15. name
def test_name_must_be_a_plain_file_name(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        'name = "../../../escaped"\n' + SOLVE,
        "name: expected a plain file name",
        'got "../../../escaped"',
    )


# ---------------------------------------------------------------------- 16. case identity
def test_case_id_ignores_int_vs_float_and_plot_order(tmp_path):
    a = load_spec(
        write(
            tmp_path,
            SOLVE.replace("T = 1.0", "T = 2") + '[outputs]\nplots = ["arm", "trajectory"]\n',
        )
    )
    b = load_spec(
        write(
            tmp_path,
            SOLVE.replace("T = 1.0", "T = 2.0")
            + '[outputs]\nplots = ["trajectory", "arm", "arm"]\n',
            "b.toml",
        )
    )
    (_, ra), (_, rb) = a.cases()[0], b.cases()[0]
    assert ra["task"]["solve"]["T"] == 2.0 and ra["outputs"]["plots"] == ["arm", "trajectory"]
    assert case_id(ra) == case_id(rb)
    # the normalised spec validates to the same cases again
    again = validate(a.data, a.source, a.base_dir)
    assert case_id(again.cases()[0][1]) == case_id(ra)


# ---------------------------------------------------------------------- 17. nits
def test_grid_as_nested_table(tmp_path):
    spec = load_spec(write(tmp_path, SOLVE + "[sweep.grid]\ntask.solve.T = [1, 1.5]\n"))
    assert [o for o, _ in spec.cases()] == [{"task.solve.T": 1.0}, {"task.solve.T": 1.5}]
    assert spec.data["sweep"] == {"grid": {"task.solve.T": [1.0, 1.5]}}


def test_model_build_errors_name_the_key(tmp_path, capsys):
    urdf = SOLVE.replace('builtin = "planar_2r"', f'urdf = "{UR5}"')
    refused(tmp_path, capsys, urdf.replace("[task]", 'tip = "tool9"\n[task]'), ": model.tip: ")
    refused(
        tmp_path,
        capsys,
        urdf.replace("[task]", "locked = { elbow = 0.0 }\n[task]"),
        ": model.locked.elbow: ",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE.replace('builtin = "planar_2r"', 'builtin = "planar_nr"\nparams = { n = 0 }'),
        ": model.params.n: planar_nr: n must be a positive integer",
    )
    refused(
        tmp_path,
        capsys,
        SOLVE.replace("[task]", "viscous = { joint9 = 0.1 }\n[task]"),
        "model.viscous.joint9: unknown joint of planar_2r",
    )


def test_messages_use_toml_syntax(tmp_path, capsys):
    err = refused(tmp_path, capsys, SOLVE.replace("N = 5", "N = true"), "got true")
    assert "True" not in err
    err = refused(
        tmp_path,
        capsys,
        SOLVE.replace("[task]", f'urdf = "{UR5}"\n[task]')
        .replace('builtin = "planar_2r"\n', "")
        .replace("[task]", 'locked = { elbow_joint = "zero" }\n[task]'),
        'model.locked.elbow_joint: expected a number, got "zero"',
    )
    assert "{'" not in err
    err = refused(tmp_path, capsys, "seed = [1]\n" + SOLVE, "seed: expected an integer >= 0")
    assert "got a list [1]" in err
    err = refused(tmp_path, capsys, "sweep = 3\n" + SOLVE, "sweep: expected a table", "got 3")
    assert "got int" not in err


def test_bad_table_entry_with_a_dot_in_its_key_shows_its_value():
    with pytest.raises(SpecError) as e:
        validate({"model": {"builtin": "planar_2r", "viscous": {"a.b": "x"}}})
    assert e.value.key == 'model.viscous."a.b"' and e.value.detail.endswith('got "x"')


def test_non_utf8_spec_names_the_file(tmp_path, capsys):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe name = 1")
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "not a UTF-8 text file" in err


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
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0}, raising=False)
    argv = ["solve", "planar_2r", "--q0", "0,0", "--qT", "1,1", "--T", "1", "--qdT", "0.5"]
    argv += ["--velocity", "2,3", "--solver", "fatrop", "--max-iter", "50"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    solve = seen["spec"].data["task"]["solve"]
    assert solve["qdT"] == 0.5 and solve["limits"] == {"velocity": [2.0, 3.0]}
    assert solve["solver"] == "fatrop" and solve["max_iter"] == 50
    assert seen["workers"] == 1 and "retry_failed" not in seen


# ---------------------------------------------------------------------- lead's requests
def test_retry_failed_is_passed_on(tmp_path, monkeypatch):
    seen = {}

    def fake(spec, out, **kw):
        seen.update(kw)
        return SimpleNamespace(rows=[], n_ok=0, n_failed=0, n_skipped=0, out_dir=Path(out))

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", fake)
    spec = write(tmp_path, SOLVE)
    assert main(["run", str(spec), "--out", str(tmp_path / "o"), "--retry-failed"]) == 0
    assert seen["retry_failed"] is True


def test_interrupt_exits_130_with_one_line(tmp_path, monkeypatch, capsys):
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ocp.experiments.runner, "run_experiment", interrupted)
    assert main(["run", str(write(tmp_path, SOLVE)), "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err
    assert err == "interrupted: rerun the same command to resume; finished cases are kept\n"


def test_python_hints_become_spec_syntax():
    from ocp.experiments.validation import _spec_syntax

    msg = "from_urdf: ...; lock it with locked={'wrist_3_joint': value} or choose another tip"
    assert "locked = { wrist_3_joint = VALUE }" in _spec_syntax(msg)


def test_spec_error_attributes():
    with pytest.raises(SpecError) as e:
        validate({"model": {"builtin": "planar_2r"}, "task": {"kind": "solve", "solve": {}}})
    assert e.value.key == "task.solve.T" and e.value.detail == "missing required field"


# ---------------------------------------------------------------------- review 3: sweeps
NR2 = SOLVE.replace(
    'builtin = "planar_2r"', 'builtin = "planar_nr"\nparams = { n = 2, masses = [1.0, 1.0] }'
)


def test_overlapping_or_repeated_sweep_paths_exit_2(tmp_path, capsys):
    grid = '[sweep]\ngrid = { "task.solve.qT" = [[0.0, 0.0], [0.0, 1.0]], "task.solve.qT.1" = [0.5] }\n'
    refused(
        tmp_path,
        capsys,
        SOLVE + grid,
        'sweep.grid."task.solve.qT.1": overlaps sweep.grid."task.solve.qT"',
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[[sweep.cases]]\n"task.solve.qT" = [0.1, 0.1]\ntask.solve.qT.1 = 0.3\n',
        'sweep.cases[0]."task.solve.qT.1": overlaps sweep.cases[0]."task.solve.qT"',
    )
    refused(  # the same path as a quoted key and as nested tables
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.T" = [1.0], task.solve.T = [2.0] }\n',
        'sweep.grid."task.solve.T": given twice',
    )
    # different cases may set a field and an entry of it
    text = (
        SOLVE
        + '[[sweep.cases]]\n"task.solve.qT" = [0.1, 0.1]\n[[sweep.cases]]\ntask.solve.qT.1 = 0.3\n'
    )
    assert len(load_spec(write(tmp_path, text)).cases()) == 2


def test_repeated_grid_values_and_cases_exit_2(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.T" = [1.0, 2.0, 1] }\n',
        'sweep.grid."task.solve.T": 1.0 is listed twice (values 0 and 2',
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.qT.1" = ["free", "nan"] }\n',
        'sweep.grid."task.solve.qT.1": "free" is listed twice',
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + "[[sweep.cases]]\ntask.solve.T = 2\n[[sweep.cases]]\ntask.solve.T = 3\n"
        '[[sweep.cases]]\n"task.solve.T" = 2.0\n',
        "sweep.cases[2]: task.solve.T = 2.0 repeats sweep.cases[0] (task.solve.T = 2)",
    )


def test_cases_with_dotted_keys_into_list_entries(tmp_path):
    text = SOLVE + (
        "[[sweep.cases]]\nmodel.params.m1 = 2.0\n[[sweep.cases]]\ntask.solve.qT.1 = 0.1\n"
        "[[sweep.cases]]\ntask.solve.objective.torque = 1.0\ntask.solve.objective.jerk = 0.1\n"
    )
    cases = load_spec(write(tmp_path, text)).cases()
    assert [o for o, _ in cases] == [
        {"model.params.m1": 2.0},
        {"task.solve.qT.1": 0.1},
        {"task.solve.objective.torque": 1.0, "task.solve.objective.jerk": 0.1},
    ]
    assert cases[1][1]["task"]["solve"]["qT"] == [0.5, 0.1]
    assert cases[2][1]["task"]["solve"]["objective"] == {"torque": 1.0, "jerk": 0.1}
    ff = """
[model]
builtin = "planar_2r"
[task]
kind = "feedforward"
[task.feedforward]
waypoints = [[0.0, 0.0], [0.5, 0.5]]
v_max = 1
a_max = 1
j_max = 1
[[sweep.cases]]
task.feedforward.waypoints.1.0 = 0.3
"""
    ((o, r),) = load_spec(write(tmp_path, ff)).cases()
    assert o == {"task.feedforward.waypoints.1.0": 0.3}
    assert r["task"]["feedforward"]["waypoints"] == [[0.0, 0.0], [0.3, 0.5]]


def test_cases_dotted_key_into_a_list_names_the_entry(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + "[[sweep.cases]]\ntask.solve.qT.x = 0.3\n",
        'sweep.cases[0]."task.solve.qT.x"',
        "entries are numbered 0, 1, ...",
    )


def test_sweep_entries_of_builtin_list_params(tmp_path, capsys):
    spec = load_spec(
        write(tmp_path, NR2 + '[sweep]\ngrid = { "model.params.masses.0" = [1.5, 2] }\n')
    )
    assert [(o, r["model"]["params"]["masses"]) for o, r in spec.cases()] == [
        ({"model.params.masses.0": 1.5}, [1.5, 1.0]),
        ({"model.params.masses.0": 2.0}, [2.0, 1.0]),
    ]
    cases = NR2 + "[[sweep.cases]]\nmodel.params.masses.1 = 3.0\n"
    ((o, r),) = load_spec(write(tmp_path, cases)).cases()
    assert o == {"model.params.masses.1": 3.0} and r["model"]["params"]["masses"] == [1.0, 3.0]
    # a list default (random_chain's gravity) is swept entry by entry from the default
    chain = SIMULATE.replace('builtin = "pendulum"', 'builtin = "random_chain"\nparams = { n = 1 }')
    spec = load_spec(
        write(tmp_path, chain + '[sweep]\ngrid = { "model.params.gravity.2" = [-1.62] }\n')
    )
    assert spec.cases()[0][1]["model"]["params"]["gravity"] == [0.0, 0.0, -1.62]
    refused(
        tmp_path,
        capsys,
        NR2 + '[sweep]\ngrid = { "model.params.masses.2" = [1.0] }\n',
        'sweep.grid."model.params.masses.2": model.params.masses has 2 entries (0 to 1)',
    )
    refused(
        tmp_path,
        capsys,
        NR2 + '[sweep]\ngrid = { "model.params.masses.0" = [-1.0] }\n',
        "model.params.masses: planar_nr: masses[0] must be > 0",
    )


def test_builtin_param_messages_say_what_the_param_takes(tmp_path, capsys):
    err = refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "model.params.m2.0" = [1.0] }\n',
        'sweep.grid."model.params.m2.0"',
        "model.params.m2 is a single value (a number)",
    )
    assert "any value" not in err
    err = refused(
        tmp_path,
        capsys,
        NR2.replace("masses = [1.0, 1.0]", "masses = 1.0")
        + '[sweep]\ngrid = { "model.params.masses.0" = [2.0] }\n',
        "model.params.masses is 1.0, a single value",
    )
    assert "any value" not in err


def test_friction_of_a_locked_joint_says_it_is_locked(tmp_path, capsys):
    text = ur5_solve(5, "locked = { elbow_joint = 0.5 }\n")
    text += '[sweep]\ngrid = { "model.viscous.elbow_joint" = [1.0] }\n'
    err = refused(
        tmp_path,
        capsys,
        text,
        'model.viscous.elbow_joint: joint "elbow_joint" is locked (model.locked.elbow_joint = 0.5)',
    )
    assert "unknown joint" not in err and "did you mean" not in err


def test_bracketed_sweep_path_suggests_the_dotted_one(tmp_path, capsys):
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.qT[1]" = [0.1] }\n',
        'sweep.grid."task.solve.qT[1]"',
        'did you mean "task.solve.qT.1"?',
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + "[sweep]\ngrid = { 'model.viscous[\"joint1\"]' = [0.1] }\n",
        'did you mean "model.viscous.joint1"?',
    )
    refused(
        tmp_path,
        capsys,
        SOLVE + '[sweep]\ngrid = { "task.solve.qT.01" = [0.1] }\n',
        'did you mean "task.solve.qT.1"?',
    )
