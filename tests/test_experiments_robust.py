"""Sweeps that meet trouble: reproducible results whatever the schedule, workers that die,
a parent killed with SIGKILL, Ctrl-C, edited URDFs, retries, shared output folders."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import ocp.experiments.executors as ex
from ocp.experiments import case_id, run_experiment, validate

from .test_experiments import case_dirs, spec_file, sweep_spec

ROBOTS = Path(__file__).resolve().parent.parent / "examples" / "robots"


def costs(res) -> dict:
    return {r["parameters"]["task.solve.T"]: r["cost"] for r in res.rows}


def test_case_result_does_not_depend_on_the_schedule(tmp_path):
    """A case's result is a function of the case: the same in a serial sweep, a parallel
    one and alone (review: warm starts from a worker's previous case changed it)."""
    Ts = [1.0, 1.3, 1.6, 1.9, 2.2, 2.5]
    serial = costs(run_experiment(sweep_spec(Ts), tmp_path / "w1", workers=1, progress=False))
    parallel = costs(run_experiment(sweep_spec(Ts), tmp_path / "w2", workers=2, progress=False))
    backwards = costs(
        run_experiment(sweep_spec(Ts[::-1]), tmp_path / "rev", workers=1, progress=False)
    )
    alone = costs(run_experiment(sweep_spec([1.9]), tmp_path / "one", workers=1, progress=False))
    assert serial == parallel == backwards  # bit for bit
    assert alone[1.9] == serial[1.9]


def _die_on(target_T: float, flag: Path | None = None):
    """A run_case that SIGKILLs its own process on the case with T = target_T (once, if
    ``flag`` is given: a transient death)."""
    real = ex.run_case

    def run_case(task):
        if task.resolved["task"]["solve"]["T"] == target_T and (flag is None or not flag.exists()):
            if flag is not None:
                flag.write_text("died once")
            os.kill(os.getpid(), signal.SIGKILL)
        return real(task)

    return run_case


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers inherit the patch")
def test_a_case_that_kills_its_worker_is_recorded_and_the_sweep_carries_on(tmp_path, monkeypatch):
    monkeypatch.setattr(ex, "run_case", _die_on(1.4))
    Ts = [1.0, 1.2, 1.4, 1.6, 1.8]
    res = run_experiment(sweep_spec(Ts), tmp_path / "out", workers=2, progress=False)
    by_T = {r["parameters"]["task.solve.T"]: r for r in res.rows}
    assert len(res.rows) == 5 and res.n_failed == 1
    assert by_T[1.4]["status"] == "error"
    assert "worker process died" in by_T[1.4]["message"] and "SIGKILL" in by_T[1.4]["message"]
    assert all(by_T[T]["status"] == "ok" for T in Ts if T != 1.4)
    assert len(case_dirs(tmp_path / "out")) == 5
    assert not list((tmp_path / "out" / "cases").glob(".staging-*"))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forked workers inherit the patch")
def test_a_worker_killed_once_loses_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(ex, "run_case", _die_on(1.2, flag=tmp_path / "flag"))
    Ts = [1.0, 1.2, 1.4, 1.6]
    res = run_experiment(sweep_spec(Ts), tmp_path / "out", workers=2, progress=False)
    assert (tmp_path / "flag").exists()  # a worker did die
    assert res.n_ok == 4 and res.n_failed == 0
    serial = costs(run_experiment(sweep_spec(Ts), tmp_path / "ref", workers=1, progress=False))
    assert costs(res) == serial


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _start(spec: Path, out: Path, workers: int) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "ocp", "run", str(spec), "--out", str(out)]
    return subprocess.Popen(
        [*cmd, "--workers", str(workers)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_cases(out: Path, n: int, proc, timeout=240) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if (out / "cases").is_dir() and len(case_dirs(out)) >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} cases finished")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_die_with_a_killed_parent(tmp_path):
    out = tmp_path / "out"
    proc = _start(spec_file(tmp_path, [1.0 + 0.1 * i for i in range(12)]), out, 2)
    _wait_for_cases(out, 1, proc)
    workers = _children(proc.pid)
    assert len(workers) >= 2
    proc.kill()
    proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers), "orphaned workers keep running"


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_keeps_finished_cases_and_writes_the_summary(tmp_path, sig, code):
    out = tmp_path / "out"
    proc = _start(spec_file(tmp_path, [1.0 + 0.1 * i for i in range(12)]), out, 2)
    _wait_for_cases(out, 2, proc)
    workers = _children(proc.pid)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stdout + stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert len(rows) == len(case_dirs(out)) >= 2
    assert json.loads((out / "manifest.json").read_text())["interrupted"] is True
    time.sleep(0.5)
    assert not any(_alive(w) for w in workers)


