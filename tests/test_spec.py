"""Experiment spec validation: every error names the file, the key, expected and given."""

import subprocess
import sys
from pathlib import Path

import pytest

from ocp.experiments import SpecError, load_spec, validate
from tests.experiments_helpers import planar_2r

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

GOOD = planar_2r("solve", "T = 1.0\nq0 = [0.0, 0.0]\nqT = [1.0, 1.0]\n", head='name = "t"\n')


def write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def run_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "ocp", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_good_spec_defaults(tmp_path):
    spec = load_spec(write(tmp_path, GOOD))
    solve = spec.data["task"]["solve"]
    assert solve["method"] == "hermite_simpson" and solve["N"] == 25
    assert len(spec.cases()) == 1


@pytest.mark.parametrize(
    "text, key, words",
    [
        (GOOD.replace("builtin =", "bultin ="), "model.bultin", ['did you mean "builtin"']),
        (
            GOOD.replace("T = 1.0", 'T = "long"'),
            "task.solve.T",
            ["expected a number > 0", '"long"'],
        ),
        (GOOD.replace("T = 1.0", "T = -1.0"), "task.solve.T", ["expected a number > 0", "-1.0"]),
        (GOOD + "N = 2.5\n", "task.solve.N", ["expected an integer"]),
        (
            GOOD.replace('kind = "solve"', 'kind = "slove"'),
            "task.kind",
            ["expected one of", '"slove"'],
        ),
        (
            GOOD + '[sweep]\ngrid = { "task.solve.TT" = [1.0] }\n',
            "task.solve.TT",
            ['did you mean "T"'],
        ),
        (
            GOOD + '[sweep]\ngrid = { "task.solve.T" = [1.0, "x"] }\n',
            "task.solve.T",
            ["expected a number > 0", '"x"'],
        ),
        (
            GOOD + '[sweep]\ngrid = { "modle.payload_mass" = [1.0] }\n',
            "modle",
            ['did you mean "model"'],
        ),
        (
            GOOD.replace('builtin = "planar_2r"', 'urdf = "missing.urdf"'),
            "model.urdf",
            ["not found", "missing.urdf"],
        ),
        (
            GOOD.replace('builtin = "planar_2r"', 'builtin = "planar_2r"\nparams = { m3 = 1.0 }'),
            "model.params.m3",
            ['did you mean "m2"'],
        ),
        (GOOD.replace("q0 = [0.0, 0.0]", ""), "task.solve.q0", ["missing required field"]),
        (GOOD + '[outputs]\nplots = ["pie"]\n', "outputs.plots", ["expected a list of strings"]),
    ],
)
def test_bad_spec_names_key(tmp_path, text, key, words):
    path = write(tmp_path, text)
    with pytest.raises(SpecError) as err:
        load_spec(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg, msg
    for w in words:
        assert w in msg, msg


def test_not_toml(tmp_path):
    with pytest.raises(SpecError, match="not valid TOML"):
        load_spec(write(tmp_path, "[model\nbuiltin = 1"))


def test_missing_spec_file(tmp_path):
    with pytest.raises(SpecError, match="spec file not found"):
        load_spec(tmp_path / "nope.toml")


def test_spec_never_executes_code(tmp_path):
    # strings are data: a Python expression in a number field is a type error, not evaluated
    with pytest.raises(SpecError, match="task.solve.T"):
        validate(
            {
                "model": {"builtin": "planar_2r"},
                "task": {
                    "kind": "solve",
                    "solve": {"T": "__import__('os')", "q0": [0, 0], "qT": [1, 1]},
                },
            }
        )


@pytest.mark.parametrize(
    "text, key",
    [
        (GOOD.replace("builtin =", "bultin ="), "model.bultin"),
        (GOOD.replace("T = 1.0", 'T = "x"'), "task.solve.T"),
        (GOOD.replace('builtin = "planar_2r"', 'urdf = "missing.urdf"'), "model.urdf"),
        (GOOD + '[sweep]\ngrid = { "task.solve.TT" = [1.0] }\n', "task.solve.TT"),
    ],
)
def test_cli_bad_spec_exits_2(tmp_path, text, key):
    r = run_cli("run", str(write(tmp_path, text)), "--out", str(tmp_path / "out"))
    assert r.returncode == 2, r.stderr
    assert key in r.stderr
    assert not (tmp_path / "out").exists()  # validated before any work


def test_cli_bad_arguments_exit_2(tmp_path):
    assert run_cli("run", "--workers", "zero").returncode == 2
    assert run_cli("frobnicate").returncode == 2
    r = run_cli("show", "no_such_model")
    assert r.returncode == 2 and "no_such_model" in r.stderr


@pytest.mark.parametrize("spec", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_example_specs_validate(spec):
    s = load_spec(spec)
    assert len(s.cases()) >= 1


def test_cli_help_everywhere():
    for cmd in ([], ["run"], ["models"], ["show"], ["solve"], ["feedforward"], ["simulate"]):
        r = run_cli(*cmd, "--help")
        assert r.returncode == 0 and "usage: ocp" in r.stdout, (cmd, r.stderr)


def test_cli_models_and_show():
    r = run_cli("models")
    assert (
        r.returncode == 0 and "params: m1 = 1.0, m2 = 1.0" in r.stdout and "cart_pole" in r.stdout
    )
    r = run_cli("show", "cart_pole")
    assert r.returncode == 0
    assert "dof: 2" in r.stdout and "(passive)" in r.stdout and "mass 0.3 kg" in r.stdout
    r = run_cli("show", str(EXAMPLES / "robots" / "ur5_robot.urdf"), "--tip", "tool0")
    assert r.returncode == 0 and "dof: 6" in r.stdout, r.stderr


def test_cli_show_equations():
    r = run_cli("show", "planar_2r", "--equations")
    assert r.returncode == 0, r.stderr
    assert "τ2 = (m2 L2² + m2 L1 L2 C2) θ̈1 + m2 L2² θ̈2 + m2 L1 L2 S2 θ̇1² + g m2 L2 C12" in r.stdout
    r = run_cli("show", "planar_2r", "--latex")
    assert r.returncode == 0 and "\\begin{align*}" in r.stdout


def test_cli_show_equations_refuses_large_model():
    r = run_cli("show", "random_chain", "--param", "n=12", "--equations")
    assert r.returncode == 2 and "error:" in r.stderr
