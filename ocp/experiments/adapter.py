"""The one spec -> objects adapter: a (validated) spec section becomes a models.Robot,
its Dynamics and parameter vector, an ocp.Problem, a ruckig reference or a controller.

Only this module builds robots from a spec's ``[model]`` section. Robots and Dynamics
are cached per process, keyed by the model section with a URDF counted by its content
(editing the file is a new key, moving the project folder is not), so a sweep builds
each model once per worker and the validation's dry build and the run share them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ocp.experiments.store import _canonical, _model_identity
from ocp.trajectory import uniform_times

#: Model-section keys that are joint values applied to a built robot (by joint name).
FRICTION_KEYS = ("viscous", "coulomb", "armature")
#: ... and the drives table (``[model.drives]``), applied after them.
JOINT_VALUE_KEYS = (*FRICTION_KEYS, "drives")
#: Controller gains when a spec gives none, and a simulate reference's ruckig limits.
DEFAULT_GAINS = {"Kp": 100.0, "Kd": 20.0}
DEFAULT_REFERENCE_LIMITS = {"v_max": 1.0, "a_max": 2.0, "j_max": 10.0}

_ROBOTS: dict[str, Any] = {}
_DYNAMICS: dict[str, Any] = {}


def _model_key(model: dict) -> str:
    """The cache key of a model's Dynamics (the payload mass stays a parameter)."""
    m = {k: v for k, v in _model_identity(model).items() if k != "payload_mass"}
    m["has_payload"] = "payload_mass" in model
    return _canonical(m)


def _robot_key(model: dict) -> str:
    core = {k: v for k, v in model.items() if k not in ("payload_mass", "compile")}
    return _canonical(_model_identity(core))


def base_robot(model: dict):
    """The robot of a model section without its friction tables (cached): what the
    catalogue or the URDF gives, with the section's locked joints frozen."""
    bare = {k: v for k, v in model.items() if k not in JOINT_VALUE_KEYS}
    key = _robot_key(bare)
    robot = _ROBOTS.get(key)
    if robot is None:
        import models
        from models.catalogue import CATALOGUE

        if "builtin" in bare:
            robot = CATALOGUE[bare["builtin"]](**dict(bare.get("params", {})))
        else:
            robot = models.from_urdf(
                bare["urdf"], base=bare.get("base"), tip=bare.get("tip"), locked=bare.get("locked")
            )
        _ROBOTS[key] = robot
    return robot


def build_robot(model: dict):
    """A models.Robot from a (validated) model spec section (cached)."""
    key = _robot_key(model)
    robot = _ROBOTS.get(key)
    if robot is None:
        robot = base_robot(model)
        for fk in FRICTION_KEYS:
            if fk not in model:
                continue
            value = model[fk]
            if isinstance(value, dict):
                for jname, v in value.items():
                    robot = robot.replace_joint(jname, **{fk: v})
            else:
                robot = robot.with_joint_values(**{fk: value})
        if "drives" in model:
            robot = with_drives(robot, model["drives"])
        _ROBOTS[key] = robot
    return robot


def drive_fields(drives: dict, joint_names) -> dict[str, dict]:
    """Joint name -> its models.Drive fields from a ``[model.drives]`` table: a number
    applies to every joint, a table to the joints it names; ``stall_torque`` and
    ``no_load_speed`` become the linear ``torque_speed`` envelope. Joints with no
    ``gear_ratio`` get no drive (and must have no other drive field: ValueError)."""
    out: dict[str, dict] = {}
    for j in joint_names:
        fields = {}
        for k, v in drives.items():
            x = v.get(j) if isinstance(v, dict) else v
            if x is not None:
                fields[k] = x
        if not fields:
            continue
        if "gear_ratio" not in fields:
            raise ValueError(
                f"joint '{j}' has drive fields {sorted(fields)} but no gear_ratio "
                "(model.drives.gear_ratio)"
            )
        if "stall_torque" in fields or "no_load_speed" in fields:
            ts, w0 = fields.pop("stall_torque", None), fields.pop("no_load_speed", None)
            if ts is None or w0 is None:
                raise ValueError(
                    f"joint '{j}': the linear torque-speed envelope needs both stall_torque "
                    "and no_load_speed (model.drives)"
                )
            fields["torque_speed"] = {"stall_torque": ts, "no_load_speed": w0}
        out[j] = fields
    return out


def with_drives(robot, drives: dict):
    """``robot`` with the drives of a ``[model.drives]`` table (see :func:`drive_fields`)."""
    import models

    for j, fields in drive_fields(drives, robot.joint_names).items():
        robot = robot.replace_joint(j, drive=models.Drive(**fields))
    return robot


