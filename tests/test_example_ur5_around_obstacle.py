"""examples/ur5_around_obstacle.py: the UR5 carries its tool at a fixed orientation past a
ball on a table; its 1 kHz samples clear the ball, the table and the other links by the
margin, measured with Pinocchio's FK of the same URDF, and its feedforward table holds
the limits."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_around_obstacle.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("ur5_around_obstacle", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def run(example, tmp_path_factory):
    return example.main(["--out", str(tmp_path_factory.mktemp("ur5_obstacle"))])


def test_dense_clearance_by_pinocchio(example, run):
    """Every link sphere clears the ball and the table by the margin on every 1 kHz
    sample, and the non-adjacent links clear each other, by Pinocchio's frame placements;
    the tool keeps its rotation within TILT degrees."""
    model = pin.buildModelFromUrdf(str(example.DEFAULT_URDF))
    data = model.createData()
    q = run["dense"].q
    assert np.allclose(np.diff(run["dense"].t), 1e-3)
    geo = example.GEOMETRY
    links = list(geo)
    ids = {link: model.getFrameId(link) for link in links}
    tool = model.getFrameId("tool0")
    centres = {link: np.zeros((len(q), len(geo[link]), 3)) for link in links}
    R0 = None
    tilt = 0.0
    for m, qm in enumerate(q):
        pin.framesForwardKinematics(model, data, qm)
        for link in links:
            for k, (c, _) in enumerate(geo[link]):
                centres[link][m, k] = data.oMf[ids[link]].act(np.asarray(c, dtype=float))
        R = data.oMf[tool].rotation
        R0 = R.copy() if R0 is None else R0
        tilt = max(tilt, float(np.max(np.abs(pin.log3(R @ R0.T)))))
    ball, margin = example.BALL, example.MARGIN
    radii = {link: np.array([r for _, r in geo[link]]) for link in links}
    for link in links:
        to_ball = np.linalg.norm(centres[link] - ball.center, axis=2) - ball.radius - radii[link]
        to_table = centres[link][..., 2] - radii[link]
        assert to_ball.min() >= margin - 1e-6, link
        assert to_table.min() >= margin - 1e-6, link
    for i, a in enumerate(links):
        for b in links[i + 2 :]:
            gap = np.linalg.norm(centres[a][:, :, None] - centres[b][:, None, :], axis=3)
            gap -= radii[a][:, None] + radii[b][None, :]
            assert gap.min() >= margin - 1e-6, (a, b)
    assert tilt <= np.radians(example.TILT) + 1e-6
    # the straight joint-space line from start to end would have hit the ball
    s = np.linspace(0.0, 1.0, 101)[:, None]
    line = q[0] + s * (q[-1] - q[0])
    hit = np.inf
    for qm in line:
        pin.framesForwardKinematics(model, data, qm)
        for link in links:
            for c, r in geo[link]:
                x = data.oMf[ids[link]].act(np.asarray(c, dtype=float))
                hit = min(hit, np.linalg.norm(x - ball.center) - ball.radius - r)
    assert hit < 0.0


def test_verdict_table_and_files(run):
    sol = run["solution"]
    assert sol.verdict.ok, sol.verdict
    assert sol.mesh_history[0].violations > 0  # broken between the first mesh's nodes
    assert run["table"].check().ok
    for path in run["files"].values():
        assert Path(path).is_file() and Path(path).stat().st_size > 0
    assert Path(run["files"]["arm"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert run["clearance"].min() >= 0.01 - 1e-6
