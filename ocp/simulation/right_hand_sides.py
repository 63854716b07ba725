"""CasADi Functions of a simulation: the right-hand side ẋ = (q̇, FD(q, q̇, τ)), the applied
torque and the rk4 step, cached per plant (and compiled to C on request)."""

from __future__ import annotations

import weakref
from collections import OrderedDict

import casadi as cs

from models.dynamics import Dynamics
from ocp.simulation.grids import _Layout
from ocp.simulation.inputs import _Setup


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
