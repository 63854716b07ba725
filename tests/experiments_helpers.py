"""Shared helpers of the ocp.experiments tests: small specs, and `ocp` runs that must be
refused (exit 2, one line) before any work."""

from __future__ import annotations

from pathlib import Path

from ocp.experiments.cli import main

UR5 = Path(__file__).resolve().parents[1] / "examples" / "robots" / "ur5_robot.urdf"


def planar_2r(kind: str, body: str, head: str = "") -> str:
    """A spec of the built-in planar 2R with task ``kind`` and the ``[task.<kind>]`` lines
    ``body`` (``head`` goes before ``[model]``)."""
    return f"""
{head}[model]
builtin = "planar_2r"
[task]
kind = "{kind}"
[task.{kind}]
{body}"""


SOLVE = planar_2r("solve", "T = 1.0\nq0 = [0.0, 0.0]\nqT = [0.5, 0.5]\nN = 5\n")

SIMULATE = """
[model]
builtin = "pendulum"
[task]
kind = "simulate"
[task.simulate]
q0 = [0.3]
duration = 0.05
rate = 100.0
"""


def ur5_solve(dof: int, model: str = "") -> str:
    """A solve spec of the UR5 up to tool0 with ``dof`` joints; ``model`` adds [model] lines."""
    rest = ", 0.0" * (dof - 1)
    return f"""
[model]
urdf = "{UR5}"
tip = "tool0"
{model}[task]
kind = "solve"
[task.solve]
T = 1.0
q0 = [0.0{rest}]
qT = [0.1{rest}]
"""


def write(tmp_path, text, name="spec.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def refused(tmp_path, capsys, text, *words, args=()):
    """`ocp run` of the spec ``text`` exits 2 before any work; the message has ``words``."""
    path = write(tmp_path, text)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert str(path) in err and err.count("\n") == 1, err  # one line, no traceback
    for w in words:
        assert w in err, err
    assert not (tmp_path / "out").exists()
    return err


def cli_refused(capsys, argv, *words):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, err
    return err


NR2 = SOLVE.replace(
    'builtin = "planar_2r"', 'builtin = "planar_nr"\nparams = { n = 2, masses = [1.0, 1.0] }'
)