def _pendulum_urdf(mass: float) -> str:
    return f"""<robot name="p">
  <link name="base"/>
  <link name="arm"><inertial><origin xyz="0 0 -0.5"/><mass value="{mass}"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="100" velocity="10"/></joint>
</robot>"""


def _urdf_spec(path: Path) -> dict:
    return validate(
        {
            "name": "u",
            "model": {"urdf": str(path)},
            "task": {"kind": "solve", "solve": {"T": 1.0, "q0": [0.0], "qT": [1.0], "N": 10}},
            "outputs": {"plots": [], "formats": ["npz"]},
        },
        "<test>",
    )


def test_editing_the_urdf_changes_the_case_moving_it_does_not(tmp_path):
    a = tmp_path / "a" / "p.urdf"
    a.parent.mkdir()
    a.write_text(_pendulum_urdf(1.0))
    first = run_experiment(_urdf_spec(a), tmp_path / "out", workers=1, progress=False)
    a.write_text(_pendulum_urdf(5.0))
    second = run_experiment(_urdf_spec(a), tmp_path / "out", workers=1, progress=False)
    assert second.n_skipped == 0 and len(case_dirs(tmp_path / "out")) == 2
    assert second.rows[0]["cost"] > 4 * first.rows[0]["cost"]  # the heavier arm
    b = tmp_path / "b" / "moved.urdf"
    b.parent.mkdir()
    b.write_text(a.read_text())
    moved = run_experiment(_urdf_spec(b), tmp_path / "out", workers=1, progress=False)
    assert moved.n_skipped == 1
    [(_, ra)], [(_, rb)] = list(_urdf_spec(a).cases()), list(_urdf_spec(b).cases())
    assert case_id(ra) == case_id(rb)


def test_retry_failed_reruns_only_the_failed_cases(tmp_path):
    spec = sweep_spec([0.05, 1.5], effort=15.0)
    first = run_experiment(spec, tmp_path / "out", workers=1, progress=False)
    assert first.n_failed == 1
    again = run_experiment(spec, tmp_path / "out", workers=1, progress=False)
    assert again.n_skipped == 2
    retried = run_experiment(spec, tmp_path / "out", workers=1, progress=False, retry_failed=True)
    assert retried.n_skipped == 1 and retried.n_failed == 1


def test_failed_case_has_no_cost_but_keeps_its_last_iterate(tmp_path):
    res = run_experiment(
        sweep_spec([0.05, 1.5], effort=15.0), tmp_path / "o", workers=1, progress=False
    )
    failed = next(r for r in res.rows if r["status"] != "ok")
    assert failed["cost"] is None and "last_iterate_cost" in failed
    rows = list(csv.DictReader(open(tmp_path / "o" / "summary.csv")))
    assert {r["task.solve.T"]: r["cost"] for r in rows}["0.05"] == ""
    assert "rebuilt" in rows[0] and "worker_pid" in rows[0]


def test_a_second_spec_in_the_same_folder_labels_cases_by_its_own_sweep(tmp_path):
    a = sweep_spec([1.0, 1.5], name="a")
    run_experiment(a, tmp_path / "out", workers=1, progress=False)
    assert (tmp_path / "out" / "sweep.png").exists()
    b = sweep_spec([1.0], name="b")  # the same case, no sweep plot (one case)
    b["sweep"] = {"grid": {"task.solve.N": [10]}}
    res = run_experiment(b, tmp_path / "out", workers=1, progress=False)
    assert res.n_skipped == 1
    assert res.rows[0]["parameters"] == {"task.solve.N": 10}
    assert not (tmp_path / "out" / "sweep.png").exists()  # a's plot would mislead


