"""The one spec -> objects adapter: a (validated) spec section becomes a models.Robot,
its Dynamics and parameter vector, an ocp.Problem, a ruckig reference or a controller.

Worker processes keep the models they built (module-level caches), so a sweep builds
each model once per worker.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ocp.experiments.store import _canonical, _model_identity

_DYNAMICS: dict[str, Any] = {}


def _model_key(model: dict) -> str:
    m = {k: v for k, v in _model_identity(model).items() if k != "payload_mass"}
    m["has_payload"] = "payload_mass" in model
    return _canonical(m)


def build_robot(model: dict):
    """A models.Robot from a (validated) model spec section."""
    import models
    from models.catalogue import CATALOGUE

    if "builtin" in model:
        params = dict(model.get("params", {}))
        fn = CATALOGUE[model["builtin"]]
        robot = fn(**params)
    else:
        robot = models.from_urdf(
            model["urdf"], base=model.get("base"), tip=model.get("tip"), locked=model.get("locked")
        )
    for key in ("viscous", "coulomb", "armature"):
        if key not in model:
            continue
        value = model[key]
        if isinstance(value, dict):
            for jname, v in value.items():
                robot = robot.replace_joint(jname, **{key: v})
        else:
            robot = robot.with_joint_values(**{key: value})
    return robot


def build_dynamics(model: dict):
    """Dynamics for a model spec, cached per process (payload mass stays a parameter)."""
    import models

    key = _model_key(model)
    dyn = _DYNAMICS.get(key)
    if dyn is None:
        robot = build_robot(model)
        params = {"payload_mass": float(model["payload_mass"])} if "payload_mass" in model else None
        dyn = models.derive(robot, parameters=params)
        if model.get("compile"):
            dyn.compile()
        _DYNAMICS[key] = dyn
    return dyn


def _p_of(dyn, model: dict):
    return (
        dyn.parameter_vector(payload_mass=model["payload_mass"])
        if "payload_mass" in model
        else None
    )


def _free(v):
    if isinstance(v, list):
        return [np.nan if x is None else x for x in v]
    return np.nan if v is None else v


def _held(reference, t: np.ndarray):
    """``reference`` on the grid ``t`` (n_t,), holding its final state once it has ended
    (a set-point after the motion), as a controller's reference does."""
    from ocp.trajectory import Trajectory

    inside = t <= reference.t[-1]
    s = reference.sample(t[inside]) if inside.any() else None
    n_hold = int((~inside).sum())

    def stack(name: str, zero: bool) -> np.ndarray:
        last = np.zeros((1, reference.n_dof)) if zero else reference.q[-1:]
        parts = ([getattr(s, name)] if s is not None else []) + [np.repeat(last, n_hold, 0)]
        return np.concatenate(parts)

    return Trajectory(
        t,
        q=stack("q", False),
        qd=stack("qd", True),
        qdd=stack("qdd", True),
        joint_names=reference.joint_names,
        joint_units=reference.joint_units,
        meta=dict(reference.meta),
    )