def joint_types(model: dict | None) -> dict[str, str]:
    """Joint name -> "revolute" or "prismatic" for the moving joints of a model section,
    locked ones included (from the robot before locking); {} when it does not build."""
    if not isinstance(model, dict) or not ({"builtin", "urdf"} & set(model)):
        return {}
    unlocked = {k: v for k, v in model.items() if k not in ("locked", *JOINT_VALUE_KEYS)}
    try:
        robot = base_robot(unlocked)
    except Exception:  # a model that no longer builds (an error case): unknown
        return {}
    return {j.name: j.type for j in robot.joints}


def build_dynamics(model: dict):
    """Dynamics for a model spec, cached per process (payload mass stays a parameter)."""
    key = _model_key(model)
    dyn = _DYNAMICS.get(key)
    if dyn is None:
        import models

        robot = build_robot(model)
        params = {"payload_mass": float(model["payload_mass"])} if "payload_mass" in model else None
        dyn = models.derive(robot, parameters=params)
        if model.get("compile"):
            dyn.compile()
        _DYNAMICS[key] = dyn
    return dyn


def _p_of(dyn, model: dict, extra_payload: float = 0.0):
    """The parameter vector of the section's payload (None without one)."""
    if "payload_mass" not in model:
        return None
    return dyn.parameter_vector(payload_mass=model["payload_mass"] + extra_payload)


def _free(v):
    if isinstance(v, list):
        return [np.nan if x is None else x for x in v]
    return np.nan if v is None else v


def solve_horizon(o: dict):
    """``task.solve.T`` as ocp.Problem takes it: a number, or (T_min, T_max)."""
    return tuple(o["T"]) if isinstance(o["T"], list) else o["T"]


def solve_limits(o: dict) -> dict | None:
    """``task.solve.limits`` as arrays (None when the spec gives none: the robot's)."""
    return {k: np.asarray(v, dtype=float) for k, v in o.get("limits", {}).items()} or None


def solve_boundary(o: dict) -> dict:
    """The boundary states of ``task.solve`` ("free" entries as NaN)."""
    return {k: _free(o[k]) for k in ("q0", "qT", "qd0", "qdT")}


def _at_spec(field: str, e: Exception) -> Exception:
    """``e`` (an InputError) about the spec's ``field`` (a dotted path below task.solve)."""
    from models.errors import InputError

    if not isinstance(e, InputError):
        return e
    detail = str(e).split(": ", 1)[-1] if ": " in str(e) else str(e)
    return InputError(
        f"adapter: {field}: {detail}", field=f"adapter: {field}", value=e.value, rule=e.rule
    )


def build_target(t: dict):
    """The ocp.FramePose of one ``[[task.solve.targets]]`` table."""
    import ocp
    from models.spatial import rpy_to_matrix

    rotation = t.get("rotation")
    if "rpy" in t:
        rotation = rpy_to_matrix(np.asarray(t["rpy"], dtype=float))
    at = t.get("at", "end")
    return ocp.FramePose(t["frame"], position=t.get("position"), rotation=rotation, at=at)


def build_obstacle(ob: dict):
    """The ocp.Sphere, ocp.Box or ocp.HalfSpace of one ``[[task.solve.obstacles]]`` table
    (a sphere's size is its radius, a box's its half extents; a half-space's plane goes
    through center with the outward normal)."""
    import ocp
    from models.spatial import rpy_to_matrix

    c = np.asarray(ob["center"], dtype=float)
    if ob["kind"] == "sphere":
        return ocp.Sphere(c, ob["size"])
    if ob["kind"] == "box":
        R = rpy_to_matrix(np.asarray(ob["rpy"], dtype=float)) if "rpy" in ob else None
        return ocp.Box(c, ob["size"], rotation=R)
    n = np.asarray(ob["normal"], dtype=float)
    norm = float(np.linalg.norm(n))
    return ocp.HalfSpace(n, float(n @ c) / norm if norm > 0 else 0.0)


def build_constraints(o: dict) -> list:
    """The targets and the collision avoidance of a ``task.solve`` section, in that order:
    one FramePose per target, then one AvoidCollisions when there are obstacles or a
    ``collisions`` table (its geometry spheres [x, y, z, r] per link; without geometry,
    the URDF's collision primitives)."""
    import ocp

    out = []
    for i, t in enumerate(o.get("targets", [])):
        try:
            out.append(build_target(t))
        except ValueError as e:
            raise _at_spec(f"targets.{i}", e) from None
    obstacles = []
    for i, ob in enumerate(o.get("obstacles", [])):
        try:
            obstacles.append(build_obstacle(ob))
        except ValueError as e:
            raise _at_spec(f"obstacles.{i}", e) from None
    col = o.get("collisions")
    if obstacles or col is not None:
        col = col or {}
        geometry = None
        if "geometry" in col:
            geometry = {
                link: [(s[:3], s[3]) for s in spheres] for link, spheres in col["geometry"].items()
            }
        try:
            out.append(
                ocp.AvoidCollisions(
                    obstacles,
                    self_collision=col.get("self_collision", True),
                    margin=col.get("margin", 0.0),
                    geometry=geometry,
                )
            )
        except ValueError as e:
            raise _at_spec("collisions", e) from None
    return out


