"""Specs with frame targets, obstacles and collision geometry: the schema, sweeps over an
obstacle's position, the adapter's Problem, and errors at their spec key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ocp
from ocp.experiments import case_id, load_spec
from ocp.experiments.adapter import build_dynamics, build_problem
from ocp.experiments.cases import _solve_structure_key
from tests.experiments_helpers import SOLVE, write

pytestmark = pytest.mark.usefixtures("no_work")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ur5_around_obstacle.toml"

SOLVE_2R = SOLVE.replace("qT = [0.5, 0.5]", 'qT = ["free", "free"]')
TARGET = """
[[task.solve.targets]]
frame = "tool"
position = [1.2, 1.0, 0.0]
"""
BALL = """
[[task.solve.obstacles]]
kind = "sphere"
center = [1.9, 0.3, 0.0]
size = 0.2
"""
GEOMETRY = """
[task.solve.collisions]
margin = 0.01
geometry = { link2 = [[1.0, 0.0, 0.0, 0.05]] }
"""


def test_the_example_spec_sweeps_the_ball_and_builds_its_problem():
    spec = load_spec(EXAMPLE)
    cases = spec.cases()
    assert [o["task.solve.obstacles.0.center.1"] for o, _ in cases] == [0.15, 0.19]
    assert len({case_id(r) for _, r in cases}) == 2
    keys = {_solve_structure_key(r["model"], r["task"]["solve"]) for _, r in cases}
    assert len(keys) == 1  # the ball's numbers are NLP parameters: one NLP for the sweep
    _, resolved = cases[0]
    o = resolved["task"]["solve"]
    assert o["obstacles"][0]["center"] == [0.5, 0.15, 0.15]  # the other entries kept
    problem = build_problem(build_dynamics(resolved["model"]), resolved["model"], o)
    target, avoid = problem.constraints
    assert isinstance(target, ocp.FramePose) and target.frame == "tool"
    assert isinstance(avoid, ocp.AvoidCollisions) and avoid.margin == 0.01
    ball, table = avoid.obstacles
    assert isinstance(ball, ocp.Sphere) and ball.radius == 0.15
    np.testing.assert_allclose(ball.center, [0.5, 0.15, 0.15])
    assert isinstance(table, ocp.HalfSpace) and table.offset == 0.0
    rows = problem.path_terms[0].rows
    assert "collisions: wrist_3_link[1] – Sphere 0" in rows
    assert "collisions: upper_arm_link[0] – wrist_3_link[0]" in rows
    R = target.rotation
    assert np.allclose(R.T @ R, np.eye(3)) and R[2, 2] < -0.999  # tool down, from rpy


def test_a_2r_spec_with_target_ball_and_geometry(tmp_path):
    spec = load_spec(write(tmp_path, SOLVE_2R + TARGET + BALL + GEOMETRY))
    ((_, resolved),) = spec.cases()
    o = resolved["task"]["solve"]
    problem = build_problem(build_dynamics(resolved["model"]), resolved["model"], o)
    assert [type(c).__name__ for c in problem.constraints] == ["FramePose", "AvoidCollisions"]
    assert problem.path_terms[0].rows == ("collisions: link2[0] – Sphere 0",)


@pytest.mark.parametrize(
    "extra, words",
    [
        (BALL.replace("size = 0.2", "size = -0.2"), ["task.solve.obstacles", "> 0"]),
        (BALL.replace("size = 0.2", "size = [0.1, 0.1, 0.1]"), ["a sphere's size is its radius"]),
        (BALL.replace('kind = "sphere"', 'kind = "cone"'), ["task.solve.obstacles", "kind"]),
        (BALL.replace("center =", "centre ="), ["unknown key centre", "center"]),
        (BALL.replace("center = [1.9, 0.3, 0.0]", "center = [1.9, 0.3]"), ["not 3"]),
        (
            BALL.replace('kind = "sphere"', 'kind = "half_space"'),
            ["a half_space needs its outward normal"],
        ),
        (TARGET.replace('frame = "tool"\n', ""), ["task.solve.targets", "frame is missing"]),
        (
            TARGET.replace(
                "position", "rpy = [0, 0, 0]\nrotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n#"
            ),
            ["rotation or rpy, not both"],
        ),
        (
            GEOMETRY.replace("0.05]]", "-0.05]]"),
            ["task.solve.collisions.geometry.link2", "expected a list of spheres"],
        ),
        (GEOMETRY.replace("margin = 0.01", "margin = -1.0"), ["task.solve.collisions.margin"]),
    ],
)
def test_bad_obstacles_and_targets_are_refused_at_their_key(refused, extra, words):
    refused(SOLVE_2R + extra, *words)


@pytest.mark.parametrize(
    "extra, key, words",
    [
        (TARGET.replace('"tool"', '"hand"'), "task.solve.targets.0.frame", "unknown frame"),
        (
            BALL + GEOMETRY.replace("link2 =", "elbow ="),
            "task.solve.collisions.geometry",
            "unknown link",
        ),
    ],
)
def test_model_errors_of_targets_and_geometry_name_the_spec_key(refused, extra, key, words):
    refused(SOLVE_2R + extra, f"{key}:", words)


def test_sweep_paths_into_obstacles_are_checked(refused, tmp_path):
    refused(
        SOLVE_2R
        + BALL
        + GEOMETRY
        + '[sweep]\ngrid = { "task.solve.obstacles.0.centre.1" = [0.1] }\n',
        "centre: unknown key",
    )
    refused(
        SOLVE_2R + BALL + GEOMETRY + '[sweep]\ngrid = { "task.solve.obstacles.0.size" = [-1.0] }\n',
        'sweep.grid."task.solve.obstacles.0.size"',
    )
    spec = load_spec(
        write(
            tmp_path,
            SOLVE_2R
            + BALL
            + GEOMETRY
            + '[sweep]\ngrid = { "task.solve.obstacles.0.size" = [0.1, 0.3] }\n',
        )
    )
    assert [r["task"]["solve"]["obstacles"][0]["size"] for _, r in spec.cases()] == [0.1, 0.3]


def test_a_sweep_over_the_ball_re_solves_one_nlp(tmp_path, monkeypatch):
    """Run: two ball positions on the 2R arm, one worker: the NLP is built once, the second
    case re-solves it with its own ball (and clears that one on the dense samples)."""
    import json

    monkeypatch.undo()  # this one runs
    from ocp.experiments import cases, run_experiment

    monkeypatch.setattr(cases, "_SOLUTIONS", {})  # a fresh worker's NLP cache

    text = (
        SOLVE.replace("N = 5", "N = 10\nmax_refinements = 4")
        + BALL.replace("center = [1.9, 0.3, 0.0]", "center = [1.9, 0.9, 0.0]")
        + GEOMETRY
        + '[sweep]\ngrid = { "task.solve.obstacles.0.center.1" = [0.9, 1.0] }\n'
    )
    spec = load_spec(write(tmp_path, text))
    res = run_experiment(spec, tmp_path / "out", workers=1, progress=False)
    assert res.n_ok == 2, res.rows
    dirs = sorted(p for p in (tmp_path / "out" / "cases").iterdir() if not p.name.startswith("."))
    summaries = [json.loads((d / "summary.json").read_text()) for d in dirs]
    assert sorted(s["rebuilt"] for s in summaries) == [False, True]
    assert all(s["verdict"]["ok"] for s in summaries)


def test_ocp_show_lists_the_collision_bodies_and_the_links_without(capsys):
    from ocp.experiments.cli import main

    urdf = str(ROOT / "examples" / "robots" / "ur5_robot.urdf")
    assert main(["show", urdf, "--tip", "tool0"]) == 0
    out = capsys.readouterr().out
    assert "collision bodies (URDF primitives; meshes are not read):" in out
    assert "upper_arm_link       none: give task.solve.collisions.geometry" in out
    assert "wrist_3_link         capsule" in out  # ee_link's small box, merged
    assert "collision meshes only" in out
