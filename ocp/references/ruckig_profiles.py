"""Jerk-limited, time-optimal joint references made with ruckig (offline only).

:func:`reference` makes one state-to-state motion; :func:`reference_through` chains such
motions through a sequence of waypoints. Both return a :class:`~ocp.trajectory.Trajectory`
sampled at ``rate`` whose ``interpolation`` is a :class:`RuckigProfiles`: ruckig's
per-phase jerk polynomials evaluated vectorised in numpy (never one ``at_time`` call per
sample), so ``traj.sample(t)`` is exact at any time. ``traj.extra["jerk"]`` holds the jerk.

Only ruckig's offline state-to-state API is used (``Ruckig(n)``, ``InputParameter``,
``Trajectory``, ``calculate``). ``intermediate_positions`` is never set: the community
build sends those to a cloud service, and this toolkit works offline.

Limits are per joint and symmetric: |q̇| <= v_max, |q̈| <= a_max, |q⃛| <= j_max (SI units,
rad or m). ``v_max`` defaults to the robot's velocity limits; URDF has no acceleration or
jerk limits, so ``a_max`` and ``j_max`` must be given.

Sampling: t_k = k / rate for k = 0, 1, ... while t_k < T, plus the end time T itself (the
last interval is shorter unless T is a multiple of 1/rate). With ``discrete=True`` ruckig
rounds T up to a multiple of 1/rate, so the grid is exactly uniform (what an embedded
controller wants; costs at most one sample of time).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from models.errors import InputError
from models.validation import joint_batch, joint_vector, positive, within_limits
from ocp.references.checks import SYNC as SYNC
from ocp.references.checks import (
    _boundary_rates,
    _check_extrema,
    _common,
    _kinematic,
    _robot_of,
)
from ocp.references.profiles import _KERNEL_SOURCE as _KERNEL_SOURCE
from ocp.references.profiles import RuckigProfiles
from ocp.references.profiles import _kernel as _kernel
from ocp.references.state_to_state import _solve
from ocp.trajectory import Trajectory, freeze, provenance, uniform_times

if TYPE_CHECKING:
    from models.description import Robot

MODES = ("stop", "pass")


def _build(fn, trs, names, robot, rate, meta, recipe, limits) -> Any:
    from ocp.trajectory import Trajectory, certify_finite, joint_units_of

    prof = RuckigProfiles(trs)
    prof.recipe = recipe
    prof.limits = limits
    t = uniform_times(prof.duration, rate)
    q, qd, qdd, jerk = prof.evaluate(t)
    for a in (t, q, qd, qdd, jerk):  # ours alone: the Trajectory shares them, no copies
        freeze(a)
    if prof.bounded(t):  # finite coefficients and times: the polynomials are finite
        certify_finite(q, qd, qdd, jerk)
    meta = provenance(
        "ruckig",
        robot,
        function=recipe["function"],
        duration=prof.duration,
        segment_durations=prof.durations.tolist(),
        rate=rate,
        reference_limits=limits.as_dict(),  # kinematic, not joint limits: see feedforward
        **meta,
    )
    units = joint_units_of(robot) if robot is not None else None
    return Trajectory(
        t,
        q,
        qd,
        qdd,
        joint_names=names,
        joint_units=units,
        interpolation=prof,
        extra={"jerk": jerk},
        meta=meta,
    )


# ---------------------------------------------------------------------------- public API


def reference(
    q0: ArrayLike,
    qT: ArrayLike,
    *,
    v_max: ArrayLike | None = None,
    a_max: ArrayLike | None = None,
    j_max: ArrayLike | None = None,
    qd0: ArrayLike = 0.0,
    qdT: ArrayLike = 0.0,
    qdd0: ArrayLike = 0.0,
    qddT: ArrayLike = 0.0,
    sync: str = "time",
    minimum_duration: float | None = None,
    rate: float = 1000.0,
    discrete: bool = False,
    robot: Any = None,
    dyn: Any = None,
) -> Trajectory:
    """Time-optimal jerk-limited motion from (q0, q̇0, q̈0) to (qT, q̇T, q̈T).

    Parameters
    ----------
    q0, qT : (n,) start and target positions [rad or m].
    v_max, a_max, j_max : (n,) or scalar limits (> 0) [rad/s, rad/s², rad/s³ or m/s...].
        ``v_max`` defaults to the robot's velocity limits; ``a_max`` and ``j_max`` are
        required.
    qd0, qdT : (n,) or scalar start and target velocities [rad/s or m/s] (default 0).
    qdd0, qddT : (n,) or scalar start and target accelerations [rad/s² or m/s²] (default 0).
    sync : ``"time"`` (all joints end together), ``"phase"`` (straight line in joint space
        when possible), ``"time_if_necessary"`` or ``"none"`` (each joint as fast as it can).
    minimum_duration : lower bound on the duration [s].
    rate : sampling rate [Hz] of the returned samples (default 1 kHz).
    discrete : round the duration up to a multiple of 1/rate (uniform grid).
    robot, dyn : a models.Robot or models.Dynamics (either keyword): joint names, units,
        default v_max; positions and the whole reference are checked against its position
        limits.

    Returns
    -------
    Trajectory
        (N, n) samples with q, qd, qdd, ``extra["jerk"]`` and exact ``interpolation`` (a
        :class:`RuckigProfiles`); ``meta["duration"]`` [s] is ruckig's and
        ``meta["reference_limits"]`` the kinematic limits it meets (v_max, a_max, j_max and
        the robot's position bounds; not joint limits to judge a table against).

    Raises
    ------
    models.errors.InputError
        (a ValueError) naming the joint and the limit for invalid or unreachable input.

    Examples
    --------
    >>> ref = reference([0.0, 0.0], [1.0, -0.5], v_max=1.0, a_max=2.0, j_max=10.0)
    >>> ref.q.shape, round(ref.duration, 3)
    ((1701, 2), 1.7)
    """
    fn = "ocp.reference"
    robot = _robot_of(robot, dyn)
    q0 = np.array(q0, dtype=float, ndmin=1) if np.ndim(q0) == 0 else q0
    n = int(np.size(q0)) if robot is None else robot.n_dof
    names0 = robot.joint_names if robot is not None else None
    q0 = joint_vector(f"{fn}: q0", q0, n, allow_scalar=False, names=names0)
    qT = joint_vector(f"{fn}: qT", qT, n, allow_scalar=n == 1, names=names0)
    names, vmax, amax, jmax, sync_e, rate, minimum_duration = _common(
        fn, n, robot, v_max, a_max, j_max, sync, rate, minimum_duration
    )
    qd0, qdT, qdd0, qddT = _boundary_rates(fn, names, n, vmax, amax, qd0, qdT, qdd0, qddT)
    if robot is not None:
        within_limits(f"{fn}: q0", q0, robot.limits.q_lower, robot.limits.q_upper, names)
        within_limits(f"{fn}: qT", qT, robot.limits.q_lower, robot.limits.q_upper, names)
    tr = _solve(
        fn,
        names,
        q0,
        qd0,
        qdd0,
        qT,
        qdT,
        qddT,
        vmax,
        amax,
        jmax,
        sync_e,
        minimum_duration,
        rate,
        discrete,
    )
    _check_extrema(fn, names, [tr], [0.0], robot)
    recipe = {
        "function": "reference",
        "q0": q0.tolist(),
        "qT": qT.tolist(),
        "qd0": qd0.tolist(),
        "qdT": qdT.tolist(),
        "qdd0": qdd0.tolist(),
        "qddT": qddT.tolist(),
        "sync": sync,
        "minimum_duration": minimum_duration,
        "discrete": bool(discrete),
    }
    return _build(
        fn,
        [tr],
        names,
        robot,
        rate,
        {"sync": sync},
        recipe,
        _kinematic(names, robot, vmax, amax, jmax),
    )


def pass_velocities(
    waypoints: np.ndarray, durations: np.ndarray, v_max: np.ndarray, scale: float = 1.0
):
    """Heuristic velocities (K, n) at the waypoints for ``reference_through(mode="pass")``.

    With the mean slopes s_k = (w_{k+1} - w_k) / T_k of the stop-to-stop segments
    (T_k their ruckig durations), the velocity of joint j at interior waypoint i is

    * 0 if s_{i-1} and s_i differ in sign or either is zero (the joint reverses or rests);
    * else ``scale`` times their harmonic mean 2 s_{i-1} s_i / (s_{i-1} + s_i), which lies
      between min(|s|) and 2 min(|s|) and so follows the slower neighbour,

    clipped to [-v_max, v_max]; with zero target acceleration every such state is one that
    ruckig can reach. The first and last rows are left 0 (the caller sets them).
    """
    K, n = waypoints.shape
    v = np.zeros((K, n))
    if K < 3:
        return v
    dw = np.diff(waypoints, axis=0)
    T = np.asarray(durations, dtype=float)[:, None]
    s = np.divide(dw, T, out=np.zeros_like(dw), where=T > 0)
    a, b = s[:-1], s[1:]
    same = (a * b) > 0
    hm = np.divide(2 * a * b, a + b, out=np.zeros_like(a), where=same)
    v[1:-1] = np.clip(scale * hm, -v_max, v_max)
    return v


def _waypoints(fn: str, waypoints, robot) -> np.ndarray:
    """The waypoints as a checked (K, n) float array, K >= 2."""
    try:
        W = np.array(waypoints, dtype=float)
    except (TypeError, ValueError):
        raise InputError.not_numeric(f"{fn}: waypoints", waypoints, show=False) from None
    if W.ndim == 1:
        W = W[:, None]
    n = W.shape[1] if W.ndim == 2 else 0
    W = joint_batch(f"{fn}: waypoints", W, n if robot is None else robot.n_dof)
    if W.shape[0] < 2:
        raise InputError(
            f"{fn}: waypoints needs at least 2 rows, got {W.shape[0]}",
            field=f"{fn}: waypoints",
            value=W.shape[0],
            rule="at least 2 rows",
        )
    return W


def _pass_states(fn, names, W, vmax, amax, jmax, sync_e, rate, velocity_scale) -> np.ndarray:
    """The waypoint velocities (K, n) of ``mode="pass"`` (:func:`pass_velocities` on the
    durations of the stop-to-stop segments)."""
    zero = np.zeros(W.shape[1])
    stops = [
        _solve(
            fn,
            names,
            W[k],
            zero,
            zero,
            W[k + 1],
            zero,
            zero,
            vmax,
            amax,
            jmax,
            sync_e,
            None,
            rate,
            False,
        )
        for k in range(W.shape[0] - 1)
    ]
    return pass_velocities(W, np.array([s.duration for s in stops]), vmax, velocity_scale)


def reference_through(
    waypoints: ArrayLike,
    *,
    v_max: ArrayLike | None = None,
    a_max: ArrayLike | None = None,
    j_max: ArrayLike | None = None,
    qd0: ArrayLike = 0.0,
    qdT: ArrayLike = 0.0,
    qdd0: ArrayLike = 0.0,
    qddT: ArrayLike = 0.0,
    mode: str = "stop",
    velocity_scale: float = 1.0,
    sync: str = "time",
    rate: float = 1000.0,
    discrete: bool = False,
    robot: Any = None,
    dyn: Any = None,
) -> Trajectory:
    """A motion through ``waypoints``, chaining state-to-state ruckig segments.

    Never uses ruckig's ``intermediate_positions``.

    Parameters
    ----------
    waypoints : (K, n) positions [rad or m], K >= 2 (a (K,) array for one joint).
    mode : ``"stop"`` (default) comes to rest (q̇ = q̈ = 0) at every interior waypoint;
        ``"pass"`` passes through them with the velocities of :func:`pass_velocities` and
        zero acceleration.
    velocity_scale : factor (> 0) on the ``"pass"`` velocities.
    qd0, qdd0 : (n,) or scalar velocity [rad/s or m/s] and acceleration at the first
        waypoint; qdT, qddT the same at the last (default 0).
    v_max, a_max, j_max, sync, rate, discrete, robot, dyn : as in :func:`reference`.

    Returns
    -------
    Trajectory
        (N, n) samples as from :func:`reference`; ``meta["segment_durations"]`` lists the
        K − 1 segment durations [s], ``meta["waypoint_velocities"]`` the (K, n) velocities
        used.

    Raises
    ------
    models.errors.InputError
        (a ValueError) naming the waypoint, joint or limit for invalid or unreachable input.
    """
    fn = "ocp.reference_through"
    robot = _robot_of(robot, dyn)
    W = _waypoints(fn, waypoints, robot)
    n = W.shape[1]
    if mode not in MODES:
        raise InputError.not_one_of(f"{fn}: mode", mode, MODES)
    velocity_scale = positive(f"{fn}: velocity_scale", velocity_scale)
    names, vmax, amax, jmax, sync_e, rate, _ = _common(
        fn, n, robot, v_max, a_max, j_max, sync, rate, None
    )
    qd0, qdT, qdd0, qddT = _boundary_rates(fn, names, n, vmax, amax, qd0, qdT, qdd0, qddT)
    if robot is not None:
        for k, w in enumerate(W):
            within_limits(
                f"{fn}: waypoints[{k}]", w, robot.limits.q_lower, robot.limits.q_upper, names
            )
    K = W.shape[0]
    V = np.zeros((K, n))
    if mode == "pass" and K > 2:
        V = _pass_states(fn, names, W, vmax, amax, jmax, sync_e, rate, velocity_scale)
    V[0], V[-1] = qd0, qdT
    A = np.zeros((K, n))
    A[0], A[-1] = qdd0, qddT
    trs = [
        _solve(
            fn,
            names,
            W[k],
            V[k],
            A[k],
            W[k + 1],
            V[k + 1],
            A[k + 1],
            vmax,
            amax,
            jmax,
            sync_e,
            None,
            rate,
            discrete,
        )
        for k in range(K - 1)
    ]
    starts = np.concatenate([[0.0], np.cumsum([tr.duration for tr in trs])[:-1]])
    _check_extrema(fn, names, trs, starts, robot)
    recipe = {
        "function": "reference_through",
        "waypoints": W.tolist(),
        "qd0": qd0.tolist(),
        "qdT": qdT.tolist(),
        "qdd0": qdd0.tolist(),
        "qddT": qddT.tolist(),
        "mode": mode,
        "velocity_scale": velocity_scale,
        "sync": sync,
        "discrete": bool(discrete),
    }
    return _build(
        fn,
        trs,
        names,
        robot,
        rate,
        {"sync": sync, "waypoint_velocities": V.tolist()},
        recipe,
        _kinematic(names, robot, vmax, amax, jmax),
    )


def stretched(
    traj: Trajectory, k: float, robot: Robot | None = None, rate: float | None = None
) -> Trajectory:
    """Re-make a ruckig reference for a uniform time stretch t -> k t (k > 0).

    The recipe on the reference's profiles (``traj.interpolation.recipe``) is replayed with limits v/k, a/k², j/k³,
    boundary velocities /k, accelerations /k² and minimum duration ·k, so the result is a
    true ruckig trajectory (time-optimal under the scaled limits), not resampled time.
    It is sampled at ``rate`` (default: the rate the reference was made with).
    """
    prof = getattr(traj, "interpolation", None)
    if not isinstance(prof, RuckigProfiles) or prof.recipe is None:
        raise InputError(
            "stretched: the trajectory was not made by ocp.reference/reference_through",
            field="stretched: traj",
            value=None,
            rule="made by ocp.reference/reference_through",
        )
    recipe, lim = prof.recipe, prof.limits
    k = positive("stretched: k", k)
    common = dict(
        v_max=lim.velocity / k,
        a_max=lim.acceleration / k**2,
        j_max=lim.jerk / k**3,
        qd0=np.asarray(recipe["qd0"]) / k,
        qdT=np.asarray(recipe["qdT"]) / k,
        qdd0=np.asarray(recipe["qdd0"]) / k**2,
        qddT=np.asarray(recipe["qddT"]) / k**2,
        sync=recipe["sync"],
        rate=traj.meta["rate"] if rate is None else rate,
        discrete=recipe["discrete"],
        robot=robot,
    )
    if recipe["function"] == "reference":
        md = recipe.get("minimum_duration")
        out = reference(
            recipe["q0"], recipe["qT"], minimum_duration=None if md is None else md * k, **common
        )
    else:
        out = reference_through(
            recipe["waypoints"],
            mode=recipe["mode"],
            velocity_scale=recipe["velocity_scale"],
            **common,
        )
    if robot is None:
        out = out.replace(joint_names=traj.joint_names, joint_units=traj.joint_units)
        out.meta.update({k_: traj.meta[k_] for k_ in ("model", "model_digest") if k_ in traj.meta})
    return out


__all__ = [
    "RuckigProfiles",
    "pass_velocities",
    "reference",
    "reference_through",
    "stretched",
]
