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

Stiffness: cvodes' default (Adams, functional iteration) needs no Jacobian but converges only
for steps below about 1/ρ, ρ the spectral radius of ∂ẋ/∂x. Joint friction makes ρ large:
the smoothed Coulomb term f_c·tanh(q̇/ε) is a damping of f_c/ε at rest (100 N·m·s/rad for
f_c = 1, ε = 0.01), and on light links ρ reaches 1e5-1e6 /s (xarm7's URDF friction: cvodes
stopped with CV_TOO_MUCH_WORK at t = 0.01 s). So ρ is estimated before the run (finite
differences of the right-hand side at the initial state and at rest, q̇ = 0, where the
friction is stiffest); above :data:`STIFF_RHO`, or when the Adams run fails anyway, cvodes
runs BDF with a Newton iteration (:data:`STIFF_OPTIONS`). ``meta["stiffness"]`` says what
was found and done, ``meta["integrator_options"]`` the options used. Options given in
``options=`` are never overridden.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from models.dynamics import Dynamics, NonFiniteResult
from models.errors import InputError
from ocp.simulation.backends import _run_callable, _run_plugin, _run_rk4
from ocp.simulation.controllers import Controller
from ocp.simulation.errors import SimulationError, State, _diverged
from ocp.simulation.grids import _input_table, _integration_grid, _layout
from ocp.simulation.inputs import METHODS, PLUGINS, _check_arguments, _setup
from ocp.simulation.reports import limit_violations, tracking_report
from ocp.simulation.right_hand_sides import _functions
from ocp.trajectory import Trajectory, joint_units_of, provenance

