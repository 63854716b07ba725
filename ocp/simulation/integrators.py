"""Forward-dynamics integration: open-loop torques or feedback controllers → :class:`Trajectory`.

The state is x = (q, q̇) (2n,); ẋ = (q̇, FD(q, q̇, τ)) with FD from :class:`models.Dynamics`.
Everything that varies in time enters the integration as per-interval polynomial
coefficients, so a whole run is one CasADi call:

* ``method="rk4"``: a classical Runge-Kutta step built as one CasADi Function and run with
  ``mapaccum`` over all steps (chunks of at most 20,000 steps per call).
* ``method`` in ``cvodes``, ``idas``, ``rk``, ``collocation``: one CasADi integrator with the
  output-grid form ``casadi.integrator(name, plugin, dae, t0, grid)``; time-varying inputs are
  the integrator's piecewise-constant control ``u`` (one column of coefficients per interval).

Time-varying inputs inside an interval [t_k, t_k + h_k] (σ = (t − t_k)/h_k ∈ [0, 1]):

* a torque :class:`Trajectory` is held linearly (τ_k + σ (τ_k+1 − τ_k)) or zero-order
  (τ_k) per ``hold``; its sample times are added to the integration grid, so the hold is
  exact whatever the output grid;
* a controller's reference is the quintic Hermite polynomial through (q, q̇, q̈) of the
  reference at both ends (cubic from (q, q̇) when q̈ is unknown), so q_r, q̇_r and q̈_r are
  mutually consistent and equal the reference exactly at every grid point.

A Python callable torque ``f(t, q, qd) -> (n,)`` is first called with CasADi SX symbols;
if that works (and agrees numerically with a plain call) it is integrated symbolically like
a controller. Otherwise it is called once per integration step from Python and held
zero-order over the step (documented slow path: one CasADi call per step).

Torques on passive joints (``Joint.actuated=False``) are zeroed; the largest dropped value is
reported in ``meta["passive_torque_dropped"]``.
"""

from __future__ import annotations

import math
import time
import weakref
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, NamedTuple

import casadi as cs
import numpy as np
from numpy.typing import ArrayLike

from models.description import Robot
from models.dynamics import Dynamics, NonFiniteResult
from models.validation import joint_vector, positive
from ocp.limit_checks import violations
from ocp.simulation.controllers import Controller
from ocp.trajectory import Trajectory, joint_units_of, provenance

