"""Sweeps under faults (issue 15): damaged case folders, a full disk, a second run on the
same folder, a scheduler that is not Dask or dies mid-sweep, repeated SIGTERMs."""

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ocp.experiments import report, run_experiment, store
from ocp.experiments.cli import main

from .test_experiments import case_dirs, sweep_spec


@pytest.mark.parametrize(
    "damage",
    [
        {"files": 5},
        {"files": [1]},
        {"files": [None]},
        {"files": ["../../elsewhere"]},
        {"status": {"ok": True}},
        {"status": None},
    ],
    ids=["files-int", "files-[1]", "files-[null]", "files-outside", "status-dict", "status-null"],
)
def test_a_damaged_case_summary_is_run_again(tmp_path, damage):
    spec = sweep_spec([1.0, 1.5])
    run_experiment(spec, tmp_path / "o", workers=1, progress=False)
    a, b = case_dirs(tmp_path / "o")
    summary = json.loads((a / "summary.json").read_text())
    (a / "summary.json").write_text(json.dumps({**summary, **damage}))
    res = run_experiment(spec, tmp_path / "o", workers=1, progress=False)
    assert res.n_skipped == 1 and res.n_ok == 2
    assert json.loads((a / "summary.json").read_text())["status"] == "ok"


def test_a_garbage_file_in_a_done_case_is_run_again(tmp_path):
    spec = sweep_spec([1.0, 1.5])
    run_experiment(spec, tmp_path / "o", workers=1, progress=False)
    a, b = case_dirs(tmp_path / "o")
    npz = a / "trajectory.npz"
    good = npz.read_bytes()
    npz.write_bytes(b"\0" * len(good))  # same size, garbage content
    summary = json.loads((a / "summary.json").read_text())
    assert summary["file_sizes"]["trajectory.npz"] == len(good)
    assert len(summary["file_sha256"]["trajectory.npz"]) == 64
    res = run_experiment(spec, tmp_path / "o", workers=1, progress=False)
    assert res.n_skipped == 1 and res.n_ok == 2
    assert npz.read_bytes() == good


def _enospc(*_a, **_k):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _run_cli(spec: dict, out: Path, *args) -> int:
    path = out.parent / f"{spec['name']}.json.toml"
    path.write_text(_toml(spec))
    return main(["run", str(path), "--out", str(out), "--workers", "1", *args])


def _toml(spec: dict) -> str:
    from ocp.experiments import toml_key, toml_value

    lines = [f"name = {toml_value(spec['name'])}"]

    def table(prefix, d):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
        lines.append(f"[{prefix}]")
        # lists as JSON (TOML reads it; toml_value shortens long lists for messages)
        lines.extend(
            f"{toml_key(k)} = {json.dumps(v) if isinstance(v, list) else toml_value(v)}"
            for k, v in scalars.items()
        )
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{toml_key(k)}", v)

    for section in ("model", "task", "sweep", "outputs"):
        table(section, spec[section])
    return "\n".join(lines) + "\n"


def test_a_full_disk_exits_1_naming_the_path_and_the_first_error_wins(
    tmp_path, monkeypatch, capsys
):
    real_open = open
    calls = {"n": 0}

    def full_after_one_case(path, mode="r", *a, **k):
        if "w" in mode and Path(path).name == "trajectory.npz":
            calls["n"] += 1
            if calls["n"] > 1:
                _enospc()
        return real_open(path, mode, *a, **k)

    monkeypatch.setattr(store, "open", full_after_one_case, raising=False)
    real_write = report.atomic_write_text

    def summary_csv_full(path, text):
        if Path(path).name == "summary.csv":
            _enospc()
        real_write(path, text)

    monkeypatch.setattr(report, "atomic_write_text", summary_csv_full)
    out = tmp_path / "out"
    code = _run_cli(sweep_spec([1.0, 1.5, 2.0]), out)
    err = capsys.readouterr().err
    assert code == 1, err
    assert "Traceback" not in err and "No space left on device" in err, err
    assert str(out / "cases") in err and "trajectory.npz" in err, err
    assert "summary.csv" not in err.splitlines()[0], err  # the first error wins
    assert len(case_dirs(out)) == 1  # what could be written was
    assert not list((out / "cases").glob(".staging-*"))
    assert json.loads((out / "manifest.json").read_text())["n_ok"] == 1
    monkeypatch.undo()  # the disk has room again: a rerun finishes the sweep
    assert _run_cli(sweep_spec([1.0, 1.5, 2.0]), out) == 0
    assert len(case_dirs(out)) == 3