#: default plugin options; Adams with functional iteration suits non-stiff multibody
#: dynamics (no Jacobian is built). Override with ``options=``.
DEFAULT_OPTIONS = {
    "cvodes": {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"},
}
#: spectral radius [1/s] of ∂ẋ/∂x above which cvodes runs :data:`STIFF_OPTIONS`: time
#: constants under 1 ms. Adams would need steps of ~1/ρ; BDF with Newton costs a Jacobian.
STIFF_RHO = 1e3
STIFF_OPTIONS = {
    "cvodes": {"linear_multistep_method": "bdf", "nonlinear_solver_iteration": "newton"},
}
_QUIET = {"disable_internal_warnings": True, "show_eval_warnings": False}
# rk4 steps per CasADi call: building mapaccum(N) grows faster than N (0.02 s for 1,000
# steps, 0.4 s for 10,000), so long runs are chunks of _CHUNK steps, mapped once and cached.
_CHUNK = 1000


# ---------------------------------------------------------------------- the entry point
def simulate(
    dyn: Dynamics,
    q0: ArrayLike,
    qd0: ArrayLike,
    t: ArrayLike,
    *,
    torque: ArrayLike | Trajectory | Callable | None = None,
    controller: Controller | None = None,
    reference: Trajectory | None = None,
    method: str = "cvodes",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    hold: str = "linear",
    max_step: float | None = None,
    p: ArrayLike | dict | None = None,
    options: dict | None = None,
    compiled: bool | None = None,
) -> Trajectory:
    """Integrate the forward dynamics of ``dyn`` from (q0, qd0) and sample it at ``t``.

    Parameters
    ----------
    dyn : the plant, a :class:`models.Dynamics`.
    q0, qd0 : (n,) initial joint positions [rad or m] and velocities (a scalar broadcasts).
    t : (N,) strictly increasing output times [s], 2 <= N <= ``ocp.trajectory.MAX_SAMPLES``;
        the run starts at t[0].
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
    options : extra CasADi integrator options (merged over :data:`DEFAULT_OPTIONS`; with
        cvodes, a stiff run switches to :data:`STIFF_OPTIONS` unless ``options`` names
        ``linear_multistep_method`` or ``nonlinear_solver_iteration``).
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
    models.errors.InputError
        (a ValueError) for bad inputs, naming the field.
    SimulationError
        (a RobotOcpError and ValueError) when the state becomes non-finite or the
        integrator fails, naming the time.

    Examples
    --------
    >>> dyn = models.derive(models.planar_2r())  # import models, numpy as np
    >>> simulate(dyn, [0.3, -0.2], 0.0, np.linspace(0.0, 1.0, 101)).q.shape
    (101, 2)
    """
    wall0 = time.perf_counter()
    q0, qd0, t, rtol, atol, max_step, pv = _check_arguments(
        dyn, q0, qd0, t, method, rtol, atol, hold, max_step, p, options, torque, controller
    )
    n = dyn.n_dof
    st = _setup(dyn, pv, t, q0, qd0, torque, controller, reference)

    # ---- integration grid and per-interval coefficient table U (nu, M)
    knots = st.tau_traj.t if st.kind == "trajectory" else None
    grid, idx = _integration_grid(t, knots, max_step)
    lay = _layout(st, n, dyn.n_p, hold)
    w = np.concatenate([pv, st.w_ctrl])
    U = _input_table(st, reference, grid, lay, hold)
    opts = _integrator_options(method, options, rtol, atol, max_step, st.kind)

    if compiled is None:
        compiled = dyn.compiled
    meta_compiled = bool(compiled) and method == "rk4"
    entry, rhs, tau_f, step = _functions(dyn, st, lay, meta_compiled)
    meta_compiled = meta_compiled and step.class_name() == "External"
    x0 = np.concatenate([q0, qd0])
    stiffness = {"spectral_radius": _spectral_radius(rhs, x0, n, grid[0], U[:, 0], w)}
    stiffness.update(stiff=stiffness["spectral_radius"] > STIFF_RHO, threshold=STIFF_RHO)
    stiff_opts = _stiff_options(method, options, opts)
    if stiff_opts is not None and stiffness["stiff"]:
        opts, stiff_opts = stiff_opts, None
        stiffness["handled"] = "bdf/newton: spectral radius above threshold"
    try:
        if st.kind == "callable":
            X, U = _run_callable(method, rhs, step, lay, st.callable, x0, grid, w, n, opts)
        elif method == "rk4":
            X = _run_rk4(entry, step, x0, grid, U, w, n, _CHUNK)
        else:
            X, why = _run_plugin(method, rhs, lay, x0, grid, U, w, n, opts, stiff_opts)
            if why:  # the default settings failed; the stiff ones did not
                opts = stiff_opts
                stiffness["handled"] = f"bdf/newton: adams/functional failed ({why})"
    except RuntimeError as e:  # a CasADi error we did not anticipate: never a bare traceback
        raise InputError(
            f"simulate: integration with '{method}' failed: {e}",
            field="simulate: method",
            value=method,
            rule="integrates without a CasADi error",
        ) from None

    # ---- outputs at the requested times (batched)
    Xs = X[idx]
    q, qd = Xs[:, :n], Xs[:, n:]
    batch = entry.get("tau_batch") if meta_compiled else None
    tau_raw = _torque_at_samples(entry, tau_f, batch, Xs, t, U[:, idx], w, n)
    tau = tau_raw * dyn.robot.actuated.astype(float)
    bad = ~np.all(np.isfinite(tau), axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise _diverged(method, t, Xs, k, n, "the applied torque became non-finite")
    try:
        qdd = dyn.forward_dynamics(q, qd, tau, p=pv if dyn.n_p else None)
    except NonFiniteResult as e:
        raise _diverged(method, t, Xs, e.sample, n, "the acceleration became non-finite") from None

    meta = _meta(dyn, st, method, rtol, atol, max_step, hold, pv, grid.size - 1, meta_compiled)
    meta["integrator_options"] = dict(opts) if method in PLUGINS else None
    meta["stiffness"] = {"handled": None, **stiffness}
    return _result(dyn, t, q, qd, qdd, tau, tau_raw, reference, meta, wall0)


def _meta(dyn, st, method, rtol, atol, max_step, hold, pv, n_steps, compiled) -> dict:
    """The provenance of a simulated Trajectory (before its reports are added)."""
    return provenance(
        "simulate",
        dyn.robot,
        method=method,
        rtol=rtol if method in ("cvodes", "idas") else None,
        atol=atol if method in ("cvodes", "idas") else None,
        max_step=max_step,
        n_steps=int(n_steps),
        compiled=compiled,
        torque="controller" if st.controller is not None else st.kind,
        hold=hold if st.kind == "trajectory" else None,
        controller=st.controller.describe() if st.controller is not None else None,
        p=pv.tolist(),
        parameter_names=list(dyn.parameter_names),
    )


def _integrator_options(method, options, rtol, atol, max_step, kind) -> dict:
    """CasADi integrator options: :data:`DEFAULT_OPTIONS` under ``options``, plus the
    tolerances (and step cap) of the adaptive plugins."""
    opts = {**DEFAULT_OPTIONS.get(method, {}), **(options or {})}
    if method in ("cvodes", "idas"):
        opts = {"abstol": atol, "reltol": rtol, **_QUIET, **opts}
        if max_step is not None and kind != "callable":  # (that path runs in s ∈ [0, 1])
            opts.setdefault("max_step_size", max_step)  # their internal steps too
    elif method in PLUGINS:
        opts = {"show_eval_warnings": False, **opts}
    return opts


def _stiff_options(method, options, opts) -> dict | None:
    """``opts`` with :data:`STIFF_OPTIONS` for ``method``, or None when there are none or the
    caller chose the method's iteration in ``options``."""
    stiff = STIFF_OPTIONS.get(method)
    if stiff is None or any(k in (options or {}) for k in stiff):
        return None
    return {**opts, **stiff}


def _spectral_radius(rhs, x0, n, t0, u0, w) -> float:
    """max |λ(∂ẋ/∂x)| [1/s] by central differences at x0 and at rest (q̇ = 0), the larger;
    inf when the right-hand side is not finite there (the run then reports the failure)."""

    def f(x):
        return np.asarray(rhs(x, t0, u0, w)).reshape(-1)

    rho = 0.0
    points = [x0] if not np.any(x0[n:]) else [x0, np.concatenate([x0[:n], np.zeros(n)])]
    with np.errstate(all="ignore"):
        for x in points:
            J = np.empty((2 * n, 2 * n))
            for i in range(2 * n):
                e = 1e-6 * max(1.0, abs(x[i]))
                dx = np.zeros(2 * n)
                dx[i] = e
                J[:, i] = (f(x + dx) - f(x - dx)) / (2 * e)
            if not np.all(np.isfinite(J)):
                return float("inf")
            rho = max(rho, float(np.abs(np.linalg.eigvals(J)).max()))
    return rho


def _torque_at_samples(entry, tau_f, batch, Xs, t, Us, w, n) -> np.ndarray:
    """The torque (N, n) before the passive mask at the output samples: one C loop
    (``batch``) or one mapped CasADi call (the maps cached per plant entry)."""
    N = t.size
    if batch is not None:  # a C loop over the samples
        return batch([Xs, t[:, None], Us.T, w], N).reshape(N, n)
    maps = entry.setdefault("tau_maps", OrderedDict())
    if N not in maps:
        maps[N] = tau_f.map(N)
        while len(maps) > 4:
            maps.popitem(last=False)
    return np.asarray(maps[N](Xs.T, t[None, :], Us, w)).T.reshape(N, n)


def _result(dyn, t, q, qd, qdd, tau, tau_raw, reference, meta, wall0) -> Trajectory:
    """The simulated Trajectory, with the passive-torque, tracking and limit reports."""
    robot = dyn.robot
    names = robot.joint_names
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


__all__ = [
    "DEFAULT_OPTIONS",
    "METHODS",
    "STIFF_OPTIONS",
    "STIFF_RHO",
    "SimulationError",
    "State",
    "limit_violations",
    "simulate",
]