METHODS = ("cvodes", "idas", "rk", "collocation", "rk4")
PLUGINS = ("cvodes", "idas", "rk", "collocation")
HOLDS = ("linear", "zoh")
#: default plugin options; Adams with functional iteration suits non-stiff multibody
#: dynamics (no Jacobian is built). Override with ``options=``.
DEFAULT_OPTIONS = {
    "cvodes": {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"},
}
_QUIET = {"disable_internal_warnings": True, "show_eval_warnings": False}
# rk4 steps per CasADi call: building mapaccum(N) grows faster than N (0.02 s for 1,000
# steps, 0.4 s for 10,000), so long runs are chunks of _CHUNK steps, mapped once and cached.
_CHUNK = 1000


class State(NamedTuple):
    """A state at time ``t`` [s]: q, q̇ (n,)."""

    t: float
    q: np.ndarray
    qd: np.ndarray


class SimulationError(ValueError):
    """The integration diverged (non-finite state) or the integrator failed.

    A ValueError because divergence is caused by the inputs (too large a step, torque or
    gain for the model), like any other unusable input. ``t`` [s] is the time it happened
    (for a failed adaptive integrator: the end of the first failing grid interval) and
    ``last_state`` the last good :class:`State` (t, q, qd).
    """

    def __init__(self, message: str, *, t: float, last_state: State):
        super().__init__(message)
        self.t = float(t)
        self.last_state = last_state


# ---------------------------------------------------------------------- input classification
class _Setup:
    """Everything simulate() resolved from its inputs (no numeric integration yet)."""

    def __init__(self):
        self.kind = "none"  # torque kind: none | constant | trajectory | symbolic | callable
        self.const_tau = None
        self.tau_traj = None
        self.callable = None
        self.sym_expr = None  # Function (t, q, qd) -> tau for symbolic callables
        self.controller = None
        self.model = None
        self.w_ctrl = np.zeros(0)
        self.ref_fields = ()


def _sx_torque(f: Callable, n: int, t0: float, q0, qd0):
    """Try f with SX symbols; return a Function (t, q, qd) -> tau or None."""
    ts, qs, qds = cs.SX.sym("t"), cs.SX.sym("q", n), cs.SX.sym("qd", n)
    try:
        out = f(ts, qs, qds)
        if isinstance(out, (cs.SX, cs.DM)):
            expr = cs.SX(out)
        else:
            arr = np.asarray(out, dtype=object).reshape(-1)
            expr = cs.vertcat(*[cs.SX(e) for e in arr])
        expr = cs.reshape(expr, -1, 1)
        if expr.shape != (n, 1):
            return None
        F = cs.Function("torque", [ts, qs, qds], [expr])
        sym_val = np.asarray(F(t0, q0, qd0)).reshape(-1)
    except Exception:  # noqa: BLE001 - any failure means "not CasADi-compatible"
        return None
    try:
        num_val = np.asarray(f(t0, np.array(q0), np.array(qd0)), dtype=float).reshape(-1)
    except Exception:  # noqa: BLE001 - reported later by the numeric path
        return None
    if num_val.shape != (n,) or not np.allclose(sym_val, num_val, rtol=1e-9, atol=1e-12):
        return None
    return F


def _classify_torque(st: _Setup, torque, n: int, t: np.ndarray, q0, qd0):
    if torque is None:
        st.kind = "none"
    elif isinstance(torque, Trajectory):
        if torque.tau is None:
            raise ValueError("simulate: torque Trajectory has no tau")
        if torque.n_dof != n:
            raise ValueError(
                f"simulate: torque Trajectory has {torque.n_dof} joints, the model has {n}"
            )
        _check_cover("torque", torque, t)
        st.kind = "trajectory"
        st.tau_traj = torque
    elif callable(torque):
        F = _sx_torque(torque, n, float(t[0]), q0, qd0)
        if F is not None:
            st.kind, st.sym_expr = "symbolic", F
        else:
            st.kind, st.callable = "callable", torque
    else:
        st.kind = "constant"
        st.const_tau = joint_vector("simulate: torque", torque, n)


def _check_cover(field: str, traj: Trajectory, t: np.ndarray):
    tol = 1e-9 * max(1.0, abs(float(t[-1])))
    if traj.t[0] > t[0] + tol or traj.t[-1] < t[-1] - tol:
        raise ValueError(
            f"simulate: {field} covers [{traj.t[0]:g}, {traj.t[-1]:g}] s but t spans "
            f"[{t[0]:g}, {t[-1]:g}] s (it must cover the whole simulation)"
        )


# ---------------------------------------------------------------------- grids and coefficients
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


def _reference_values(b, sigma, h):
    """q_r, q̇_r, q̈_r from normalised coefficients b_0..b_5 at σ (interval length h)."""
    qr = b[0] + sigma * (b[1] + sigma * (b[2] + sigma * (b[3] + sigma * (b[4] + sigma * b[5]))))
    dqr = b[1] + sigma * (2 * b[2] + sigma * (3 * b[3] + sigma * (4 * b[4] + sigma * 5 * b[5])))
    ddqr = 2 * b[2] + sigma * (6 * b[3] + sigma * (12 * b[4] + sigma * 20 * b[5]))
    return qr, dqr / h, ddqr / h**2


def _build_functions(dyn: Dynamics, st: _Setup, lay: _Layout):
    """SX Functions rhs(x, t, u, w) -> ẋ and torque(x, t, u, w) -> τ (before the passive mask)."""
    n = dyn.n_dof
    x = cs.SX.sym("x", 2 * n)
    tt = cs.SX.sym("t")
    u = cs.SX.sym("u", lay.nu)
    w = cs.SX.sym("w", lay.nw)
    q, qd = x[:n], x[n:]
    p = w[: lay.n_p]
    wc = w[lay.n_p :]
    parts = lay.split_u(u)
    sigma = (tt - parts["tk"]) / parts["h"] if lay.timed else None
    if st.controller is not None:
        qr, dqr, ddqr = _reference_values(parts["b"], sigma, parts["h"])
        tau = st.controller.law(st.model, q, qd, qr, dqr, ddqr, wc)
    elif st.kind == "none":
        tau = cs.SX.zeros(n)
    elif st.kind == "symbolic":
        tau = st.sym_expr(tt, q, qd)
    else:  # constant, trajectory, callable: a per-interval table
        tau = parts["tau0"] + sigma * (parts["tau1"] - parts["tau0"])
    mask = cs.DM(dyn.robot.actuated.astype(float))
    qdd = dyn.call("forward_dynamics", q, qd, mask * tau, p=p)
    opts = {"cse": True}
    rhs = cs.Function(
        "rhs", [x, tt, u, w], [cs.vertcat(qd, qdd)], ["x", "t", "u", "w"], ["xdot"], opts
    )
    tau_f = cs.Function("torque", [x, tt, u, w], [tau], ["x", "t", "u", "w"], ["tau"], opts)
    return rhs, tau_f


def _rk4_step(rhs: cs.Function, lay: _Layout, n: int) -> cs.Function:
    x = cs.SX.sym("x", 2 * n)
    tk = cs.SX.sym("tk")
    h = cs.SX.sym("h")
    u = cs.SX.sym("u", lay.nu)
    w = cs.SX.sym("w", lay.nw)
    k1 = rhs(x, tk, u, w)
    k2 = rhs(x + h / 2 * k1, tk + h / 2, u, w)
    k3 = rhs(x + h / 2 * k2, tk + h / 2, u, w)
    k4 = rhs(x + h * k3, tk + h, u, w)
    xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return cs.Function(
        "rk4_step", [x, tk, h, u, w], [xn], ["x", "tk", "h", "u", "w"], ["xf"], {"cse": True}
    )


# One small cache per plant: building the SX graph of a 7-dof closed loop takes ~0.1 s.
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _functions(dyn: Dynamics, st: _Setup, lay: _Layout, compiled: bool):
    """(rhs, torque, rk4 step) Functions, cached per plant; the step as generated C code
    (models.codegen, cached per user) when ``compiled``."""
    if st.kind == "symbolic":
        rhs, tau_f = _build_functions(dyn, st, lay)
        entry = {"rhs": rhs, "tau": tau_f, "step": _rk4_step(rhs, lay, dyn.n_dof)}
    else:
        ctrl = None
        if st.controller is not None:
            m = st.model
            ctrl = (type(st.controller), m.robot.digest(), m.parameter_names, m.coulomb_smoothing)
        key = (st.kind, lay.table, lay.reference, ctrl)
        cache = _CACHE.setdefault(dyn, OrderedDict())
        entry = cache.get(key)
        if entry is None:
            rhs, tau_f = _build_functions(dyn, st, lay)
            entry = {"rhs": rhs, "tau": tau_f, "step": _rk4_step(rhs, lay, dyn.n_dof)}
            cache[key] = entry
            while len(cache) > 16:
                cache.popitem(last=False)
    step, tau_f = entry["step"], entry["tau"]
    if compiled:
        if "step_c" not in entry:
            from models.codegen import compile_functions

            # None (after one warning) without a C compiler: stay on the VM
            out = compile_functions({"rk4_step": step, "sim_torque": tau_f})
            entry["step_c"] = step if out is None else out[0]["rk4_step"]
            entry["tau_batch"] = None if out is None else out[1]["sim_torque"]
        step = entry["step_c"]
    return entry, entry["rhs"], tau_f, step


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


def _run_rk4(entry: dict, step: cs.Function, x0, grid, U, w, n):
    M = grid.size
    steps = M - 1
    n_chunks = math.ceil(steps / _CHUNK)
    size = _CHUNK if n_chunks > 1 else steps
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


def _run_plugin(method, rhs, lay, x0, grid, U, w, n, opts):
    """Integrate over grid in one call; on failure, bisect to find the failing interval."""

    def attempt(a: int, b: int, xa):
        F, uarg = _plugin_integrator(method, rhs, lay, n, grid, U, opts, a, b)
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
        return X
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
    reason = why.strip().splitlines()[-1] if why else "integrator failure"
    if "returned" in reason:
        reason = reason[reason.index("returned") :].split(".")[0]
    raise _diverged(method, grid, Xg, hi, n, f"integrator '{method}' failed ({reason})")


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


def _call_torque(f, t, q, qd, n):
    try:
        out = f(float(t), q.copy(), qd.copy())
        tau = np.asarray(out, dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        raise ValueError(f"simulate: torque callable failed at t = {t:.6g} s: {e}") from None
    if tau.size == 1 and n > 1:
        raise ValueError(f"simulate: torque callable must return shape ({n},), got a scalar")
    if tau.shape != (n,):
        raise ValueError(f"simulate: torque callable must return shape ({n},), got {tau.shape}")
    if not np.all(np.isfinite(tau)):
        raise ValueError(f"simulate: torque callable returned NaN or inf at t = {t:.6g} s: {tau}")
    return tau


# ---------------------------------------------------------------------- reports
def limit_violations(
    robot: Robot, t: np.ndarray, q: np.ndarray, qd: np.ndarray, tau: np.ndarray
) -> list[dict]:
    """The robot's limits checked on the samples (:func:`ocp.limit_checks.violations`):
    one JSON-ready record per (kind, joint), kind ``position_lower``, ``position_upper``,
    ``effort`` (|τ|, actuated joints) or ``velocity`` (|q̇|)."""
    found = violations(robot.limits, t, q=q, qd=qd, tau=tau, actuated=robot.actuated)
    return [v.as_dict() for v in found]


def tracking_report(t, error: np.ndarray, joint_names) -> dict:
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


# ---------------------------------------------------------------------- the entry point
def simulate(
    dyn: Dynamics,
    q0: ArrayLike,
    qd0: ArrayLike,
    t: ArrayLike,
    *,
    torque: Any = None,
    controller: Controller | None = None,
    reference: Trajectory | None = None,
    method: str = "cvodes",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    hold: str = "linear",
    max_step: float | None = None,
    p: Any = None,
    options: dict | None = None,
    compiled: bool | None = None,
) -> Trajectory:
    """Integrate the forward dynamics of ``dyn`` from (q0, qd0) and sample it at ``t``.

    Parameters
    ----------
    dyn : the plant, a :class:`models.Dynamics`.
    q0, qd0 : (n,) initial joint positions [rad or m] and velocities (a scalar broadcasts).
    t : (N,) strictly increasing output times [s], N >= 2; the run starts at t[0].
    torque : None (passive, τ = 0), a constant (n,) vector, a :class:`Trajectory` with tau
        (held per ``hold``; it must cover t), or a callable ``f(t, q, qd) -> (n,)`` (see the
        module docstring: symbolic when CasADi-compatible, else zero-order held per step).
    controller : a feedback law from :mod:`ocp.controllers` (PD, GravityCompensatedPD,
        ComputedTorque). Needs ``reference``; exclusive with ``torque``.
    reference : a Trajectory with the fields the controller needs (q, qd; qdd for computed
        torque) covering t. Without a controller it is only used to report tracking error.
    method : ``"cvodes"``, ``"idas"``, ``"rk"``, ``"collocation"`` (CasADi integrator
        plugins; rtol/atol apply to cvodes and idas) or ``"rk4"`` (fixed step).
    rtol, atol : relative and absolute tolerances of the adaptive plugins.
    hold : ``"linear"`` or ``"zoh"``, how a torque Trajectory is held between its samples.
    max_step : largest integration step [s]: the grid (t plus the torque's sample times) is
        refined to respect it, and cvodes and idas also cap their internal steps to it
        (``max_step_size``; a callable torque's per-interval integrators excepted). For rk4
        the default step is the output spacing.
    p : plant parameters (``dyn.parameter_names``) as vector or dict; defaults otherwise.
    options : extra CasADi integrator options (merged over :data:`DEFAULT_OPTIONS`).
    compiled : run the rk4 step as generated C code (compiled once, cached per user by
        :mod:`models.codegen`); default: when ``dyn`` is compiled (``dyn.compile()``). The
        plugins always evaluate the right-hand side on the CasADi VM (they may need its
        derivatives).

    Returns
    -------
    Trajectory at t with q, qd, qdd (forward dynamics at the samples) and tau (the applied
    torque, passive joints zero), ``interpolation="hermite"``. With a reference,
    ``extra["tracking_error"]`` (N, n) = q_r − q and ``meta["tracking_error"]`` (see
    :func:`tracking_report`). ``meta["limit_violations"]`` lists joint-limit violations (see
    :func:`limit_violations`); meta also holds source="simulate", model, method, rtol, atol.

    Raises
    ------
    ValueError for bad inputs (naming the field); :class:`SimulationError` (a ValueError)
    when the state becomes non-finite or the integrator fails, naming the time.
    """
    wall0 = time.perf_counter()
    if not isinstance(dyn, Dynamics):
        raise ValueError(
            f"simulate: dyn must be a models.Dynamics (from models.derive), got {type(dyn).__name__}"
        )
    n = dyn.n_dof
    robot = dyn.robot
    names = robot.joint_names
    q0 = joint_vector("simulate: q0", q0, n, names=names)
    qd0 = joint_vector("simulate: qd0", qd0, n, names=names)
    try:
        t = np.array(t, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("simulate: t must be a numeric (N,) array of times") from None
    if t.ndim != 1 or t.size < 2:
        raise ValueError(
            f"simulate: t must be a 1-D array of at least 2 times, got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)):
        raise ValueError("simulate: t contains NaN or inf")
    dt = np.diff(t)
    if not np.all(dt > 0):
        i = int(np.flatnonzero(dt <= 0)[0])
        raise ValueError(
            f"simulate: t must be strictly increasing (t[{i}] = {t[i]}, t[{i + 1}] = {t[i + 1]})"
        )
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"simulate: unknown method {method!r} (expected one of {METHODS})")
    rtol = positive("simulate: rtol", rtol)
    atol = positive("simulate: atol", atol)
    if hold not in HOLDS:
        raise ValueError(f"simulate: hold must be one of {HOLDS}, got {hold!r}")
    if max_step is not None:
        max_step = positive("simulate: max_step", max_step)
    if dyn.n_p:
        pv = dyn.parameter_vector(p)
    elif p is not None:
        raise ValueError(f"simulate: model '{dyn.name}' has no parameters, but p was given")
    else:
        pv = np.zeros(0)
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"simulate: options must be a dict, got {type(options).__name__}")
    if torque is not None and controller is not None:
        raise ValueError("simulate: give torque or controller, not both")

    st = _Setup()
    if controller is not None:
        if not isinstance(controller, Controller):
            raise ValueError(
                "simulate: controller must be an ocp controller (PD, GravityCompensatedPD, "
                f"ComputedTorque), got {type(controller).__name__}"
            )
        if reference is None:
            raise ValueError(f"simulate: controller {type(controller).__name__} needs a reference")
        st.controller = controller
        st.model, st.w_ctrl = controller.bind(dyn, pv)
    if reference is not None:
        if not isinstance(reference, Trajectory):
            raise ValueError(
                f"simulate: reference must be an ocp.Trajectory, got {type(reference).__name__}"
            )
        if reference.n_dof != n:
            raise ValueError(f"simulate: reference has {reference.n_dof} joints, the model has {n}")
        need = controller.needs if controller is not None else ("q",)
        missing = [k for k in need if getattr(reference, k) is None]
        if missing:
            who = type(controller).__name__ if controller is not None else "tracking error"
            raise ValueError(f"simulate: reference lacks {missing}, needed by {who}")
        _check_cover("reference", reference, t)
    _classify_torque(st, torque, n, t, q0, qd0)

    # ---- integration grid and per-interval coefficient table U (nu, M)
    knots = st.tau_traj.t if st.kind == "trajectory" else None
    adaptive = method in ("cvodes", "idas")
    grid, idx = _integration_grid(t, knots, max_step)
    M = grid.size
    H = np.diff(grid)
    table = st.kind in ("constant", "trajectory", "callable")
    lay = _Layout(n, table, st.controller is not None, dyn.n_p, st.w_ctrl.size)
    lay.piecewise_constant = st.kind == "callable" or (st.kind == "trajectory" and hold == "zoh")
    w = np.concatenate([pv, st.w_ctrl])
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
    U = np.vstack(cols) if cols else np.zeros((0, M))

    opts = {**DEFAULT_OPTIONS.get(method, {}), **(options or {})}
    if adaptive:
        opts = {"abstol": atol, "reltol": rtol, **_QUIET, **opts}
        if max_step is not None and st.kind != "callable":  # (that path runs in s ∈ [0, 1])
            opts.setdefault("max_step_size", max_step)  # their internal steps too
    elif method in PLUGINS:
        opts = {"show_eval_warnings": False, **opts}

    if compiled is None:
        compiled = dyn.compiled
    meta_compiled = bool(compiled) and method == "rk4"
    entry, rhs, tau_f, step = _functions(dyn, st, lay, meta_compiled)
    meta_compiled = meta_compiled and step.class_name() == "External"
    x0 = np.concatenate([q0, qd0])
    mask = robot.actuated.astype(float)
    try:
        if st.kind == "callable":
            X, U = _run_callable(method, rhs, step, lay, st.callable, x0, grid, w, n, opts)
        elif method == "rk4":
            X = _run_rk4(entry, step, x0, grid, U, w, n)
        else:
            X = _run_plugin(method, rhs, lay, x0, grid, U, w, n, opts)
    except RuntimeError as e:  # a CasADi error we did not anticipate: never a bare traceback
        raise ValueError(f"simulate: integration with '{method}' failed: {e}") from None

    # ---- outputs at the requested times (batched)
    Xs = X[idx]
    q, qd = Xs[:, :n], Xs[:, n:]
    N = t.size
    batch = entry.get("tau_batch") if meta_compiled else None
    if batch is not None:  # a C loop over the samples
        tau_raw = batch([Xs, t[:, None], U[:, idx].T, w], N).reshape(N, n)
    else:
        maps = entry.setdefault("tau_maps", OrderedDict())
        if N not in maps:
            maps[N] = tau_f.map(N)
            while len(maps) > 4:
                maps.popitem(last=False)
        tau_raw = np.asarray(maps[N](Xs.T, t[None, :], U[:, idx], w)).T.reshape(N, n)
    tau = tau_raw * mask
    bad = ~np.all(np.isfinite(tau), axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise _diverged(method, t, Xs, k, n, "the applied torque became non-finite")
    try:
        qdd = dyn.forward_dynamics(q, qd, tau, p=pv if dyn.n_p else None)
    except NonFiniteResult as e:
        raise _diverged(method, t, Xs, e.sample, n, "the acceleration became non-finite") from None

    meta = provenance(
        "simulate",
        robot,
        method=method,
        rtol=rtol if method in ("cvodes", "idas") else None,
        atol=atol if method in ("cvodes", "idas") else None,
        max_step=max_step,
        n_steps=int(M - 1),
        compiled=meta_compiled,
        torque="controller" if st.controller is not None else st.kind,
        hold=hold if st.kind == "trajectory" else None,
        controller=st.controller.describe() if st.controller is not None else None,
        p=pv.tolist(),
        parameter_names=list(dyn.parameter_names),
    )
    if not robot.actuated.all():
        meta["passive_torque_dropped"] = float(
            np.abs(tau_raw[:, ~robot.actuated.astype(bool)]).max()
        )
    extra = {}
    if reference is not None:
        e = reference.sample(t).q - q
        extra["tracking_error"] = e
        meta["tracking_error"] = tracking_report(t, e, names)
    meta["limit_violations"] = limit_violations(robot, t, q, qd, tau)
    meta["wall_time"] = time.perf_counter() - wall0
    return Trajectory(
        t,
        q,
        qd,
        qdd,
        tau,
        joint_names=names,
        joint_units=joint_units_of(robot),
        interpolation="hermite",
        extra=extra,
        meta=meta,
    )


__all__ = ["DEFAULT_OPTIONS", "METHODS", "SimulationError", "State", "limit_violations", "simulate"]
