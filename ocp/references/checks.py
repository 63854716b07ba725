"""Checks of the inputs of :func:`~ocp.references.ruckig_profiles.reference` and
:func:`~ocp.references.ruckig_profiles.reference_through`: the robot, the limits, the
boundary states and the position extrema of the result."""

from __future__ import annotations

import numpy as np
import ruckig

from models.description import Limits
from models.errors import InputError
from models.validation import joint_vector, positive

SYNC = {
    "time": ruckig.Synchronization.Time,
    "phase": ruckig.Synchronization.Phase,
    "time_if_necessary": ruckig.Synchronization.TimeIfNecessary,
    "none": ruckig.Synchronization.No,
}


def _robot_of(robot, dyn=None):
    if robot is not None and dyn is not None:
        raise InputError.not_both(
            None, "robot=", "dyn=", field="robot, dyn", rule="robot= or dyn=, not both"
        )
    robot = dyn if robot is None else robot
    if robot is None:
        return None
    r = getattr(robot, "robot", robot)  # a models.Dynamics carries its Robot
    from models.description import Robot

    if not isinstance(r, Robot):
        kinds = "a models.Robot or models.Dynamics"
        raise InputError.wrong_type("robot", robot, kinds, rule=kinds)
    return r


def _limits(fn, n, names, robot, v_max, a_max, j_max):
    out = {}
    for field, value in (("v_max", v_max), ("a_max", a_max), ("j_max", j_max)):
        if value is None:
            if field == "v_max" and robot is not None:
                value = robot.limits.velocity
                bad = ~np.isfinite(value)
                if bad.any():
                    i = int(np.flatnonzero(bad)[0])
                    raise InputError.of(
                        fn,
                        "v_max",
                        f"v_max not given and joint '{names[i]}' has no velocity limit in the robot model",
                        None,
                        "required without a robot velocity limit",
                    )
            else:
                why = (
                    "(URDF has no acceleration or jerk limits)"
                    if field != "v_max"
                    else "(or pass robot= to use its velocity limits)"
                )
                raise InputError.of(fn, field, f"{field} is required {why}", None, "required")
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError.not_numeric(f"{fn}: {field}", value) from None
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        if arr.shape != (n,):
            raise InputError.bad_shape(
                f"{fn}: {field}",
                arr,
                f"({n},) or be a scalar",
                f"shape {arr.shape}",
                rule=f"shape ({n},) or a scalar",
            )
        for i in range(n):
            if not (np.isfinite(arr[i]) and arr[i] > 0):
                raise InputError(
                    f"{fn}: {field} for joint '{names[i]}' must be positive and finite, got {arr[i]}",
                    field=f"{fn}: {field} for joint '{names[i]}'",
                    value=float(arr[i]),
                    rule="positive and finite",
                )
        out[field] = arr
    return out["v_max"], out["a_max"], out["j_max"]


def _check_state(fn, names, what, vec, bound, bound_name):
    for i in range(len(names)):
        if abs(vec[i]) > bound[i] * (1 + 1e-12):
            raise InputError(
                f"{fn}: {what} of joint '{names[i]}' is {vec[i]:.6g}, beyond {bound_name} = {bound[i]:.6g}",
                field=f"{fn}: {what} of joint '{names[i]}'",
                value=float(vec[i]),
                rule=f"|{what}| <= {bound_name}",
            )


def _sync(fn, sync):
    if sync not in SYNC:
        raise InputError.not_one_of(f"{fn}: sync", sync, list(SYNC))
    return SYNC[sync]


def _check_extrema(fn, names, trs, starts, robot):
    if robot is None:
        return
    lo, up = robot.limits.q_lower, robot.limits.q_upper
    for tr, t0 in zip(trs, starts):
        for i, e in enumerate(tr.position_extrema):
            if e.min < lo[i] - 1e-9:
                raise _leaves(fn, names[i], e.min, "lower", lo[i], t0 + e.t_min)
            if e.max > up[i] + 1e-9:
                raise _leaves(fn, names[i], e.max, "upper", up[i], t0 + e.t_max)


def _leaves(fn, name, q, side, limit, t):
    """The InputError of a reference whose position ``q`` at ``t`` [s] passes joint
    ``name``'s ``side`` ("lower" or "upper") position ``limit``."""
    past, within = ("<", ">=") if side == "lower" else (">", "<=")
    return InputError(
        f"{fn}: the reference leaves joint '{name}' position limits: q = {q:.6g} {past} {side} "
        f"limit {limit:.6g} at t = {t:.4g} s",
        field=f"{fn}: reference, joint '{name}'",
        value=float(q),
        rule=f"q {within} {side} position limit",
    )


def _common(fn, n, robot, v_max, a_max, j_max, sync, rate, minimum_duration):
    names = robot.joint_names if robot is not None else [f"joint{i}" for i in range(n)]
    if robot is not None and robot.n_dof != n:
        raise InputError(
            f"{fn}: the robot has {robot.n_dof} joints, but the positions have {n}",
            field=f"{fn}: positions",
            value=n,
            rule=f"{robot.n_dof} joints, as the robot",
        )
    vmax, amax, jmax = _limits(fn, n, names, robot, v_max, a_max, j_max)
    rate = positive(f"{fn}: rate", rate)
    if minimum_duration is not None:
        minimum_duration = positive(f"{fn}: minimum_duration", minimum_duration, allow_zero=True)
    return names, vmax, amax, jmax, _sync(fn, sync), rate, minimum_duration


def _kinematic(names, robot, vmax, amax, jmax) -> Limits:
    """The Limits a ruckig reference meets: the robot's position bounds (if any) and the
    velocity, acceleration and jerk it was made with."""
    base = robot.limits if robot is not None else Limits(names)
    return base.replace(velocity=vmax, acceleration=amax, jerk=jmax, effort=None)


def _boundary_rates(fn, names, n, vmax, amax, qd0, qdT, qdd0, qddT):
    """Boundary velocities and accelerations as (n,) arrays, checked against the limits."""
    out = []
    for key, value, bound, bname in (
        ("qd0", qd0, vmax, "v_max"),
        ("qdT", qdT, vmax, "v_max"),
        ("qdd0", qdd0, amax, "a_max"),
        ("qddT", qddT, amax, "a_max"),
    ):
        v = joint_vector(f"{fn}: {key}", value, n, names=names)
        _check_state(fn, names, key, v, bound, bname)
        out.append(v)
    return out
