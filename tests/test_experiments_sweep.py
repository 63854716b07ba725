"""ocp.experiments.sweep: sweep paths into list entries, table entries and built-in
parameters, grids and cases, overlapping or repeated paths, values and cases."""

from __future__ import annotations

import pytest

from ocp.experiments import case_id, load_spec
from tests.experiments_helpers import NR2, SIMULATE, SOLVE, planar_2r, ur5_solve, write

pytestmark = pytest.mark.usefixtures("no_work")


def test_sweep_into_a_single_value_exits_2(refused):
    refused(
        SOLVE + '[sweep]\ngrid = { "task.solve.T.x" = [1.0] }\n',
        'sweep.grid."task.solve.T.x"',
        "task.solve.T is a single value",
    )


def test_sweep_list_element_out_of_range_or_not_an_index_exits_2(refused):
    refused(
        SOLVE + '[sweep]\ngrid = { "task.solve.qT.2" = [1.0] }\n',
        'sweep.grid."task.solve.qT.2"',
        "task.solve.qT has 2 entries (0 to 1)",
    )
    refused(SOLVE + '[sweep]\ngrid = { "task.solve.qT.first" = [1.0] }\n', "numbered 0, 1, ...")
    refused(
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


def test_sweep_of_task_kind_exits_2(refused):
    refused(
        SOLVE + '[sweep]\ngrid = { "task.kind" = ["solve", "simulate"] }\n',
        'sweep.grid."task.kind"',
        "task.kind cannot be swept",
    )


def test_sweep_of_builtin_params_is_checked_against_the_builtin(refused):
    refused(
        SOLVE + '[sweep]\ngrid = { "model.params.mm2" = [1.0] }\n',
        "model.params.mm2: unknown parameter of planar_2r",
        'did you mean "m2"',
    )
    refused(
        SOLVE + '[sweep]\ngrid = { "model.params.m2" = [1.0, -1.0] }\n',
        "model.params.m2: planar_2r: m2 must be > 0",
        "(in sweep case model.params.m2 = -1.0)",
    )
    refused(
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


def test_unknown_or_empty_sweep_exits_2(refused):
    refused(
        SOLVE + '[sweep]\ngrd = { "task.solve.T" = [1.0] }\n',
        "sweep.grd: unknown key",
        'did you mean "grid"',
    )
    refused(SOLVE + "[sweep]\n", "sweep: empty")


def test_grid_as_nested_table(tmp_path):
    spec = load_spec(write(tmp_path, SOLVE + "[sweep.grid]\ntask.solve.T = [1, 1.5]\n"))
    assert [o for o, _ in spec.cases()] == [{"task.solve.T": 1.0}, {"task.solve.T": 1.5}]
    assert spec.data["sweep"] == {"grid": {"task.solve.T": [1.0, 1.5]}}


def test_overlapping_or_repeated_sweep_paths_exit_2(refused, tmp_path):
    grid = '[sweep]\ngrid = { "task.solve.qT" = [[0.0, 0.0], [0.0, 1.0]], "task.solve.qT.1" = [0.5] }\n'
    refused(SOLVE + grid, 'sweep.grid."task.solve.qT.1": overlaps sweep.grid."task.solve.qT"')
    refused(
        SOLVE + '[[sweep.cases]]\n"task.solve.qT" = [0.1, 0.1]\ntask.solve.qT.1 = 0.3\n',
        'sweep.cases[0]."task.solve.qT.1": overlaps sweep.cases[0]."task.solve.qT"',
    )
    refused(  # the same path as a quoted key and as nested tables
        SOLVE + '[sweep]\ngrid = { "task.solve.T" = [1.0], task.solve.T = [2.0] }\n',
        'sweep.grid."task.solve.T": given twice',
    )
    # different cases may set a field and an entry of it
    text = (
        SOLVE
        + '[[sweep.cases]]\n"task.solve.qT" = [0.1, 0.1]\n[[sweep.cases]]\ntask.solve.qT.1 = 0.3\n'
    )
    assert len(load_spec(write(tmp_path, text)).cases()) == 2


def test_repeated_grid_values_and_cases_exit_2(refused):
    refused(
        SOLVE + '[sweep]\ngrid = { "task.solve.T" = [1.0, 2.0, 1] }\n',
        'sweep.grid."task.solve.T": 1.0 is listed twice (values 0 and 2',
    )
    refused(
        SOLVE + '[sweep]\ngrid = { "task.solve.qT.1" = ["free", "nan"] }\n',
        'sweep.grid."task.solve.qT.1": "free" is listed twice',
    )
    refused(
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
    ff = planar_2r(
        "feedforward",
        """waypoints = [[0.0, 0.0], [0.5, 0.5]]
v_max = 1
a_max = 1
j_max = 1
[[sweep.cases]]
task.feedforward.waypoints.1.0 = 0.3
""",
    )
    ((o, r),) = load_spec(write(tmp_path, ff)).cases()
    assert o == {"task.feedforward.waypoints.1.0": 0.3}
    assert r["task"]["feedforward"]["waypoints"] == [[0.0, 0.0], [0.3, 0.5]]


def test_cases_dotted_key_into_a_list_names_the_entry(refused):
    refused(
        SOLVE + "[[sweep.cases]]\ntask.solve.qT.x = 0.3\n",
        'sweep.cases[0]."task.solve.qT.x"',
        "entries are numbered 0, 1, ...",
    )


def test_sweep_entries_of_builtin_list_params(refused, tmp_path):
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
        NR2 + '[sweep]\ngrid = { "model.params.masses.2" = [1.0] }\n',
        'sweep.grid."model.params.masses.2": model.params.masses has 2 entries (0 to 1)',
    )
    refused(
        NR2 + '[sweep]\ngrid = { "model.params.masses.0" = [-1.0] }\n',
        "model.params.masses: planar_nr: masses[0] must be > 0",
    )


def test_bracketed_sweep_path_suggests_the_dotted_one(refused):
    refused(
        SOLVE + '[sweep]\ngrid = { "task.solve.qT[1]" = [0.1] }\n',
        'sweep.grid."task.solve.qT[1]"',
        'did you mean "task.solve.qT.1"?',
    )
    refused(
        SOLVE + "[sweep]\ngrid = { 'model.viscous[\"joint1\"]' = [0.1] }\n",
        'did you mean "model.viscous.joint1"?',
    )
    refused(
        SOLVE + '[sweep]\ngrid = { "task.solve.qT.01" = [0.1] }\n',
        'did you mean "task.solve.qT.1"?',
    )
