"""ocp.experiments.model_params: a built-in's parameters checked from its signature."""

from __future__ import annotations

import pytest

from ocp.experiments import load_spec
from ocp.experiments.cli import main
from tests.experiments_helpers import NR2, SOLVE, write

pytestmark = pytest.mark.usefixtures("no_work")


def test_boolean_builtin_params_in_toml_and_on_the_command_line(tmp_path, capsys):
    text = SOLVE.replace('builtin = "planar_2r"', 'builtin = "random_chain"\nparams = { n = 2 }')
    for value, on in (("true", True), ("false", False)):
        spec = load_spec(write(tmp_path, text.replace("n = 2", f"n = 2, friction = {value}")))
        assert spec.data["model"]["params"] == {"n": 2, "friction": on}
    argv = ["show", "random_chain", "--param", "n=1", "--param", "friction=false"]
    assert main(argv) == 0
    assert "viscous 0, coulomb 0 N*m" in capsys.readouterr().out
    assert main(["show", "random_chain", "--param", "n=1", "--param", "friction=true"]) == 0
    assert "viscous 0, coulomb 0 N*m" not in capsys.readouterr().out


def test_builtin_param_messages_say_what_the_param_takes(refused):
    err = refused(
        SOLVE + '[sweep]\ngrid = { "model.params.m2.0" = [1.0] }\n',
        'sweep.grid."model.params.m2.0"',
        "model.params.m2 is a single value (a number)",
    )
    assert "any value" not in err
    err = refused(
        NR2.replace("masses = [1.0, 1.0]", "masses = 1.0")
        + '[sweep]\ngrid = { "model.params.masses.0" = [2.0] }\n',
        "model.params.masses is 1.0, a single value",
    )
    assert "any value" not in err
