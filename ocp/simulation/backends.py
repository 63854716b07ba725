"""Integration back ends: fixed-step rk4 (mapaccum chunks), the CasADi integrator plug-ins
(cvodes, idas, rk, collocation) and the per-step slow path of a Python callable torque."""

from __future__ import annotations

import math
from collections import OrderedDict

import casadi as cs
import numpy as np

from ocp.simulation.errors import _diverged
from ocp.simulation.inputs import _call_torque


def _run_rk4(entry: dict, step: cs.Function, x0, grid, U, w, n, chunk: int):
    """rk4 over ``grid`` in ``mapaccum`` calls of at most ``chunk`` steps; X (M, 2n)."""
    M = grid.size
    steps = M - 1
    n_chunks = math.ceil(steps / chunk)
    size = chunk if n_chunks > 1 else steps
    maps = entry.setdefault("maps", OrderedDict())
    key = (size, id(step))
    F = maps.get(key)
    if F is None:
        F = maps[key] = step.mapaccum(size)
        while len(maps) > 8:
            maps.popitem(last=False)
    X = np.empty((M, 2 * n))
    X[0] = x0
    H = np.diff(grid)
    xk = x0
    for c in range(n_chunks):
        a, b = c * size, min((c + 1) * size, steps)
        m = b - a
        tk, hk, uk = grid[a:b], H[a:b], U[:, a:b]
        if m < size:  # pad with zero-length steps (rk4 returns x unchanged for h = 0)
            pad = size - m
            tk = np.append(tk, np.full(pad, grid[b]))
            hk = np.append(hk, np.zeros(pad))
            uk = np.hstack([uk, np.repeat(uk[:, -1:], pad, axis=1)]) if uk.shape[0] else uk
        uarg = uk if uk.shape[0] else np.zeros((0, size))
        out = np.asarray(F(xk, tk[None, :], hk[None, :], uarg, w)).T[:m]
        X[a + 1 : b + 1] = out
        bad = ~np.all(np.isfinite(out), axis=1)
        if bad.any():
            k = a + 1 + int(np.flatnonzero(bad)[0])
            raise _diverged("rk4", grid, X, k, n, "the state became non-finite")
        xk = out[-1]
    return X


def _plugin_integrator(method, rhs, lay, n, grid, U, opts, a, b):
    """One CasADi integrator over grid[a..b] (output-grid form).

    Piecewise-constant inputs (a zero-order-held torque table) enter as the integrator's
    control ``u`` (the integrator stops at each switch). Continuous time-varying inputs
    (linear-hold tables, the reference polynomials) are looked up inside the right-hand side
    (interval index ``low(grid, t)``), so an adaptive method is not forced to stop, and
    restart its error control, at every grid point.
    """
    g = grid[a : b + 1]
    if lay.nu and not lay.piecewise_constant:
        x = cs.MX.sym("x", 2 * n)
        tt = cs.MX.sym("t")
        w = cs.MX.sym("w", lay.nw)
        M = grid.size
        table = cs.MX(cs.DM(np.asarray(U[:, : M - 1], dtype=float).ravel(order="F")))
        k = cs.fmin(cs.fmax(cs.low(cs.DM(grid), tt), 0), M - 2)
        u = table[lay.nu * k + cs.DM(np.arange(lay.nu))]
        dae = {"x": x, "t": tt, "p": w, "ode": rhs(x, tt, u, w)}
        return cs.integrator("sim", method, dae, float(g[0]), g, opts), None
    x = cs.SX.sym("x", 2 * n)
    tt = cs.SX.sym("t")
    u = cs.SX.sym("u", lay.nu)
    w = cs.SX.sym("w", lay.nw)
    dae = {"x": x, "t": tt, "p": w, "ode": rhs(x, tt, u, w)}
    uarg = None
    if lay.nu:
        dae["u"] = u
        # column j applies on [g[j-1], g[j]]; column 0 (zero-length interval) is unused
        uarg = np.hstack([U[:, a : a + 1], U[:, a:b]])
    return cs.integrator("sim", method, dae, float(g[0]), g, opts), uarg


def _run_plugin(method, rhs, lay, x0, grid, U, w, n, opts, retry_opts=None):
    """Integrate over grid in one call: (X, "") or, when ``opts`` failed and ``retry_opts``
    (stiff settings) did not, (X, why ``opts`` failed). When both fail, bisect with ``opts``
    to find the failing interval."""

    def attempt(a: int, b: int, xa, o=opts):
        F, uarg = _plugin_integrator(method, rhs, lay, n, grid, U, o, a, b)
        args = {"x0": xa, "p": w}
        if uarg is not None:
            args["u"] = uarg
        try:
            out = np.asarray(F(**args)["xf"]).T
        except RuntimeError as e:
            return None, str(e)
        if not np.all(np.isfinite(out)):
            return None, "non-finite state"
        return out, ""

    M = grid.size
    X, why = attempt(0, M - 1, x0)
    if X is not None:
        return X, ""
    if retry_opts is not None:
        X, _ = attempt(0, M - 1, x0, retry_opts)
        if X is not None:
            return X, _reason(why)
    # Locate the failure: the prefix [0, lo] is known good, (lo, hi] fails somewhere.
    Xg = np.full((M, 2 * n), np.nan)
    Xg[0] = x0
    lo, hi = 0, M - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        out, msg = attempt(lo, mid, Xg[lo])
        if out is None:
            hi, why = mid, msg
        else:
            Xg[lo : mid + 1] = out
            lo = mid
    raise _diverged(method, grid, Xg, hi, n, f"integrator '{method}' failed ({_reason(why)})")


def _reason(why: str) -> str:
    """The short form of an integrator's failure message (e.g. 'returned "CV_TOO_MUCH_WORK"')."""
    reason = why.strip().splitlines()[-1] if why else "integrator failure"
    if "returned" in reason:
        reason = reason[reason.index("returned") :].split(".")[0]
    return reason


def _run_callable(method, rhs, step, lay, f, x0, grid, w, n, opts):
    """Python-callable torque: evaluate f per step, hold it over the step (slow path)."""
    M = grid.size
    X = np.empty((M, 2 * n))
    U = np.empty((lay.nu, M))
    X[0] = x0
    H = np.diff(grid)
    if method != "rk4":
        x = cs.SX.sym("x", 2 * n)
        s = cs.SX.sym("s")
        u = cs.SX.sym("u", lay.nu)
        wv = cs.SX.sym("w", lay.nw)
        # normalised time s ∈ [0, 1]: dx/ds = h f(x, t_k + h s)
        ode = u[1] * rhs(x, u[0] + u[1] * s, u, wv)
        F1 = cs.integrator(
            "sim1", method, {"x": x, "t": s, "p": cs.vertcat(u, wv), "ode": ode}, 0.0, 1.0, opts
        )
    for k in range(M):
        tau = _call_torque(f, grid[k], X[k, :n], X[k, n:], n)
        U[:, k] = np.concatenate([[grid[k], H[k] if k < M - 1 else 1.0], tau, tau])
        if k == M - 1:
            break
        try:
            if method == "rk4":
                xn = np.asarray(step(X[k], grid[k], H[k], U[:, k], w)).reshape(-1)
            else:
                xn = np.asarray(F1(x0=X[k], p=np.concatenate([U[:, k], w]))["xf"]).reshape(-1)
        except RuntimeError:
            raise _diverged(method, grid, X, k + 1, n, f"integrator '{method}' failed") from None
        if not np.all(np.isfinite(xn)):
            raise _diverged(method, grid, X, k + 1, n, "the state became non-finite")
        X[k + 1] = xn
    return X, U
