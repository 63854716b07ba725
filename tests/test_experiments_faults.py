"""Sweeps under faults (issue 15): damaged case folders, a full disk, a second run on the
same folder, a scheduler that is not Dask or dies mid-sweep, repeated SIGTERMs."""

import json

import pytest

from ocp.experiments import run_experiment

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