def _constraint_field(field: str, o: dict) -> str | None:
    """The spec path (below task.solve) of a Problem error about ``constraints[k]``."""
    import re

    m = re.match(r"Problem: constraints\[(\d+)\] \([^)]*\)(?:: (.*))?$", field)
    if not m:
        return None
    k, rest = int(m.group(1)), m.group(2) or ""
    rest = re.sub(r"\[['\"]([^'\"\]]*)['\"]\]", r".\1", rest)
    rest = re.sub(r"\[(\d+)\]", r".\1", rest).replace(": ", ".")
    n_targets = len(o.get("targets", []))
    base = f"targets.{k}" if k < n_targets else "collisions"
    if k >= n_targets and rest.startswith("obstacles"):
        base, rest = "obstacles", rest[len("obstacles") :].lstrip(".")
    return f"{base}.{rest}" if rest else base


def build_problem(dyn, model: dict, o: dict):
    """The ocp.Problem of a ``task.solve`` section (cheap: no NLP is built)."""
    import ocp
    from models.errors import InputError

    constraints = [*build_constraints(o), *solve_constraints(o)]  # indices: targets first
    try:
        return ocp.Problem(
            dyn,
            T=solve_horizon(o),
            objective=o["objective"],
            limits=solve_limits(o),
            p=_p_of(dyn, model),
            constraints=constraints,
            **solve_boundary(o),
        )
    except InputError as e:
        spec_field = _constraint_field(e.field, o)
        if spec_field is None:
            raise
        raise _at_spec(spec_field, e) from None


def solve_constraints(o: dict) -> tuple:
    """The constraints of a ``task.solve`` section: ``ocp.DriveLimits`` (with the section's
    dwell) when ``drive_limits`` is true, else none."""
    import ocp

    return (ocp.DriveLimits(dwell=o.get("dwell", 0.0)),) if o.get("drive_limits") else ()


def build_method(o: dict):
    """The collocation method of a ``task.solve`` section."""
    import ocp

    if o["method"] == "radau":
        return ocp.Radau(N=o["N"], degree=o["degree"])
    cls = {"trapezoidal": ocp.Trapezoidal, "hermite_simpson": ocp.HermiteSimpson}[o["method"]]
    return cls(N=o["N"])


def build_feedforward_reference(dyn, o: dict):
    """The ruckig reference of a ``task.feedforward`` section (not yet resampled)."""
    import ocp

    kw = dict(v_max=o["v_max"], a_max=o["a_max"], j_max=o["j_max"], dyn=dyn)
    if "waypoints" in o:
        return ocp.reference_through(np.asarray(o["waypoints"], dtype=float), **kw)
    return ocp.reference(np.asarray(o["q0"], dtype=float), np.asarray(o["qT"], dtype=float), **kw)


def simulate_times(o: dict) -> np.ndarray:
    """The output grid of a ``task.simulate`` section: duration at rate, from 0 (the one
    grid rule, :func:`ocp.trajectory.uniform_times`)."""
    return uniform_times(o["duration"], o["rate"])


def build_controller(dyn, controller: dict):
    """The controller of ``task.simulate.controller``."""
    import ocp

    Kp = controller.get("Kp", DEFAULT_GAINS["Kp"])
    Kd = controller.get("Kd", DEFAULT_GAINS["Kd"])
    kind = controller["type"]
    if kind == "pd":
        return ocp.PD(Kp, Kd)
    cls = {"gravity_pd": ocp.GravityCompensatedPD, "computed_torque": ocp.ComputedTorque}[kind]
    return cls(Kp, Kd, model=dyn)


def build_simulate_reference(dyn, o: dict):
    """The ruckig reference a simulate controller follows, from q0 to reference.qT (q0 by
    default: hold), not yet put on the output grid."""
    import ocp

    r = o.get("reference", {})
    lim = {k: r.get(k, v) for k, v in DEFAULT_REFERENCE_LIMITS.items()}
    qT = np.asarray(r.get("qT", o["q0"]), dtype=float)
    return ocp.reference(np.asarray(o["q0"], dtype=float), qT, dyn=dyn, **lim)


def build_tracking_controller(dyn, model: dict, track: dict):
    """``task.feedforward.track``'s computed-torque controller, whose model carries the
    spec's payload."""
    import ocp

    Kp = track.get("Kp", DEFAULT_GAINS["Kp"])
    Kd = track.get("Kd", DEFAULT_GAINS["Kd"])
    return ocp.ComputedTorque(Kp, Kd, model=dyn, p=_p_of(dyn, model))


def held(reference, t: np.ndarray):
    """``reference`` on the grid ``t`` (n_t,), holding its final state once it has ended
    (a set-point after the motion), as a controller's reference does."""
    return reference.sample(t, hold=True)
