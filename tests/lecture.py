"""The lecture's closed-form torques of the planar 2R arm (a helper, not a test module).

Shared by tests/test_lecture_2r.py, which checks them against ``models`` and documents the
transcription errors of the printed equations, and tests/test_examples.py.
"""

from __future__ import annotations

import numpy as np


def lecture_terms(m1, m2, L1, L2, g, q, qd, qdd):
    """The additive terms of τ1 (eq. 18, corrected) and τ2 (eq. 23), each (N, k)."""
    t1, t2 = q[:, 0], q[:, 1]
    w1, w2 = qd[:, 0], qd[:, 1]
    a1, a2 = qdd[:, 0], qdd[:, 1]
    C1, S2, C2, C12 = np.cos(t1), np.sin(t2), np.cos(t2), np.cos(t1 + t2)
    tau1 = np.stack(
        [
            (m1 * L1**2 + m2 * L1**2 + m2 * L2**2 + 2 * m2 * L1 * L2 * C2) * a1,
            (m2 * L2**2 + m2 * L1 * L2 * C2) * a2,
            -2 * m2 * L1 * L2 * S2 * w1 * w2,
            -m2 * L1 * L2 * S2 * w2**2,
            g * (m1 * L1 + m2 * L1) * C1,
            g * m2 * L2 * C12,  # printed without g (transcription error 3)
        ],
        axis=1,
    )
    tau2 = np.stack(
        [
            (m2 * L2**2 + m2 * L1 * L2 * C2) * a1,
            m2 * L2**2 * a2,
            m2 * L1 * L2 * S2 * w1**2,
            g * m2 * L2 * C12,
        ],
        axis=1,
    )
    return tau1, tau2
