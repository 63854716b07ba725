"""Sweeps: results written as they go, resume after SIGKILL, failures recorded, Dask path."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ocp.experiments import load_spec, run_experiment, validate
from tests.experiments_helpers import planar_2r

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def sweep_spec(Ts, *, N=10, effort=None, name="sweep"):
    solve = {
        "T": 1.0,
        "q0": [-1.5707963267948966, 0.0],
        "qT": [0.0, 0.5],
        "method": "hermite_simpson",
        "N": N,
    }
    if effort is not None:
        solve["limits"] = {"effort": effort}
    return {
        "name": name,
        "model": {"builtin": "planar_2r"},
        "task": {"kind": "solve", "solve": solve},
        "sweep": {"grid": {"task.solve.T": list(Ts)}},
        "outputs": {"plots": ["sweep"], "formats": ["npz"]},
    }


def spec_file(tmp_path: Path, Ts, N=30, plots=("trajectory",), formats=("npz",)) -> Path:
    """A TOML spec (2R swing, verified, a sweep over T) written to ``tmp_path/s.toml``."""
    grid = ", ".join(str(t) for t in Ts)
    path = tmp_path / "s.toml"
    body = f"""T = 1.0
q0 = [-1.5707963267948966, 0.0]
qT = [0.0, 0.5]
N = {N}
verify = true
[sweep]
grid = {{ "task.solve.T" = [{grid}] }}
[outputs]
plots = {json.dumps(list(plots))}
formats = {json.dumps(list(formats))}
"""
    path.write_text(planar_2r("solve", body, head='name = "sweep"\n'))
    return path


def case_dirs(out):
    return sorted(p for p in (Path(out) / "cases").iterdir() if not p.name.startswith("."))


def test_sweep_writes_cases_summary_manifest(tmp_path, monkeypatch):
    from ocp.experiments import cases

    # workers=1 runs here: start from an empty per-process NLP cache, as a fresh worker does
    # (an earlier test in this process may have solved the same structure)
    monkeypatch.setattr(cases, "_SOLUTIONS", {})
    res = run_experiment(sweep_spec([1.0, 1.5, 2.0]), tmp_path / "out", workers=1, progress=False)
    assert res.n_ok == 3 and res.n_failed == 0
    dirs = case_dirs(tmp_path / "out")
    assert len(dirs) == 3
    for d in dirs:
        s = json.loads((d / "summary.json").read_text())
        assert s["status"] == "ok" and s["cost"] > 0 and (d / "trajectory.npz").is_file()
    rows = list(csv.DictReader(open(tmp_path / "out" / "summary.csv")))
    assert [float(r["task.solve.T"]) for r in rows] == [1.0, 1.5, 2.0]
    costs = [float(r["cost"]) for r in rows]
    assert costs[0] > costs[1] > costs[2]  # more time, less torque
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert man["n_cases"] == 3 and "casadi" in man["versions"] and man["python"]
    assert (tmp_path / "out" / "sweep.png").stat().st_size > 1000
    # NLP built once per worker, then re-solved with new parameters
    rebuilt = [json.loads((d / "summary.json").read_text())["rebuilt"] for d in dirs]
    assert sum(rebuilt) == 1
    # rerun: everything skipped
    res2 = run_experiment(sweep_spec([1.0, 1.5, 2.0]), tmp_path / "out", workers=1, progress=False)
    assert res2.n_skipped == 3 and res2.n_ok == 3


def test_infeasible_case_recorded_others_succeed(tmp_path):
    spec = sweep_spec([0.05, 1.5, 2.0], effort=15.0)
    res = run_experiment(spec, tmp_path / "out", workers=1, progress=False)
    status = {r["parameters"]["task.solve.T"]: r for r in res.rows}
    assert status[0.05]["status"] != "ok" and status[0.05]["message"]
    assert status[1.5]["status"] == "ok" and status[2.0]["status"] == "ok"
    assert res.n_failed == 1


def test_cli_exit_code_1_on_failed_case(tmp_path):

    text = """
