"""What a simulation reports back: the :class:`State` of a failure and :class:`SimulationError`."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from models.errors import RobotOcpError


class State(NamedTuple):
    """A state at time ``t`` [s]: q, q̇ (n,)."""

    t: float
    q: np.ndarray
    qd: np.ndarray


class SimulationError(RobotOcpError, ValueError):
    """The integration diverged (non-finite state) or the integrator failed.

    A :class:`models.errors.RobotOcpError`, and a ValueError because divergence is caused by the inputs (too large a step, torque or
    gain for the model), like any other unusable input. ``t`` [s] is the time it happened
    (for a failed adaptive integrator: the end of the first failing grid interval) and
    ``last_state`` the last good :class:`State` (t, q, qd).
    """

    def __init__(self, message: str, *, t: float, last_state: State):
        super().__init__(message)
        self.t = float(t)
        self.last_state = last_state


# ---------------------------------------------------------------------- integration back ends
def _fmt(v: np.ndarray) -> str:
    return np.array2string(np.asarray(v), precision=6, separator=", ", max_line_width=10_000)


def _diverged(method: str, grid: np.ndarray, X: np.ndarray, k: int, n: int, why: str):
    """SimulationError for a failure at grid index k (X[k-1] is the last good state)."""
    j = max(k - 1, 0)
    last = State(float(grid[j]), X[j, :n].copy(), X[j, n:].copy())
    tk = float(grid[k])
    msg = (
        f"simulate: {why} at t = {tk:.6g} s (step {k} of {grid.size - 1}, method '{method}'); "
        f"last good state at t = {last.t:.6g} s: q = {_fmt(last.q)}, qd = {_fmt(last.qd)}. "
        + (
            "Reduce max_step, the torque or the gains, or use an adaptive method."
            if method == "rk4"
            else "Check the torque and gains: the motion may escape to infinity."
        )
    )
    return SimulationError(msg, t=tk, last_state=last)
