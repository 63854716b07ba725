"""The integration grid and the per-interval input table of a simulation.

Everything that varies in time enters the integration as per-interval polynomial
coefficients: the columns of a table U (nu, M) laid out by :class:`_Layout`.
"""

from __future__ import annotations

import numpy as np


def _integration_grid(t: np.ndarray, knots: np.ndarray | None, max_step: float | None):
    """Sorted grid containing t (and interior torque knots), refined so no step > max_step.
    Returns (grid, indices of t in grid)."""
    grid = t
    if knots is not None and knots.size:
        tol = 1e-9 * max(1.0, abs(float(t[-1])))
        inner = knots[(knots > t[0] + tol) & (knots < t[-1] - tol)]
        if inner.size:
            j = np.clip(np.searchsorted(t, inner), 1, t.size - 1)
            near = np.minimum(np.abs(t[j] - inner), np.abs(t[j - 1] - inner))
            grid = np.union1d(t, inner[near > tol])
    if max_step is not None:
        h = np.diff(grid)
        m = np.maximum(1, np.ceil(h / max_step - 1e-9).astype(int))
        if np.any(m > 1):
            starts = np.repeat(grid[:-1], m)
            frac = np.concatenate([np.arange(k) / k for k in m]) if m.max() > 1 else 0.0
            grid = np.append(starts + frac * np.repeat(h, m), grid[-1])
    idx = np.searchsorted(grid, t)
    idx = np.clip(idx, 0, grid.size - 1)
    return grid, idx


def _hermite_coefficients(y, v, a, h):
    """Normalised polynomial coefficients b_0..b_5 per interval, each (M-1, n), of the
    quintic (a given) or cubic (a None) Hermite through y, v (, a) at both ends;
    the polynomial in σ ∈ [0, 1] is Σ b_i σ^i."""
    hh = h[:, None]
    y0, y1 = y[:-1], y[1:]
    v0 = v[:-1] * hh
    v1 = v[1:] * hh
    zeros = np.zeros_like(y0)
    if a is None:
        b2 = 3 * (y1 - y0) - 2 * v0 - v1
        b3 = 2 * (y0 - y1) + v0 + v1
        return [y0, v0, b2, b3, zeros, zeros]
    b2 = a[:-1] * hh**2 / 2
    D = y1 - (y0 + v0 + b2)
    V = v1 - (v0 + 2 * b2)
    A = a[1:] * hh**2 - 2 * b2
    return [y0, v0, b2, 10 * D - 4 * V + A / 2, -15 * D + 7 * V - A, 6 * D - 3 * V + A / 2]


class _Layout:
    """Per-interval input vector u = [t_k, h_k, τ_k (n), τ_k+1 (n), b_0..b_5 (6n)] (parts
    present only when needed); constant vector w = [p_plant, controller w]."""

    def __init__(self, n: int, torque_table: bool, reference: bool, n_p: int, n_wc: int):
        self.n = n
        self.table = torque_table
        self.reference = reference
        self.timed = torque_table or reference
        self.nu = (
            (2 if self.timed else 0) + (2 * n if torque_table else 0) + (6 * n if reference else 0)
        )
        self.n_p = n_p
        self.nw = n_p + n_wc
        self.piecewise_constant = False  # inputs jump at grid points (zero-order hold)

    def split_u(self, u):
        n = self.n
        out = {}
        if not self.timed:
            return out
        out["tk"], out["h"] = u[0], u[1]
        k = 2
        if self.table:
            out["tau0"], out["tau1"] = u[k : k + n], u[k + n : k + 2 * n]
            k += 2 * n
        if self.reference:
            out["b"] = [u[k + i * n : k + (i + 1) * n] for i in range(6)]
        return out


def _layout(st, n: int, n_p: int, hold: str) -> _Layout:
    """The :class:`_Layout` of a run with setup ``st`` (n joints, n_p plant parameters)."""
    table = st.kind in ("constant", "trajectory", "callable")
    lay = _Layout(n, table, st.controller is not None, n_p, st.w_ctrl.size)
    lay.piecewise_constant = st.kind == "callable" or (st.kind == "trajectory" and hold == "zoh")
    return lay


def _input_table(st, reference, grid: np.ndarray, lay: _Layout, hold: str) -> np.ndarray:
    """The per-interval coefficient table U (nu, M) on ``grid`` (M,) for setup ``st``."""
    n = lay.n
    M = grid.size
    H = np.diff(grid)
    cols = []
    if lay.timed:
        cols += [grid[None, :], np.append(H, 1.0)[None, :]]
    if st.kind == "constant":
        tau_s = np.broadcast_to(st.const_tau, (M, n))
        cols += [tau_s.T, tau_s.T]
    elif st.kind == "trajectory":
        tau_s = st.tau_traj.replace(interpolation=hold).sample(grid).tau
        tau1 = tau_s if hold == "zoh" else np.vstack([tau_s[1:], tau_s[-1:]])
        cols += [tau_s.T, tau1.T]
    elif st.kind == "callable":
        cols += [np.zeros((n, M)), np.zeros((n, M))]
    if st.controller is not None:
        rs = reference.sample(grid)
        b = _hermite_coefficients(rs.q, rs.qd, rs.qdd, H)
        last = [rs.q[-1], rs.qd[-1], (rs.qdd[-1] / 2 if rs.qdd is not None else 0 * rs.q[-1])]
        last += [np.zeros(n)] * 3
        cols += [np.vstack([bi, li]).T for bi, li in zip(b, last)]
    return np.vstack(cols) if cols else np.zeros((0, M))
