"""examples/ur5_feedforward.py runs as a script into a temporary folder and writes a UR5
feedforward table as CSV, .npz and a C header that compiles, plus the torque-term plot."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ocp.tables.torque_table import TERMS, TorqueTable

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ur5_ff")
    res = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "ur5_feedforward.py"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=out,  # the example needs nothing from the working directory
        check=False,
    )
    assert res.returncode == 0, res.stderr
    return out, res.stdout


def test_writes_table_files_and_plot(run):
    out, stdout = run
    for name in (
        "ur5_feedforward.csv",
        "ur5_feedforward.npz",
        "ur5_feedforward.h",
        "ur5_torque_terms.png",
        "ur5_path_velocity.png",
    ):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert (out / "ur5_torque_terms.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "all joints within their limits" in stdout
    # uniform and retimed side by side; the retimed one is exported, and faster
    rows = {
        ln.split()[0]: ln.split()[1:]
        for ln in stdout.splitlines()
        if ln.strip().split()[:1] in (["reference"], ["uniform"], ["retimed"])
        and len(ln.split()) == 4
    }
    assert set(rows) == {"reference", "uniform", "retimed"}
    assert float(rows["retimed"][0]) < float(rows["uniform"][0])
    assert max(float(x) for x in rows["retimed"][1:]) <= 1.0 < float(rows["reference"][1])
    assert "tracking error (computed_torque)" in stdout and "2 kg payload" in stdout


def test_csv_matches_npz_and_carries_metadata(run):
    out, _ = run
    table = TorqueTable.load(out / "ur5_feedforward.npz")
    tr = table.trajectory
    assert tr.n_dof == 6 and tr.joint_names[0] == "shoulder_pan_joint"
    assert np.allclose(np.diff(tr.t), 1e-3, rtol=1e-9)  # retimed discrete: uniform 1 kHz
    assert tr.meta["source"] == "feedforward" and tr.meta["reference_source"] == "retime"
    assert np.abs(sum(tr.extra[k] for k in TERMS) - tr.tau).max() <= 1e-12
    assert table.check().ok
    lines = (out / "ur5_feedforward.csv").read_text().splitlines()
    meta = json.loads(lines[0][2:])
    assert meta["model"] == table.metadata["model"] and meta["model_digest"]
    assert meta["rate"] == 1000.0 and meta["package_version"]
    assert meta["limits"]["effort"][:3] == [60.0, 60.0, 60.0]  # 40 % of the URDF's
    header = lines[1].split(",")
    data = np.loadtxt(out / "ur5_feedforward.csv", delimiter=",", skiprows=2)
    col = header.index("tau[shoulder_lift_joint] [N*m]")
    assert np.array_equal(data[:, col], tr.tau[:, 1])
    assert "tau_gravity[elbow_joint] [N*m]" in header


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_c_header_compiles(run, tmp_path):
    out, _ = run
    src = tmp_path / "use.c"
    src.write_text(
        '#include "ur5_feedforward.h"\n'
        "double last_tau(int j) { return ur5_ff_tau[UR5_FF_N_SAMPLES - 1][j]; }\n"
        "int dof(void) { return UR5_FF_DOF + 0 * (int)ur5_ff_rate_hz; }\n"
    )
    res = subprocess.run(
        ["cc", "-c", "-Wall", "-Werror", "-I", str(out), str(src), "-o", str(tmp_path / "use.o")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    text = (out / "ur5_feedforward.h").read_text()
    assert "#define UR5_FF_DOF 6" in text and "#define UR5_FF_RATE_HZ 1000.0" in text
    assert "static const int ur5_ff_uniform = 1;" in text
