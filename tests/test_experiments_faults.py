"""Sweeps under faults (issue 15): damaged case folders, a full disk, a second run on the
same folder, a scheduler that is not Dask or dies mid-sweep, repeated SIGTERMs."""

import errno
import json
import os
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
        lines.extend(f"{toml_key(k)} = {toml_value(v)}" for k, v in scalars.items())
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
