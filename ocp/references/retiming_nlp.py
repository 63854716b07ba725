"""The non-convex retiming problems, solved by IPOPT through CasADi (see
:mod:`ocp.references.retiming` for the method and why).

* :func:`solve_friction`: the grid problem of :mod:`ocp.references.reachability` (s̈ = a_i
  constant on each interval, bounds at both ends of every interval) with the friction
  torque b_v q' ṡ + f_c tanh(q' ṡ / ε) exact, in the variables ṡ at the nodes (not b = ṡ²,
  so that nothing has an infinite slope at rest) and a_i; objective the exact duration
  Σ 2Δ_i / (ṡ_i + ṡ_{i+1}).
* :func:`solve_jerk`: s̈ continuous, the path jerk s⃛ constant on each interval in time,
  with variables ṡ, s̈ at the nodes and s⃛, Δt per interval; the interval's kinematics
  s_{i+1} − s_i = ṡ Δt + s̈ Δt²/2 + s⃛ Δt³/6 (and for ṡ, s̈) are constraints, the
  objective is Σ Δt, and d³q/dt³ = q''' ṡ³ + 3 q'' ṡ s̈ + q' s⃛ is bounded at both ends of
  every interval. It starts and ends with s̈ = 0.

Each NLP is built once per (number of joints, grid size) and cached: the path's
coefficients, the bounds (as reciprocals, 0 for none), the grid and the friction
coefficients are parameters, the boundary path speeds are variable bounds. Every
bounded quantity enters as its ratio to the bound, within ±(1 − 1e-7).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import casadi as cs
import numpy as np

__all__ = ["solve_friction", "solve_jerk"]

_CACHE: OrderedDict = OrderedDict()
#: Relative weight of the regularisation ∫ s⃛² dt added to the duration in the jerk NLP
#: (scaled by T⁴/S², T the jerk-free duration and S the path length, so that it does not
#: depend on units): it settles s⃛ where the bounds leave it free (at a path's rest ends,
#: where q' = 0) and costs ~1e-4 of the duration elsewhere.
JERK_WEIGHT = 1e-5
_INSIDE = 1.0 - 1e-7
_OPTIONS = {
    "ipopt.print_level": 0,
    "print_time": False,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-9,
    "ipopt.acceptable_tol": 1e-6,
    "ipopt.max_iter": 3000,
    "ipopt.mu_strategy": "adaptive",
}


def _params(N: int, n: int) -> dict[str, cs.SX]:
    P = {k: cs.SX.sym(k, N + 1, n) for k in ("dq", "ddq", "dddq_r", "dddq_l", "A", "B", "C")}
    P |= {k: cs.SX.sym(k, N + 1, n) for k in ("iv", "ia", "ie", "ij")}  # 1/bound, 0: none
    P |= {f"{k}_m": cs.SX.sym(f"{k}_m", N, n) for k in ("dq", "ddq", "dddq", "A", "B", "C")}
    P |= {k: cs.SX.sym(k, N, n) for k in ("iv_m", "ia_m", "ie_m", "ij_m")}
    P["delta"] = cs.SX.sym("delta", N)
    P["visc"] = cs.SX.sym("visc", 1, n)
    P["coul"] = cs.SX.sym("coul", 1, n)
    P["ieps"] = cs.SX.sym("ieps")
    P["wj"] = cs.SX.sym("wj")  # weight of ∫ s⃛² dt (a tiny regularisation)
    return P


def _col(x: cs.SX, n: int) -> cs.SX:
    return cs.repmat(x, 1, n)


def _friction(P, sd: cs.SX, rows: slice | list, n: int) -> cs.SX:
    v = P["dq"][rows, :] * _col(sd, n)
    N1 = v.shape[0]
    return cs.repmat(P["visc"], N1, 1) * v + cs.repmat(P["coul"], N1, 1) * cs.tanh(v * P["ieps"])


def _vec(x: cs.SX) -> cs.SX:
    return cs.vec(x)


def _build(kind: str, N: int, n: int):
    key = (kind, N, n)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    P = _params(N, n)
    dq, ddq, A, B, C = (P[k] for k in ("dq", "ddq", "A", "B", "C"))
    g, lbg, ubg = [], [], []

    def bounded(expr: cs.SX, inv: cs.SX) -> None:
        g.append(_vec(expr * inv))
        m = g[-1].shape[0]
        lbg.append(-_INSIDE * np.ones(m))
        ubg.append(_INSIDE * np.ones(m))

    def equal(expr: cs.SX) -> None:
        g.append(_vec(expr))
        lbg.append(np.zeros(g[-1].shape[0]))
        ubg.append(np.zeros(g[-1].shape[0]))

    lo, hi = slice(0, N), slice(1, N + 1)
    if kind == "friction":
        sd = cs.SX.sym("sd", N + 1)
        a = cs.SX.sym("a", N)
        x = cs.vertcat(sd, a)
        equal(sd[1:] ** 2 - sd[:-1] ** 2 - 2 * P["delta"] * a)
        bounded(dq * _col(sd, n), P["iv"])
        for rows in (lo, hi):
            s_ = sd[rows]
            bounded(dq[rows, :] * _col(a, n) + ddq[rows, :] * _col(s_**2, n), P["ia"][rows, :])
            tau = (
                A[rows, :] * _col(a, n)
                + B[rows, :] * _col(s_**2, n)
                + C[rows, :]
                + _friction(P, s_, rows, n)
            )
            bounded(tau, P["ie"][rows, :])
        f = cs.sum1(2 * P["delta"] / (sd[:-1] + sd[1:]))
    else:
        sd = cs.SX.sym("sd", N + 1)
        sdd = cs.SX.sym("sdd", N + 1)
        jk = cs.SX.sym("jk", N)
        dt = cs.SX.sym("dt", N)
        x = cs.vertcat(sd, sdd, jk, dt)
        s0, a0 = sd[:-1], sdd[:-1]
        equal(s0 * dt + a0 * dt**2 / 2 + jk * dt**3 / 6 - P["delta"])
        equal(s0 + a0 * dt + jk * dt**2 / 2 - sd[1:])
        equal(a0 + jk * dt - sdd[1:])
        bounded(dq * _col(sd, n), P["iv"])
        bounded(dq * _col(sdd, n) + ddq * _col(sd**2, n), P["ia"])
        bounded(
            A * _col(sdd, n) + B * _col(sd**2, n) + C + _friction(P, sd, slice(None), n), P["ie"]
        )
        for rows, third in ((lo, P["dddq_r"]), (hi, P["dddq_l"])):
            s_, a_ = sd[rows], sdd[rows]
            jerk = (
                third[rows, :] * _col(s_**3, n)
                + 3 * ddq[rows, :] * _col(s_ * a_, n)
                + dq[rows, :] * _col(jk, n)
            )
            bounded(jerk, P["ij"][rows, :])
        # and at each interval's middle in time, with the path's coefficients at the s
        # where the previous solution (or the warm start) was then
        h = dt / 2
        sm = s0 + a0 * h + jk * h**2 / 2
        am = a0 + jk * h
        M = {k: P[f"{k}_m"] for k in ("dq", "ddq", "dddq", "A", "B", "C")}
        rows = slice(None)
        bounded(M["dq"] * _col(sm, n), P["iv_m"])
        bounded(M["dq"] * _col(am, n) + M["ddq"] * _col(sm**2, n), P["ia_m"])
        vm = M["dq"] * _col(sm, n)
        fr = cs.repmat(P["visc"], N, 1) * vm + cs.repmat(P["coul"], N, 1) * cs.tanh(vm * P["ieps"])
        bounded(M["A"] * _col(am, n) + M["B"] * _col(sm**2, n) + M["C"] + fr, P["ie_m"])
        jerk = M["dddq"] * _col(sm**3, n) + 3 * M["ddq"] * _col(sm * am, n) + M["dq"] * _col(jk, n)
        bounded(jerk, P["ij_m"])
        f = cs.sum1(dt) + P["wj"] * cs.sum1(jk**2 * dt)
    order = list(P)
    p = cs.vertcat(*[cs.vec(P[k]) for k in order])
    solver = cs.nlpsol(
        f"retime_{kind}", "ipopt", {"x": x, "p": p, "f": f, "g": cs.vertcat(*g)}, _OPTIONS
    )
    built = (solver, order, np.concatenate(lbg), np.concatenate(ubg))
    _CACHE[key] = built
    if len(_CACHE) > 8:
        _CACHE.popitem(last=False)
    return built


def _inverse(lim: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.where(np.isfinite(lim), 1.0 / lim, 0.0)


def _parameter_vector(nodes: Any, order: list[str]) -> np.ndarray:
    n = nodes.dq.shape[1]
    vals = {
        "dq": nodes.dq,
        "ddq": nodes.ddq,
        "dddq_r": nodes.dddq_right,
        "dddq_l": nodes.dddq_left,
        "A": nodes.A,
        "B": nodes.B,
        "C": nodes.C,
        "iv": _inverse(nodes.limit("velocity")),
        "ia": _inverse(nodes.limit("acceleration")),
        "ie": _inverse(nodes.limit("effort")),
        "ij": _inverse(nodes.limit("jerk")),
        "delta": nodes.delta,
        **_midpoint_values(nodes),
        "visc": nodes.viscous.reshape(1, n),
        "coul": nodes.coulomb.reshape(1, n),
        "ieps": np.array([1.0 / nodes.eps]),
        "wj": np.array([JERK_WEIGHT * nodes.jerk_scale]),
    }
    return np.concatenate([np.asarray(vals[k], dtype=float).reshape(-1, order="F") for k in order])


def _midpoint_values(nodes: Any) -> dict[str, np.ndarray]:
    """The midpoint parameters (N, n): path coefficients at ``nodes.mid`` (or zeros
    before any are set) and the stricter bound of the interval's two nodes."""
    N, n = nodes.delta.size, nodes.dq.shape[1]
    mid = getattr(nodes, "mid", None)
    out = {}
    for k in ("dq", "ddq", "dddq", "A", "B", "C"):
        out[f"{k}_m"] = np.zeros((N, n)) if mid is None else mid[k]
    for key, kind in (
        ("iv_m", "velocity"),
        ("ia_m", "acceleration"),
        ("ie_m", "effort"),
        ("ij_m", "jerk"),
    ):
        inv = _inverse(nodes.limit(kind))
        out[key] = np.maximum(inv[:-1], inv[1:])
    return out


