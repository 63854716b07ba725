"""Input classification for :func:`ocp.simulation.integrators.simulate`.

The checks of its arguments, the kind of torque input (none, constant, Trajectory,
symbolic or Python callable) and the per-step call of a Python callable torque.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as cs
import numpy as np

from models.dynamics import Dynamics
from models.errors import InputError
from models.validation import joint_vector, positive
from ocp.simulation.controllers import Controller
from ocp.trajectory import MAX_SAMPLES, Trajectory

METHODS = ("cvodes", "idas", "rk", "collocation", "rk4")
PLUGINS = ("cvodes", "idas", "rk", "collocation")
HOLDS = ("linear", "zoh")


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
            raise InputError.of(
                "simulate",
                "torque",
                "torque Trajectory has no tau",
                torque,
                "a Trajectory with tau",
            )
        if torque.n_dof != n:
            raise InputError.joint_count(
                "simulate: torque", "simulate: torque Trajectory", torque.n_dof, n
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
        raise InputError(
            f"simulate: {field} covers [{traj.t[0]:g}, {traj.t[-1]:g}] s but t spans "
            f"[{t[0]:g}, {t[-1]:g}] s (it must cover the whole simulation)",
            field=f"simulate: {field}",
            value=(float(traj.t[0]), float(traj.t[-1])),
            rule="covers t",
        )


def _call_torque(f, t, q, qd, n):
    try:
        out = f(float(t), q.copy(), qd.copy())
        tau = np.asarray(out, dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        detail = f"torque callable failed at t = {t:.6g} s: {e}"
        raise InputError.of(
            "simulate", "torque", detail, float(t), "a callable that works at every step"
        ) from None
    if tau.size == 1 and n > 1:
        raise InputError(
            f"simulate: torque callable must return shape ({n},), got a scalar",
            field="simulate: torque",
            value=tau,
            rule=f"returns shape ({n},)",
        )
    if tau.shape != (n,):
        raise InputError(
            f"simulate: torque callable must return shape ({n},), got {tau.shape}",
            field="simulate: torque",
            value=tau,
            rule=f"returns shape ({n},)",
        )
    if not np.all(np.isfinite(tau)):
        raise InputError(
            f"simulate: torque callable returned NaN or inf at t = {t:.6g} s: {tau}",
            field="simulate: torque",
            value=tau,
            rule="returns finite values",
        )
    return tau


def _check_arguments(
    dyn, q0, qd0, t, method, rtol, atol, hold, max_step, p, options, torque, controller
):
    """The checked scalar and vector arguments of simulate:
    (q0 (n,), qd0 (n,), t (N,), rtol, atol, max_step, p vector)."""
    if not isinstance(dyn, Dynamics):
        raise InputError.not_dynamics("simulate: dyn", dyn, rule="a models.Dynamics")
    n = dyn.n_dof
    names = dyn.robot.joint_names
    q0 = joint_vector("simulate: q0", q0, n, names=names)
    qd0 = joint_vector("simulate: qd0", qd0, n, names=names)
    t = _check_times(t)
    if not isinstance(method, str) or method not in METHODS:
        raise InputError(
            f"simulate: unknown method {method!r} (expected one of {METHODS})",
            field="simulate: method",
            value=method,
            rule=f"one of {METHODS}",
        )
    rtol = positive("simulate: rtol", rtol)
    atol = positive("simulate: atol", atol)
    if hold not in HOLDS:
        raise InputError.not_one_of("simulate: hold", hold, HOLDS)
    if max_step is not None:
        max_step = positive("simulate: max_step", max_step)
    if dyn.n_p:
        pv = dyn.parameter_vector(p)
    elif p is not None:
        raise InputError.no_parameters("simulate", dyn.name, p)
    else:
        pv = np.zeros(0)
    if options is not None and not isinstance(options, dict):
        raise InputError.wrong_type("simulate: options", options, "a dict", rule="a dict")
    if torque is not None and controller is not None:
        raise InputError.not_both(
            "simulate", "torque", "controller", field="simulate: torque, controller"
        )
    return q0, qd0, t, rtol, atol, max_step, pv


def _check_times(t) -> np.ndarray:
    """The output times as a strictly increasing, finite (N,) float array,
    2 <= N <= :data:`~ocp.trajectory.MAX_SAMPLES`."""
    try:
        t = np.array(t, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            "simulate: t must be a numeric (N,) array of times",
            field="simulate: t",
            value=t,
            rule="numeric",
        ) from None
    if t.ndim != 1 or t.size < 2:
        raise InputError(
            f"simulate: t must be a 1-D array of at least 2 times, got shape {t.shape}",
            field="simulate: t",
            value=t.shape,
            rule="1-D, at least 2 times",
        )
    if t.size > MAX_SAMPLES:
        raise InputError(
            f"simulate: t has {t.size} samples; at most {MAX_SAMPLES} (use fewer output "
            "times: a coarser grid or a shorter span)",
            field="simulate: t",
            value=t.size,
            rule=f"at most {MAX_SAMPLES} samples",
        )
    if not np.all(np.isfinite(t)):
        raise InputError(
            "simulate: t contains NaN or inf", field="simulate: t", value=None, rule="finite"
        )
    dt = np.diff(t)
    if not np.all(dt > 0):
        i = int(np.flatnonzero(dt <= 0)[0])
        raise InputError(
            f"simulate: t must be strictly increasing (t[{i}] = {t[i]}, t[{i + 1}] = {t[i + 1]})",
            field="simulate: t",
            value=i,
            rule="strictly increasing",
        )
    return t


def _setup(dyn, pv, t, q0, qd0, torque, controller, reference) -> _Setup:
    """The checked controller, reference and torque input of simulate, as a :class:`_Setup`."""
    n = dyn.n_dof
    st = _Setup()
    if controller is not None:
        if not isinstance(controller, Controller):
            raise InputError(
                "simulate: controller must be an ocp controller (PD, GravityCompensatedPD, "
                f"ComputedTorque), got {type(controller).__name__}",
                field="simulate: controller",
                value=controller,
                rule="an ocp controller",
            )
        if reference is None:
            raise InputError(
                f"simulate: controller {type(controller).__name__} needs a reference",
                field="simulate: reference",
                value=None,
                rule="required with a controller",
            )
        st.controller = controller
        st.model, st.w_ctrl = controller.bind(dyn, pv)
    if reference is not None:
        if not isinstance(reference, Trajectory):
            raise InputError.wrong_type(
                "simulate: reference", reference, "an ocp.Trajectory", rule="an ocp.Trajectory"
            )
        if reference.n_dof != n:
            raise InputError.joint_count(
                "simulate: reference", "simulate: reference", reference.n_dof, n
            )
        need = controller.needs if controller is not None else ("q",)
        missing = [k for k in need if getattr(reference, k) is None]
        if missing:
            who = type(controller).__name__ if controller is not None else "tracking error"
            raise InputError(
                f"simulate: reference lacks {missing}, needed by {who}",
                field="simulate: reference",
                value=missing,
                rule=f"has the fields {who} needs",
            )
        _check_cover("reference", reference, t)
    _classify_torque(st, torque, n, t, q0, qd0)
    return st
