"""ocp.experiments.schema (and resolve, forms): fields that would be ignored, the name,
messages in TOML syntax, unreadable specs and SpecError's parts."""

from __future__ import annotations

import pytest

from ocp.experiments import SpecError, load_spec, validate
from ocp.experiments.cli import main
from tests.experiments_helpers import SIMULATE, SOLVE, UR5, planar_2r, write

pytestmark = pytest.mark.usefixtures("no_work")


def test_fields_that_would_be_ignored_are_errors(refused, tmp_path):
    refused(
        SIMULATE + "[task.simulate.reference]\nqT = [1.0]\n",
        "task.simulate.reference: a reference needs a controller",
    )
    ff = planar_2r(
        "feedforward",
        """q0 = [0.0, 0.0]
qT = [0.5, 0.5]
waypoints = [[0.0, 0.0], [1.0, 1.0]]
v_max = 1
a_max = 1
j_max = 1
""",
    )
    refused(ff, "task.feedforward: give q0 and qT, or waypoints, not both")
    refused(
        SOLVE + '[outputs]\nplots = ["terms", "trajectory"]\n',
        'outputs.plots: "terms" (the torque-term breakdown) needs a feedforward table',
    )
    with_table = SOLVE.replace("N = 5", "N = 5\nfeedforward = true")
    assert load_spec(write(tmp_path, with_table + '[outputs]\nplots = ["terms"]\n'))


def test_name_must_be_a_plain_file_name(refused):
    refused(
        'name = "../../../escaped"\n' + SOLVE,
        "name: expected a plain file name",
        'got "../../../escaped"',
    )


def test_messages_use_toml_syntax(refused):
    err = refused(SOLVE.replace("N = 5", "N = true"), "got true")
    assert "True" not in err
    err = refused(
        SOLVE.replace("[task]", f'urdf = "{UR5}"\n[task]')
        .replace('builtin = "planar_2r"\n', "")
        .replace("[task]", 'locked = { elbow_joint = "zero" }\n[task]'),
        'model.locked.elbow_joint: expected a number, got "zero"',
    )
    assert "{'" not in err
    err = refused("seed = [1]\n" + SOLVE, "seed: expected an integer >= 0")
    assert "got a list [1]" in err
    err = refused("sweep = 3\n" + SOLVE, "sweep: expected a table", "got 3")
    assert "got int" not in err


def test_unknown_objective_name_says_which_was_meant(refused):
    spec = SOLVE.replace("N = 5", 'N = 5\nobjective = "tork"')
    refused(
        spec,
        "task.solve.objective: expected an objective name",
        'got "tork" (did you mean "torque"?)',
    )
    err = refused(SOLVE.replace("N = 5", 'N = 5\nobjective = "xyz"'), 'got "xyz"')
    assert "did you mean" not in err  # nothing close: the names are listed already


def test_bad_table_entry_with_a_dot_in_its_key_shows_its_value():
    with pytest.raises(SpecError) as e:
        validate({"model": {"builtin": "planar_2r", "viscous": {"a.b": "x"}}})
    assert e.value.key == 'model.viscous."a.b"' and e.value.detail.endswith('got "x"')


def test_non_utf8_spec_names_the_file(tmp_path, capsys):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe name = 1")
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "not a UTF-8 text file" in err


def test_spec_error_attributes():
    with pytest.raises(SpecError) as e:
        validate({"model": {"builtin": "planar_2r"}, "task": {"kind": "solve", "solve": {}}})
    assert e.value.key == "task.solve.T" and e.value.detail == "missing required field"


def test_docs_spec_md_is_generated_from_the_schema_and_current():
    """docs/spec.md is spec_reference.spec_markdown(); a new field needs a meaning written."""
    from pathlib import Path

    from ocp.experiments import spec_reference

    missing = [path for path, _, _, doc in spec_reference.fields() if not doc]
    assert missing == [], f"fields without a line in spec_reference.FIELD_DOCS: {missing}"
    stale = set(spec_reference.FIELD_DOCS) - {path for path, *_ in spec_reference.fields()}
    assert stale == set(), f"FIELD_DOCS entries of no schema field: {stale}"
    doc = Path(__file__).resolve().parents[1] / "docs" / "spec.md"
    assert doc.read_text(encoding="utf-8") == spec_reference.spec_markdown(), (
        "docs/spec.md is stale: python -m ocp.experiments.spec_reference > docs/spec.md"
    )


def test_every_field_error_of_a_spec_is_reported_in_one_pass(tmp_path):
    """Issue 19: spec errors arrived one per run."""
    from ocp.experiments import load_spec
    from ocp.experiments.schema import SpecError, SpecErrors

    path = tmp_path / "bad.toml"
    path.write_text(
        'name = "bad"\n[model]\nbuiltin = "planar_2r"\ncompile = "yes"\n[task]\nkind = "solve"\n'
        '[task.solve]\nT = -1\nq0 = [0, 0]\nqT = [1, 1]\nmetod = "radau"\nN = 0\n'
    )
    with pytest.raises(SpecErrors) as e:
        load_spec(path)
    keys = [err.key for err in e.value.errors]
    assert keys == ["model.compile", "task.solve.T", "task.solve.metod", "task.solve.N"]
    text = str(e.value)
    assert text.startswith(f"{path}: 4 errors:") and 'did you mean "method"?' in text
    assert isinstance(e.value, SpecError) and e.value.field == "model.compile"  # the first
