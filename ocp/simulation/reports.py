"""Reports attached to a simulated :class:`~ocp.trajectory.Trajectory`: joint-limit
violations and the tracking error summary."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.description import Robot
from ocp.limit_checks import violations


def limit_violations(
    robot: Robot, t: np.ndarray, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
) -> list[dict]:
    """The robot's limits checked on the samples (:func:`ocp.limit_checks.violations`):
    one JSON-ready record per (kind, joint), kind ``position_lower``, ``position_upper``,
    ``effort`` (|τ|, actuated joints) or ``velocity`` (|q̇|)."""
    found = violations(robot.limits, t, q=q, qd=qd, tau=tau, actuated=robot.actuated)
    return [v.as_dict() for v in found]


def tracking_report(t: np.ndarray, error: np.ndarray, joint_names: Sequence[str]) -> dict:
    """Summary of e = q_r − q (N, n): max |e| overall and per joint, its time, and RMS."""
    absd = np.abs(error)
    k, j = np.unravel_index(int(np.argmax(absd)), absd.shape)
    return {
        "max": float(absd[k, j]),
        "t_max": float(t[k]),
        "joint_max": joint_names[j],
        "max_per_joint": absd.max(axis=0).tolist(),
        "rms_per_joint": np.sqrt(np.mean(error**2, axis=0)).tolist(),
        "final": error[-1].tolist(),
    }