name = "inf"
[model]
builtin = "planar_2r"
[task]
kind = "solve"
[task.solve]
T = 1.0
q0 = [-1.5707963267948966, 0.0]
qT = [0.0, 0.5]
N = 10
limits = { effort = 15.0 }
[sweep]
grid = { "task.solve.T" = [0.05, 1.5] }
"""
    p = tmp_path / "inf.toml"
    p.write_text(text)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "ocp",
            "run",
            str(p),
            "--out",
            str(tmp_path / "o"),
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 1, r.stdout + r.stderr
    assert "1 failed" in r.stdout and "failed" in r.stderr


@pytest.mark.slow
def test_sigkill_then_resume(tmp_path):
    Ts = [1.0 + 0.1 * i for i in range(8)]
    spec_path = spec_file(tmp_path, Ts, plots=("trajectory", "arm"), formats=("npz", "csv"))
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "ocp",
        "run",
        str(spec_path),
        "--out",
        str(out),
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.time() + 240
    while time.time() < deadline:
        if (out / "cases").is_dir() and len(case_dirs(out)) >= 2:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = {d.name: (d / "summary.json").stat().st_mtime_ns for d in case_dirs(out)}
    assert 2 <= len(done_before) < len(Ts)
    for d in case_dirs(out):  # every case folder present is complete
        s = json.loads((d / "summary.json").read_text())
        assert (
            s["status"] == "ok" and (d / "trajectory.npz").is_file() and (d / "arm.png").is_file()
        )
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    dirs = case_dirs(out)
    assert len(dirs) == len(Ts)
    ids = [json.loads((d / "summary.json").read_text())["case_id"] for d in dirs]
    assert sorted(ids) == sorted(set(ids)) == sorted(d.name for d in dirs)
    for name, mtime in done_before.items():  # completed cases were not redone
        assert (out / "cases" / name / "summary.json").stat().st_mtime_ns == mtime
    assert not list((out / "cases").glob(".staging-*"))
    man = json.loads((out / "manifest.json").read_text())
    assert man["n_skipped"] == len(done_before) and man["n_ok"] == len(Ts)


@pytest.mark.slow
def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        res = run_experiment(
            sweep_spec([1.0, 1.2, 1.4, 1.6]),
            tmp_path / "out",
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    assert res.n_ok == 4
    assert len(case_dirs(tmp_path / "out")) == 4
    pids = {r["worker_pid"] for r in res.rows}
    assert os.getpid() not in pids


def _reduced(path, **changes):
    spec = load_spec(path)
    data = spec.data
    for dotted, value in changes.items():
        node = data
        parts = dotted.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = value
    return validate(json.loads(json.dumps(data)), str(path), path.parent)


@pytest.mark.slow
def test_example_payload_sweep_reduced(tmp_path):
    spec = _reduced(
        EXAMPLES / "payload_sweep_panda.toml",
        **{"sweep.grid": {"model.payload_mass": [0.0, 2.0]}, "task.solve.N": 20},
    )
    res = run_experiment(spec, tmp_path / "out", workers=2, progress=False)
    assert res.n_ok == 2, [r["message"] for r in res.rows]
    c = {r["parameters"]["model.payload_mass"]: r["cost"] for r in res.rows}
    assert c[2.0] > c[0.0]  # a heavier payload needs more torque


def test_example_horizon_sweep_reduced(tmp_path):
    spec = _reduced(
        EXAMPLES / "horizon_sweep_2r.toml",
        **{"sweep.grid": {"task.solve.T": [0.8, 1.5, 2.2, 3.0]}, "task.solve.N": 30},
    )
    res = run_experiment(spec, tmp_path / "out", workers=2, progress=False)
    assert res.n_ok == 4
    # The arm may wait hanging down at no cost, so more time never costs more.
    cost = [r["cost"] for r in sorted(res.rows, key=lambda r: r["parameters"]["task.solve.T"])]
    assert all(a > b for a, b in zip(cost, cost[1:])), cost


@pytest.mark.slow
def test_example_ur5_feedforward(tmp_path):
    spec = _reduced(EXAMPLES / "ur5_feedforward.toml", **{"task.feedforward.rate": 200.0})
    res = run_experiment(spec, tmp_path / "out", workers=1, progress=False)
    assert res.n_ok == 1, res.rows[0]["message"]
    (d,) = case_dirs(tmp_path / "out")
    for f in ("table.csv", "table.npz", "table.h", "terms.png", "summary.json"):
        assert (d / f).is_file(), f


def test_default_experiment_cli(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "ocp", "run", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    (d,) = case_dirs(tmp_path / "o")
    for f in (
        "trajectory.png",
        "arm.png",
        "terms.png",
        "table.csv",
        "table.h",
        "trajectory.npz",
        "summary.json",
    ):
        assert (d / f).is_file(), f
    s = json.loads((d / "summary.json").read_text())
    assert s["status"] == "ok" and s["feedforward"]["ok"] is True