def _stats(solver) -> dict:
    st = solver.stats()
    return {
        "status": str(st.get("return_status", "")),
        "success": bool(st.get("success", False)),
        "iterations": int(st.get("iter_count", -1)),
    }


def solve_friction(nodes: Any, b: np.ndarray, a: np.ndarray, sd0: float, sdT: float):
    """(ṡ (N+1,), a (N,), stats) with friction exact at the nodes, warm-started from the
    frictionless (b, a)."""
    N, n = nodes.delta.size, nodes.dq.shape[1]
    solver, order, lbg, ubg = _build("friction", N, n)
    sd = np.sqrt(np.maximum(b, 0.0))
    x0 = np.concatenate([sd, a])
    lbx = np.concatenate([np.zeros(N + 1), -np.inf * np.ones(N)])
    ubx = np.inf * np.ones(2 * N + 1)
    lbx[0] = ubx[0] = sd0
    lbx[N] = ubx[N] = sdT
    r = solver(x0=x0, p=_parameter_vector(nodes, order), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    x = np.asarray(r["x"]).reshape(-1)
    return np.maximum(x[: N + 1], 0.0), x[N + 1 :], _stats(solver)


def solve_jerk(
    nodes: Any,
    b: np.ndarray,
    a: np.ndarray,
    sd0: float,
    sdT: float,
    warm=None,
    free: tuple[bool, bool] = (False, False),
):
    """(ṡ (N+1,), s̈ (N+1,), s⃛ (N,), Δt (N,), stats), warm-started from ``warm`` (a
    previous solution's tuple) or from the jerk-free (b, a). An end marked ``free`` (the
    path is at rest there: q' = 0) has ṡ and s̈ free, as q̇ = q̈ = 0 there anyway; the
    others have the given ṡ and s̈ = 0."""
    N, n = nodes.delta.size, nodes.dq.shape[1]
    solver, order, lbg, ubg = _build("jerk", N, n)
    if warm is None:
        sd = np.sqrt(np.maximum(b, 0.0))
        sd = np.maximum(sd, 1e-3 * max(sd.max(), 1e-9))
        sd[0] = sd[1] if free[0] else sd0
        sd[-1] = sd[-2] if free[1] else sdT
        dt = 2.0 * nodes.delta / (sd[:-1] + sd[1:])
        sdd = np.zeros(N + 1)
        sdd[1:-1] = 0.5 * (a[:-1] + a[1:])
        jk = np.diff(sdd) / dt
        x0 = np.concatenate([sd, sdd, jk, dt])
    else:
        x0 = np.concatenate(warm[:4])
    lbx = np.concatenate([np.zeros(N + 1), -np.inf * np.ones(2 * N + 1), 1e-12 * np.ones(N)])
    ubx = np.inf * np.ones(4 * N + 2)
    if not free[0]:
        lbx[0] = ubx[0] = sd0
        lbx[N + 1] = ubx[N + 1] = 0.0
    if not free[1]:
        lbx[N] = ubx[N] = sdT
        lbx[2 * N + 1] = ubx[2 * N + 1] = 0.0
    r = solver(x0=x0, p=_parameter_vector(nodes, order), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    x = np.asarray(r["x"]).reshape(-1)
    sd, sdd = x[: N + 1], x[N + 1 : 2 * N + 2]
    jk, dt = x[2 * N + 2 : 3 * N + 2], x[3 * N + 2 :]
    return np.maximum(sd, 0.0), sdd, jk, dt, _stats(solver)
