"""examples/lecture_2r.py runs as a script and prints the lecture's torques (eqs. 18 and 23,
corrected) at its state. (Other examples are exercised in their own test files.)"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.lecture import lecture_terms

ROOT = Path(__file__).resolve().parents[1]


def _vector(label: str, text: str) -> np.ndarray:
    m = re.search(rf"^{label}\s*=\s*\[([^\]]*)\]", text, flags=re.M)
    assert m, f"no '{label} = [...]' line in the output:\n{text}"
    return np.array([float(v) for v in m.group(1).split()])


def test_lecture_2r_example_prints_the_lecture_torques():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "lecture_2r.py")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        check=True,
    ).stdout
    q, qd, qdd, tau = (_vector(k, out) for k in ("q", "qd", "qdd", "tau"))
    np.testing.assert_allclose(q, [np.pi / 6, np.pi / 4], rtol=1e-7)
    # the lecture's closed form with m1 = m2 = 1 kg, L1 = L2 = 1 m, g = 9.81 m/s²
    terms1, terms2 = lecture_terms(1.0, 1.0, 1.0, 1.0, 9.81, q[None], qd[None], qdd[None])
    tau1, tau2 = terms1.sum(axis=1)[0], terms2.sum(axis=1)[0]
    np.testing.assert_allclose(tau, [tau1, tau2], rtol=1e-7)  # numpy prints 8 digits
    assert "N*m" in out
