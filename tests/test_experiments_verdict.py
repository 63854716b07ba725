"""A solve case is ok only when its verdict is: `ocp solve` and `ocp run` exit 1 with a
status naming the failed check, summary.json holds the verdict and the mesh history,
summary.csv the residual, the peak ratios, the iterations and the refinement rounds, and
the one-line result of `ocp solve` gives the cost with its unit (small planar 2R solves)."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

from ocp.experiments.cli import main
from tests.experiments_helpers import planar_2r, write

ARGV = ["solve", "planar_2r", "--q0", "0,0", "--qT", "1,0.5", "--T", "1", "--N", "5"]
#: The one-line result: status, cost and unit, iterations, time, peak ratios, folder.
LINE = re.compile(
    r"(?P<status>[\w ,]+?)  cost (?P<cost>[-+.\de]+) N²·m²·s  (?P<iterations>\d+) iterations"
    r"  [.\de+-]+ s  (?P<peaks>[^→]+?)  → (?P<folder>\S+)/"
)


def _case(out: Path) -> tuple[Path, dict]:
    """The case folder and summary: a one-off command's files are in ``out`` itself, a
    run's in ``out/cases/<id>/``."""
    if (out / "cases").is_dir():
        (folder,) = (p for p in (out / "cases").iterdir() if not p.name.startswith("."))
    else:
        folder = out
    return folder, json.loads((folder / "summary.json").read_text())


def _csv(out: Path) -> list[dict]:
    with open(out / "summary.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_solve_whose_residual_misses_the_tolerance_exits_1(tmp_path, capsys):
    out = tmp_path / "once"
    assert main([*ARGV, "--max-refinements", "0", "--out", str(out)]) == 1
    cap = capsys.readouterr()
    first, *rest = cap.out.splitlines()
    m = LINE.fullmatch(first)
    assert m, first
    assert m["status"] == "residual" and m["peaks"] == "no effort or velocity limits"
    assert "allow more refinements (max_refinements)" in " ".join(rest)
    assert "error: 1 case(s) failed" in cap.err
    folder, s = _case(out)
    assert Path(m["folder"]) == folder
    assert s["status"] == "residual" and s["verdict"]["status"] == "residual"
    assert s["verdict"]["ok"] is False
    (residual,) = (c for c in s["verdict"]["checks"] if c["name"] == "residual")
    assert residual["passed"] is False and residual["limit"] == 1e-3
    assert s["message"] == residual["message"]
    assert s["residual"] == residual["value"] > 1e-3
    assert s["refinements"] == 0 and [r["intervals"] for r in s["mesh_history"]] == [5]
    assert s["refinement"] == {"tolerance": 1e-3, "max_refinements": 0, "rate": 1000.0}
    assert f"{s['cost']:.6g}" == m["cost"]  # it converged: the cost means something
    (row,) = _csv(out)
    assert row["status"] == "residual" and float(row["residual"]) == s["residual"]
    assert row["refinements"] == "0" and row["intervals"] == "5"
    assert row["iterations"] == row["total_iterations"] == m["iterations"]
    assert row["peak_effort_ratio"] == row["peak_velocity_ratio"] == ""  # no limits
    assert row["cost_unit"] == "N^2*m^2*s"

    # the same problem with the default refinement holds the tolerance
    out = tmp_path / "refined"
    assert main([*ARGV, "--out", str(out)]) == 0
    m = LINE.fullmatch(capsys.readouterr().out.strip().splitlines()[0])  # then the files
    assert m and m["status"] == "ok"
    _, s = _case(out)
    assert s["status"] == "ok" and s["verdict"]["ok"] is True and s["residual"] <= 1e-3
    assert s["refinements"] >= 1 and len(s["mesh_history"]) == s["refinements"] + 1
    assert s["intervals"] == s["mesh_history"][-1]["intervals"] > 5
    assert s["total_iterations"] == sum(r["iterations"] for r in s["mesh_history"])
    assert int(m["iterations"]) == s["total_iterations"] > s["iterations"]
    (row,) = _csv(out)
    assert int(row["refinements"]) == s["refinements"] and float(row["residual"]) <= 1e-3


SPEC = planar_2r(
    "solve",
    """T = 1.0
q0 = [0.0, 0.0]
qT = [1.0, 0.5]
N = 5
tolerance = 1.0
limits = { velocity = 1.2 }
feedforward = true
rate = 250.0
[sweep]
grid = { "task.solve.max_refinements" = [0, 8] }
[outputs]
plots = []
formats = ["npz"]
""",
)


def test_run_whose_limits_break_between_the_nodes_exits_1(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(write(tmp_path, SPEC)), "--out", str(out), "--workers", "1"]) == 1
    cap = capsys.readouterr()
    assert "2 case(s): 1 ok, 1 failed" in cap.out
    assert "limit(s) broken on the dense samples: joint" in cap.out
    rows = {r["task.solve.max_refinements"]: r for r in _csv(out)}
    once, refined = rows["0"], rows["8"]
    # the first mesh breaks the velocity limit between its nodes
    assert once["status"] == "limits" and float(once["peak_velocity_ratio"]) > 1.01
    assert once["refinements"] == "0" and "limit(s) broken on the dense samples" in once["message"]
    # refined (a different cached NLP: the refinement settings are part of its key)
    assert refined["status"] == "ok" and int(refined["refinements"]) >= 1
    assert float(refined["peak_velocity_ratio"]) <= 1 + 1e-6
    assert refined["peak_effort_ratio"] == ""  # no effort limits
    for folder in (out / "cases").iterdir():  # the limits hold at the table's rate
        s = json.loads((folder / "summary.json").read_text())
        assert s["refinement"]["rate"] == 250.0 and s["refinement"]["tolerance"] == 1.0
        (limits,) = (c for c in s["verdict"]["checks"] if c["name"] == "limits")
        assert limits["passed"] is (s["status"] == "ok")


