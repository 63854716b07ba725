"""ocp.experiments.store: case identity."""

from __future__ import annotations

import pytest

from ocp.experiments import case_id, load_spec, validate
from tests.experiments_helpers import SOLVE, write

pytestmark = pytest.mark.usefixtures("no_work")


def test_case_id_ignores_int_vs_float_and_plot_order(tmp_path):
    a = load_spec(
        write(
            tmp_path,
            SOLVE.replace("T = 1.0", "T = 2") + '[outputs]\nplots = ["arm", "trajectory"]\n',
        )
    )
    b = load_spec(
        write(
            tmp_path,
            SOLVE.replace("T = 1.0", "T = 2.0")
            + '[outputs]\nplots = ["trajectory", "arm", "arm"]\n',
            "b.toml",
        )
    )
    (_, ra), (_, rb) = a.cases()[0], b.cases()[0]
    assert ra["task"]["solve"]["T"] == 2.0 and ra["outputs"]["plots"] == ["arm", "trajectory"]
    assert case_id(ra) == case_id(rb)
    # the normalised spec validates to the same cases again
    again = validate(a.data, a.source, a.base_dir)
    assert case_id(again.cases()[0][1]) == case_id(ra)


def _strict(text: str):
    import json

    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_summary_and_manifest_are_strict_json(tmp_path):
    """An unlimited joint's peak ratio or a failed solve's cost used to be written as
    Infinity/NaN, which strict parsers (JavaScript, jq, Go) reject: null plus a note."""
    import numpy as np

    from ocp.experiments import store
    from ocp.files import strict_json

    task = store.CaseTask("abc", {"task.solve.T": 1.0}, {"task": {"kind": "solve"}})
    summary = store._new_summary(task)
    summary.update(cost=float("nan"), peak_ratios=[0.5, np.inf], limits={"effort": -np.inf})
    out = store._outcome(task, summary, {}, 0.1)
    data = _strict(out.files["summary.json"].decode())
    assert data["cost"] is None and data["peak_ratios"] == [0.5, None]
    assert data["non_finite"] == {
        "cost": "NaN",
        "peak_ratios[1]": "Infinity",
        "limits.effort": "-Infinity",
    }
    assert _strict(strict_json({"a": 1.0})) == {"a": 1.0}  # no note when all is finite
