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