def test_solve_whose_free_horizon_ends_at_its_bound_exits_1(tmp_path, capsys):
    argv = [*ARGV[:-4], "--T", "0.5,0.8", "--N", "5", "--tolerance", "0.5"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 1
    first, *rest = capsys.readouterr().out.splitlines()
    m = LINE.fullmatch(first)
    assert m and m["status"] == "T at bound", first
    assert "sits at its upper bound" in " ".join(rest)
    _, s = _case(tmp_path / "o")
    assert s["status"] == "T at bound" and abs(s["T"] - 0.8) < 1e-6
    assert [c["name"] for c in s["verdict"]["checks"] if not c["passed"]] == ["T at bound"]


def test_ur5_reach_on_the_command_line_is_ok_on_its_dense_samples(tmp_path, capsys):
    """The issue's UR5 reach with default settings: verdict ok, residual within the
    tolerance, every limit held on the 1 kHz samples (the API test checks the same
    solution against Pinocchio, tests/test_collocation_refinement.py)."""
    urdf = Path(__file__).resolve().parent.parent / "examples" / "robots" / "ur5_robot.urdf"
    argv = ["solve", str(urdf), "--q0", "0,-1.57,1.57,0,0,0", "--qT", "1.2,-0.8,0.9,0.6,-0.5,1.0"]
    assert main([*argv, "--T", "2", "--out", str(tmp_path)]) == 0
    m = LINE.search(capsys.readouterr().out)
    assert m and m["status"] == "ok"
    (row,) = _csv(tmp_path)
    assert row["status"] == "ok" and float(row["residual"]) <= 1e-3
    assert float(row["peak_velocity_ratio"]) <= 1.0 + 1e-9
    assert float(row["peak_effort_ratio"]) <= 1.0 + 1e-9
    _, summary = _case(tmp_path)
    assert summary["verdict"]["ok"] and summary["verdict"]["status"] == "ok"
    assert [c["name"] for c in summary["verdict"]["checks"]] == ["converged", "residual", "limits"]


def test_feedforward_and_simulate_lines_say_what_their_numbers_are(tmp_path, capsys):
    """Issue 19: `ocp feedforward` printed "cost 1797.02 feasible", `ocp simulate` "cost 0"."""
    from tests.robots import urdf_path

    ur5 = str(urdf_path("ur5"))
    ff = ["feedforward", ur5, "--tip", "tool0", "--q0", "0,0,0,0,0,0", "--qT", "1,1,1,1,1,1"]
    ff += ["--v-max", "2", "--a-max", "4", "--j-max", "20", "--out", str(tmp_path / "ff")]
    assert main(ff) == 0
    line = capsys.readouterr().out.strip().splitlines()[0]
    m = re.fullmatch(
        r"ok  T ([.\d]+) s  ∫τᵀτ dt ([.\d]+) N²·m²·s  peak effort ([.\d]+), velocity ([.\d]+)"
        r" of limits  → (\S+)/",
        line,
    )
    assert m, line
    folder, summary = _case(tmp_path / "ff")
    assert Path(m[5]) == folder and abs(float(m[1]) - summary["T"]) <= 1e-3 * summary["T"]
    assert 0 < float(m[3]) <= 1 and 0 < float(m[4]) <= 1  # the table holds the UR5's limits
    assert summary["message"] == "the table holds its limits"
    assert summary["cost_unit"] == "N^2*m^2*s"
    sim = ["simulate", "planar_2r", "--q0", "0.3,0", "--duration", "0.5"]
    assert main([*sim, "--out", str(tmp_path / "sim")]) == 0
    line = capsys.readouterr().out.strip().splitlines()[0]
    assert re.fullmatch(r"ok  T 0.5 s  ∫τᵀτ dt 0 N²·m²·s  → \S+/", line), line


def test_solve_writes_its_trajectory_at_the_rate_and_its_nodes_apart(tmp_path):
    """Issue 19: `--rate` without `--feedforward` was ignored and trajectory.csv held only
    the collocation points."""
    import numpy as np

    from ocp.trajectory import Trajectory

    out = tmp_path / "o"
    code = main([*ARGV, "--max-refinements", "0", "--rate", "250", "--out", str(out)])
    assert code in (0, 1)
    folder, summary = _case(out)
    dense, nodes = (Trajectory.load(folder / f"{name}.npz") for name in ("trajectory", "nodes"))
    assert dense.n_samples == 251 and np.allclose(np.diff(dense.t), 1 / 250)  # T = 1 s
    assert nodes.n_samples == 11  # Hermite-Simpson on 5 intervals: 6 nodes, 5 midpoints
    rows = (folder / "trajectory.csv").read_text().strip().splitlines()
    assert len([r for r in rows if not r.startswith("#")]) == 1 + 251  # header and samples
    np.testing.assert_allclose(dense.sample(nodes.t).q, nodes.q, atol=1e-9)  # the same motion


def test_verbose_solve_reports_each_round_quiet_prints_only_the_result(tmp_path, capfd):
    """Issue 19: a long solve printed nothing until it ended."""
    argv = [*ARGV, "--max-refinements", "3"]
    assert main([*argv, "--verbose", "--out", str(tmp_path / "v")]) in (0, 1)
    out, err = capfd.readouterr()
    rounds = re.findall(r"^  round (\d+): (\d+) intervals, \d+ iterations", err, re.M)
    assert rounds and rounds[0] == ("0", "5"), err
    _, summary = _case(tmp_path / "v")
    assert len(rounds) == len(summary["mesh_history"])
    assert "EXIT: Optimal Solution Found." in out  # IPOPT's own iterations
    assert main([*argv, "--quiet", "--out", str(tmp_path / "q")]) in (0, 1)
    out, err = capfd.readouterr()
    assert "round 0" not in err and "EXIT:" not in out
    assert len(out.strip().splitlines()) == 1 and LINE.search(out), out  # the result alone


def test_one_off_solve_writes_plainly_and_a_rerun_overwrites(tmp_path, capsys):
    """Issue 19: one-off commands carried the sweep machinery: resume on by default (a
    rerun of a failed solve was "skipped: already done", exit 1) and a case store."""
    out = tmp_path / "o"
    assert main([*ARGV, "--max-refinements", "0", "--feedforward", "--out", str(out)]) == 1
    assert not (out / "cases").exists() and (out / "table.csv").is_file()
    first = json.loads((out / "summary.json").read_text())
    assert first["status"] == "residual"
    capsys.readouterr()
    assert main([*ARGV, "--out", str(out)]) == 0  # run again, not skipped; now it refines
    lines = capsys.readouterr().out.splitlines()
    assert LINE.fullmatch(lines[0])["folder"] == str(out)
    assert lines[1].startswith("  files: ") and "summary.json" in lines[1]
    assert "summary.csv" in lines[1]
    again = json.loads((out / "summary.json").read_text())
    assert again["status"] == "ok" and again["started"] != first["started"]
    assert not (out / "table.csv").exists()  # the earlier run's table is not this run's
    (row,) = _csv(out)
    assert row["status"] == "ok"
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(
        [*again["files"], "summary.json", "summary.csv"]
    )
