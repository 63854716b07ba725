"""examples/ur5_identification.py on a short excitation: the identified model's
feedforward and tracking beat the nominal model's, and the payload comes out near 1.5 kg."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest


@pytest.mark.slow
def test_identified_model_feeds_forward_better_than_the_nominal_one():
    path = Path(__file__).resolve().parents[1] / "examples" / "ur5_identification.py"
    spec = importlib.util.spec_from_file_location("ur5_identification", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    out = example.main(["--duration", "4"])
    assert abs(out["payload"] - 1.5) < 0.05 * 1.5  # the identifiable combination
    nominal, identified = out["nominal"], out["identified"]
    assert np.all(identified["tau_rms"] < 0.2 * nominal["tau_rms"])
    assert np.all(identified["track_rms"] < nominal["track_rms"])