def test_output_folder_that_cannot_be_made_is_a_value_error(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    with pytest.raises(ValueError, match="out_dir .*afile.*cannot create"):
        run_experiment(sweep_spec([1.0]), f, workers=1, progress=False)


def test_simulate_holds_the_reference_after_it_ends(tmp_path):
    base = {
        "name": "hold",
        "model": {"builtin": "planar_2r"},
        "task": {
            "kind": "simulate",
            "simulate": {
                "q0": [-1.0, 0.5],
                "duration": 3.0,
                "rate": 100.0,
                "controller": {"type": "computed_torque", "Kp": 100.0, "Kd": 20.0},
                "reference": {"qT": [0.0, 0.5]},
            },
        },
        "outputs": {"plots": [], "formats": ["npz"]},
    }
    res = run_experiment(base, tmp_path / "a", workers=1, progress=False)
    assert res.n_ok == 1, res.rows[0]["message"]
    from ocp.trajectory import Trajectory

    sim = Trajectory.load(case_dirs(tmp_path / "a")[0] / "trajectory.npz")
    assert sim.duration == pytest.approx(3.0)
    assert abs(sim.q[-1] - [0.0, 0.5]).max() < 1e-6  # tracked, then held the set-point
    del base["task"]["simulate"]["reference"]  # no reference: hold q0
    res = run_experiment(base, tmp_path / "b", workers=1, progress=False)
    assert res.n_ok == 1, res.rows[0]["message"]


def test_results_get_the_permissions_of_ordinary_files(tmp_path):
    run_experiment(sweep_spec([1.0, 1.5]), tmp_path / "out", workers=1, progress=False)
    plain = tmp_path / "plain"
    plain.write_text("x")
    mode = plain.stat().st_mode & 0o777
    for name in ("summary.csv", "manifest.json"):
        assert (tmp_path / "out" / name).stat().st_mode & 0o777 == mode, name
    for f in case_dirs(tmp_path / "out")[0].iterdir():
        assert f.stat().st_mode & 0o777 == mode, f.name


def test_unreachable_scheduler_is_a_value_error(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")

    def refuse(address, timeout=None, **kw):
        raise OSError(f"Timed out trying to connect to {address} after {timeout}")

    monkeypatch.setattr(distributed, "Client", refuse)
    spec = sweep_spec([1.0, 1.5])
    with pytest.raises(ValueError, match="tcp://127.0.0.1:1: cannot connect to a Dask scheduler"):
        run_experiment(
            spec,
            tmp_path / "o",
            scheduler="tcp://127.0.0.1:1",
            scheduler_timeout=1.0,
            progress=False,
        )


def test_free_sweep_values_are_labelled_free(tmp_path):
    spec = sweep_spec([1.5])
    spec["sweep"] = {"grid": {"task.solve.qT.1": ["free", 0.3]}}
    res = run_experiment(spec, tmp_path / "o", workers=1, progress=False)
    assert sorted(str(r["parameters"]["task.solve.qT.1"]) for r in res.rows) == ["0.3", "free"]
    rows = list(csv.DictReader(open(tmp_path / "o" / "summary.csv")))
    assert sorted(r["task.solve.qT.1"] for r in rows) == ["0.3", "free"]
    free = next(r for r in res.rows if r["parameters"]["task.solve.qT.1"] == "free")
    assert free["spec"]["task"]["solve"]["qT"][1] is None  # the case itself is free


def test_a_damaged_case_folder_is_run_again(tmp_path):
    spec = sweep_spec([1.0, 1.5, 2.0])
    spec["outputs"]["plots"] = ["trajectory"]
    run_experiment(spec, tmp_path / "o", workers=1, progress=False)
    a, b, c = case_dirs(tmp_path / "o")
    (a / "summary.json").write_text("{bad")
    (b / "trajectory.png").unlink()
    res = run_experiment(spec, tmp_path / "o", workers=1, progress=False)
    assert res.n_skipped == 1 and res.n_ok == 3
    assert (b / "trajectory.png").is_file() and json.loads((a / "summary.json").read_text())
    assert "trajectory.npz" in json.loads((c / "summary.json").read_text())["files"]
