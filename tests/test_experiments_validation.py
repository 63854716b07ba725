"""ocp.experiments.validation: every case checked as a whole spec against its model (the
dry build through the adapter), the work size, and model-building errors at their key."""

from __future__ import annotations

import shutil

import pytest

from ocp.experiments import load_spec
from tests.experiments_helpers import NR2, SIMULATE, SOLVE, UR5, planar_2r, ur5_solve, write

pytestmark = pytest.mark.usefixtures("no_work")


def test_swept_field_checked_against_the_rest_of_the_spec(refused):
    refused(
        SOLVE + '[sweep]\ngrid = { "task.simulate.duration" = [1.0] }\n',
        'task.simulate: options for "simulate" given, but task.kind is "solve"',
        "(in sweep case task.simulate.duration = 1.0)",
    )
    refused(
        SOLVE + f'[[sweep.cases]]\n"model.urdf" = "{UR5}"\n',
        "model: give exactly one of model.builtin or model.urdf",
        "(in sweep.cases[0]: model.urdf = ",
    )
    refused(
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


def test_work_size_is_bounded(refused, cli_refused):
    refused(
        SOLVE.replace("N = 5", "N = 100000000000"),
        "task.solve.N: expected an integer >= 1 and <= 10000, got 100000000000",
    )
    cli_refused(
        ["feedforward", "planar_2r", "--q0", "0,0", "--qT", "1,1", "--v-max", "1"]
        + ["--a-max", "2", "--j-max", "10", "--rate", "1e9"],
        "task.feedforward.rate: expected a number > 0 and <= 1000000",
        "--rate",
    )
    cli_refused(  # within the rate bound, but 100 s of motion at 100 kHz
        ["feedforward", "planar_2r", "--q0", "0,0", "--qT", "100,0", "--v-max", "1"]
        + ["--a-max", "2", "--j-max", "10", "--rate", "1e5"],
        "task.feedforward.rate: a motion of 100 s or more at 100000 Hz",
        "at most 1000000",
    )
    refused(
        SOLVE.replace("T = 1.0", "T = 1e5"),
        "task.solve.T: plotting 100000 s at 200 Hz gives 20000001 samples",
    )
    refused(
        SIMULATE.replace("duration = 0.05", "duration = 1e5"),
        "task.simulate.rate: 100000 s at 100 Hz gives 10000001 samples",
    )
    refused(
        SOLVE + '[sweep]\ngrid = { "task.solve.T" = [1.0, 2.0], "task.solve.N" = '
        f'{list(range(1, 501))}, "task.solve.q0.0" = {[i / 1000 for i in range(101)]} }}\n',
        "sweep.grid: 101000 cases; at most 100000",
    )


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
def test_runtime_failures_are_spec_errors(refused, text, words):
    refused(text, *words)


def test_single_waypoint_and_urdf_limits(refused):
    ff = planar_2r("feedforward", "waypoints = [[0.0, 0.0]]\nv_max = 1\na_max = 1\nj_max = 1\n")
    refused(ff, "task.feedforward.waypoints: expected a list of at least 2")
    ur5 = ff.replace('builtin = "planar_2r"', f'urdf = "{UR5}"\ntip = "tool0"').replace(
        "waypoints = [[0.0, 0.0]]", "q0 = [0, 0, 4.0, 0, 0, 0]\nqT = [0, 0, 0, 0, 0, 0]"
    )
    refused(
        ur5,
        'task.feedforward.q0: joint "elbow_joint" value 4 is outside its limits',
        "(the limits of ur5)",
    )


def test_torque_on_a_passive_joint_is_an_error(cli_refused, tmp_path):
    out = str(tmp_path / "o")
    base = ["simulate", "cart_pole", "--q0", "0,0", "--duration", "1", "--out", out]
    cli_refused(
        [*base, "--torque", "1,1"],
        'task.simulate.torque: joint "pole" is passive (no actuator): its torque must be 0',
        "(set with --torque)",
    )
    cli_refused([*base, "--torque", "1"], "one number applies to every joint")


def test_model_build_errors_name_the_key(refused):
    def model(spec, line):  # ``spec`` with ``line`` added at the end of its [model] table
        return spec.replace("[task]", f"{line}\n[task]")

    urdf = SOLVE.replace('builtin = "planar_2r"', f'urdf = "{UR5}"')
    refused(model(urdf, 'tip = "tool9"'), ": model.tip: ")
    refused(model(urdf, "locked = { elbow = 0.0 }"), ": model.locked.elbow: ")
    refused(
        SOLVE.replace('builtin = "planar_2r"', 'builtin = "planar_nr"\nparams = { n = 0 }'),
        ": model.params.n: planar_nr: n must be a positive integer",
    )
    refused(
        model(SOLVE, "viscous = { joint9 = 0.1 }"),
        "model.viscous.joint9: unknown joint of planar_2r",
    )


def test_python_hints_become_spec_syntax():
    from ocp.experiments.validation import _spec_syntax

    msg = "from_urdf: ...; lock it with locked={'wrist_3_joint': value} or choose another tip"
    assert "locked = { wrist_3_joint = VALUE }" in _spec_syntax(msg)
    two = "lock them with locked={'a': value, 'b': value} (a joint that mimics"
    assert "lock them with locked = { a = VALUE, b = VALUE } (a joint" in _spec_syntax(two)


def test_friction_of_a_locked_joint_says_it_is_locked(refused):
    text = ur5_solve(5, "locked = { elbow_joint = 0.5 }\n")
    text += '[sweep]\ngrid = { "model.viscous.elbow_joint" = [1.0] }\n'
    err = refused(
        text,
        'model.viscous.elbow_joint: joint "elbow_joint" is locked (model.locked.elbow_joint = 0.5)',
    )
    assert "unknown joint" not in err and "did you mean" not in err


def test_sweep_validates_the_shared_structure_once(monkeypatch):
    """Issue 15 item 6: a sweep's cases share their model and their Problem's inputs; the
    per-case work checks only the swept values and does not repeat the dry build of what
    they share (100,000 such cases validated in 6-9 s on 2 loaded cores, down from minutes)."""
    import copy

    from ocp.experiments import validation
    from ocp.experiments.resolve import _resolve

    calls = {"robot": 0, "problem": 0}
    robot_of, build_problem = validation._robot_of, validation.build_problem

    def counted_robot(*a, **k):
        calls["robot"] += 1
        return robot_of(*a, **k)

    def counted_problem(*a, **k):
        calls["problem"] += 1
        return build_problem(*a, **k)

    monkeypatch.setattr(validation, "_robot_of", counted_robot)
    monkeypatch.setattr(validation, "build_problem", counted_problem)
    data = validation.tomllib.loads(SOLVE)
    Ts = [1.0 + 0.01 * i for i in range(50)]
    data["sweep"] = {"grid": {"task.solve.T": Ts, "task.solve.N": [5, 6, 7, 8]}}
    spec = validation.validate(copy.deepcopy(data), "s.toml")
    assert len(spec.cases()) == 200
    assert calls == {"robot": 1, "problem": 1}  # the shared model and Problem: once
    # each case is what resolving it as a whole spec gives
    raw = {k: v for k, v in data.items() if k != "sweep"}
    for overrides, resolved in spec.cases()[::37]:
        whole = copy.deepcopy(raw)
        whole["task"]["solve"].update({k.split(".")[-1]: v for k, v in overrides.items()})
        assert resolved == _resolve("s.toml", validation.Path("."), whole, frozenset())
    # a swept value the Problem checks is still checked in its case
    data["task"]["solve"]["limits"] = {"q_lower": -1.0, "q_upper": 1.0}
    data["sweep"] = {"grid": {"task.solve.qT.1": [0.5, 3.0]}}
    with pytest.raises(validation.SpecError, match=r"task.solve.qT.*outside.*qT.1 = 3"):
        validation.validate(copy.deepcopy(data), "s.toml")


def _grid(spec_text: str, grid: dict | None = None, cases: list | None = None) -> dict:
    from ocp.experiments import validation

    data = validation.tomllib.loads(spec_text)
    data["sweep"] = {"grid": grid} if grid is not None else {"cases": cases}
    return data


def test_sweep_checks_per_distinct_model_and_problem_not_per_case(monkeypatch):
    """Issue 15 item 6: a sweep of 100,000 cases validates in seconds because a case
    only checks and sets its swept values; the spec is resolved once, and the lengths
    check, the Problem's key and the model build are done once per distinct model and
    Problem inputs (here 3 models of 30 horizons each), not once per case."""
    import copy

    from ocp.experiments import validation

    names = ["_resolve", "_robot_of", "build_problem", "_check_lengths", "_problem_key"]
    calls = dict.fromkeys([*names, "case_id"], 0)

    def counted(name, fn):
        def f(*a, **k):
            calls[name] += 1
            return fn(*a, **k)

        return f

    for name in names:
        monkeypatch.setattr(validation, name, counted(name, getattr(validation, name)))
    # the whole-case id is not worked out per case (the swept values tell cases apart)
    monkeypatch.setattr(validation, "case_id", counted("case_id", validation.case_id))
    Ts = [1.0 + 0.01 * i for i in range(30)]
    data = _grid(SOLVE, {"task.solve.T": Ts, "model.params.m2": [0.5, 1.0, 2.0]})
    spec = validation.validate(copy.deepcopy(data), "s.toml")
    assert len(spec.cases()) == 90
    assert calls == {
        "_resolve": 1,  # the shared spec, once (no params table: the sweep makes one)
        "_robot_of": 3,
        "build_problem": 3,
        "_check_lengths": 3,
        "_problem_key": 3,
        "case_id": 0,
    }
    assert {r["model"]["params"]["m2"] for _, r in spec.cases()} == {0.5, 1.0, 2.0}


@pytest.mark.parametrize(
    "text, grid, cases",
    [
        (SOLVE, {"task.solve.T": [1.0, 2.0], "model.params.m2": [0.5, 2]}, None),
        (NR2, {"model.params.masses.1": [2.0, 3.0], "task.solve.qT.0": [0.1, -0.0]}, None),
        (
            SOLVE.replace('"planar_2r"', '"planar_2r"\nviscous = { joint1 = 0.1 }')
            + "[task.solve.limits]\nvelocity = 3.0\n",
            {"model.viscous.joint2": [0.2], "task.solve.limits.velocity": [1.0, [2.0, 4.0]]},
            None,
        ),
        (
            SOLVE,
            None,
            [{"task.solve.T": 2.0, "task.solve.N": 6}, {"task": {"solve": {"T": 3, "N": 5}}}],
        ),
        (SOLVE, None, [{"task.solve.T": 2.0}, {"task.solve.T": 2}]),  # the same case twice
        (SOLVE, {"model.params.m2": [1.0, -1.0]}, None),  # the second does not build
        (SOLVE, {"task.solve.q0": [[0.0, 0.0], [0.0, 0.0, 0.0]]}, None),  # one value too many
        (SOLVE + "[task.solve.limits]\nq_upper = 1.0\n", {"task.solve.qT.1": [0.5, 3.0]}, None),
        (SIMULATE, {"task.simulate.q0.0": [0.1, 0.2], "task.simulate.duration": [0.05, 1]}, None),
    ],
)
def test_shared_sweep_cases_are_the_whole_case_resolutions(monkeypatch, text, grid, cases):
    """The cases (and their order, the spec and any error) set into the shared spec are
    what resolving and checking each case as a whole spec gives."""
    import copy
    import json

    from ocp.experiments import validation

    def outcome():
        try:
            spec = validation.validate(copy.deepcopy(_grid(text, grid, cases)), "s.toml")
        except validation.SpecError as e:
            return str(e)
        return json.dumps([spec.data, spec.cases()])  # key order too

    fast = outcome()
    with monkeypatch.context() as m:  # every case resolved as a whole
        m.setattr(validation, "_settable", lambda base, dotted: False)
        slow = outcome()
    assert fast == slow