def test_unwritable_scratch_space_is_reported_before_any_case_runs(tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("TMPDIR", str(blocker / "tmp"))
    out = tmp_path / "out"
    code = _run_cli(sweep_spec([1.0, 1.5]), out)
    err = capsys.readouterr().err
    assert code == 1, err
    assert "Traceback" not in err and "TMPDIR" in err and str(blocker / "tmp") in err, err
    assert not (out / "cases").exists() or not case_dirs(out)


def _ocp_run(spec_path: Path, out: Path, *args) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ocp", "run", str(spec_path), "--out", str(out), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _spec_path(tmp_path: Path, Ts) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(_toml(sweep_spec(Ts)))
    return path


def _hold_lock(out: Path):
    """Take the output folder's lock as a live run would (the lock file is ``.lock``)."""
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    fh = open(out / ".lock", "a+")
    fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    fh.seek(0)
    fh.truncate()
    fh.write(str(os.getpid()))
    fh.flush()
    return fh


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="flock")
def test_a_second_run_on_a_locked_folder_waits_or_refuses(tmp_path):
    out = tmp_path / "out"
    spec = _spec_path(tmp_path, [1.0, 1.5])
    holder = _hold_lock(out)
    refused = subprocess.run(
        [sys.executable, "-m", "ocp", "run", str(spec), "--out", str(out), "--no-wait"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert refused.returncode == 1, refused.stderr
    assert "Traceback" not in refused.stderr
    assert f"--out {out}" in refused.stderr and str(os.getpid()) in refused.stderr
    assert "--no-wait" in refused.stderr
    waiting = _ocp_run(spec, out, "--workers", "1")
    first = waiting.stderr.readline()  # blocks until the message, or the end of the run
    time.sleep(0.5)
    assert waiting.poll() is None, first  # it waits ...
    assert "waiting" in first and str(os.getpid()) in first and f"--out {out}" in first
    assert not (out / "cases").is_dir() or not case_dirs(out)  # ... and does no work
    holder.close()  # the first run ends
    stdout, stderr = waiting.communicate(timeout=120)
    assert waiting.returncode == 0, stderr
    assert len(case_dirs(out)) == 2


def test_staging_folders_of_a_live_run_are_kept(tmp_path):
    cases = tmp_path / "o" / "cases"
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    live = cases / f".staging-0123456789ab-{os.getpid()}-abcdef"
    dead = cases / f".staging-0123456789ab-{gone.pid}-abcdef"
    dead_trash = cases / f".trash-0123456789ab-{gone.pid}-abcdef"
    for d in (live, dead, dead_trash):
        d.mkdir(parents=True)
    run_experiment(sweep_spec([1.0]), tmp_path / "o", workers=1, progress=False)
    assert live.is_dir() and not dead.exists() and not dead_trash.exists()


def test_a_scheduler_port_that_is_not_a_number_is_a_clean_error(tmp_path, capsys):
    code = _run_cli(sweep_spec([1.0]), tmp_path / "out", "--scheduler", "tcp://127.0.0.1:notaport")
    err = capsys.readouterr().err
    assert code == 2, err
    assert "--scheduler tcp://127.0.0.1:notaport" in err and "port" in err, err
    assert "invalid literal" not in err and "Traceback" not in err, err


def test_a_scheduler_that_accepts_tcp_but_is_not_dask_times_out(tmp_path):
    pytest.importorskip("distributed")
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    accepted = []

    def accept():  # accept and say nothing, as a service that is not Dask might
        while True:
            try:
                accepted.append(server.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    try:  # a hang is a TimeoutExpired (the limit is a guard, far above the 2 s asked)
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "ocp",
                "run",
                str(_spec_path(tmp_path, [1.0])),
                "--out",
                str(tmp_path / "out"),
                "--scheduler",
                address,
                "--scheduler-timeout",
                "2",
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    finally:
        server.close()
    assert r.returncode == 2, r.stderr
    assert f"--scheduler {address}" in r.stderr and "2 s" in r.stderr, r.stderr
    assert "--scheduler-timeout" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert accepted  # it did connect


def _dask(tmp_path: Path, *args) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "distributed.cli." + args[0], *args[1:]],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals")
def test_a_dying_scheduler_is_not_a_case_result(tmp_path):
    """The scheduler of a loopback-only cluster is killed mid-sweep: the cases it had not
    finished stay not done, the run ends with a message and exit 1, a rerun runs them."""
    pytest.importorskip("distributed")
    info = tmp_path / "scheduler.json"
    scheduler = _dask(
        tmp_path, "dask_scheduler", "--host", "127.0.0.1", "--port", "0",
        "--no-dashboard", "--scheduler-file", str(info),
    )  # fmt: skip
    worker = None
    try:
        deadline = time.time() + 60
        while not info.exists() and time.time() < deadline:
            time.sleep(0.1)
        worker = _dask(
            tmp_path, "dask_worker", "--scheduler-file", str(info), "--nthreads", "1",
            "--nworkers", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
        )  # fmt: skip
        address = json.loads(info.read_text())["address"]
        Ts = [1.0 + 0.1 * i for i in range(12)]
        spec, out = _spec_path(tmp_path, Ts), tmp_path / "out"
        proc = _ocp_run(spec, out, "--scheduler", address, "--scheduler-timeout", "5")
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            if (out / "cases").is_dir() and case_dirs(out):
                break
            time.sleep(0.02)
        scheduler.kill()
        scheduler.wait()
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        for p in (scheduler, worker):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    assert proc.returncode == 1, stdout + stderr
    assert "Traceback" not in stderr
    assert f"--scheduler {address}" in stderr and "lost" in stderr, stderr
    done = case_dirs(out)
    assert 1 <= len(done) < len(Ts)
    statuses = [json.loads((d / "summary.json").read_text())["status"] for d in done]
    assert statuses == ["ok"] * len(done)  # no case is recorded as the scheduler's failure
    res = run_experiment(sweep_spec(Ts), out, workers=2, progress=False)
    assert res.n_skipped == len(done) and res.n_ok == len(Ts)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals")
@pytest.mark.parametrize("delay", [1.5, 2.5, 3.5])
def test_two_sigterms_in_a_row_print_no_traceback(tmp_path, delay):
    spec = sweep_spec([1.0])
    spec["sweep"] = {"grid": {"task.solve.T": [round(1.0 + 0.001 * i, 4) for i in range(3000)]}}
    path = tmp_path / "big.toml"
    path.write_text(_toml(spec))
    proc = _ocp_run(path, tmp_path / "out", "--workers", "1")
    time.sleep(delay)  # importing, then validating the 3000 cases
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr, stderr


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals")
def test_sigterm_swallowed_by_native_code_still_stops_an_in_process_run(monkeypatch):
    """CasADi's IPOPT callback catches the KeyboardInterrupt that the SIGTERM handler
    raises, stops "on request" and returns: the run must stop anyway, with that case not
    recorded (before: the sweep went on case after case, and the case was a failure)."""
    from ocp.experiments import cli, executors

    def swallowing_case(task):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler raises here
        except KeyboardInterrupt:  # what the solver's callback does
            pass
        return ("outcome of", task)

    monkeypatch.setattr(executors, "run_case", swallowing_case)
    monkeypatch.setattr(executors, "STOPS", [])
    old = signal.signal(signal.SIGTERM, cli._on_sigterm)
    got = []
    try:
        with pytest.raises(cli.Terminated):
            for outcome in executors._iter_local(["a", "b", "c"], 1):
                got.append(outcome)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert got == []
