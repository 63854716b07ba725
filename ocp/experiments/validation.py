"""Validating a spec: the schema, then every case of its sweep as a whole spec, checked
against its model by a dry build through the adapter. Every error names the file, the key
path, what was expected and what was given (in TOML syntax).
"""

from __future__ import annotations

import contextlib
import copy
import gc
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ocp.experiments.adapter import (
    FRICTION_KEYS,
    JOINT_VALUE_KEYS,
    base_robot,
    build_controller,
    build_dynamics,
    build_feedforward_reference,
    build_problem,
    build_robot,
    build_simulate_reference,
)
from ocp.experiments.forms import (
    _fmt,
    _got,
    _suggest,
    _toml,
    _values,
    case_label,
    toml_key,
    toml_value,
)
from ocp.experiments.resolve import _resolve
from ocp.experiments.schema import DEFAULT_SPEC, SpecError, get_dotted
from ocp.experiments.store import _canonical, case_id
from ocp.experiments.sweep import (
    _apply,
    _builtin_of,
    _check_sweep_value,
    _PathError,
    _validate_sweep,
)
from ocp.trajectory import MAX_SAMPLES, Trajectory


@dataclass
class Spec:
    """A validated experiment: the normalised spec dict, its source and its cases."""

    data: dict
    source: str
    base_dir: Path
    _cases: list | None = field(default=None, repr=False, compare=False)

    @property
    def name(self) -> str:
        return self.data.get("name") or Path(self.source).stem

    def cases(self) -> list[tuple[dict, dict]]:
        """[(overrides, resolved spec)] for every case of the sweep (one case if none).
        ``overrides`` maps each swept dotted path to its (normalised) value in the case."""
        if self._cases is None:
            self._cases = validate(self.data, self.source, self.base_dir)._cases
        return [(dict(o), copy.deepcopy(r)) for o, r in self._cases]


#: Per-joint fields of each task: (dotted path below task.<kind>, a scalar broadcasts).
_JOINT_FIELDS = {
    "solve": [("q0", False), ("qT", False), ("qd0", True), ("qdT", True)]
    + [(f"limits.{k}", True) for k in ("q_lower", "q_upper", "velocity", "effort")],
    "feedforward": [("q0", False), ("qT", False)]
    + [(k, True) for k in ("v_max", "a_max", "j_max", "track.Kp", "track.Kd")],
    "simulate": [("q0", False), ("qd0", True), ("torque", True)]
    + [(f"controller.{k}", True) for k in ("Kp", "Kd")]
    + [("reference.qT", False)]
    + [(f"reference.{k}", True) for k in ("v_max", "a_max", "j_max")],
    "identify": [],
}


def _model_error_key(model: dict, msg: str) -> str:
    """The key path a model-building error is about (its message names the field)."""
    if "builtin" in model:
        params = model.get("params") or {}
        m = re.match(r"\w+: (\w+)", msg)  # catalogue style: "planar_nr: masses must ..."
        if m and m.group(1) in params:
            return f"model.params.{m.group(1)}"
        for name in params:
            if re.search(rf"\b{re.escape(name)}\b", msg):
                return f"model.params.{toml_key(name)}"
        return "model.params" if params else "model.builtin"
    m = re.search(r"locked(?: joint '|\[')([^']*)'", msg)
    if m and m.group(1) in (model.get("locked") or {}):
        return f"model.locked.{toml_key(m.group(1))}"
    if "tip" in model and re.search(r"\btip\b", msg):
        return "model.tip"
    if "base" in model and re.search(r"\bbase\b", msg):
        return "model.base"
    return "model.urdf"


def _spec_syntax(msg: str) -> str:
    """Python-API hints in a library message, in spec (TOML) syntax."""

    def table(m: re.Match) -> str:
        names = re.findall(r"'([^']*)': value", m.group(1))
        return "locked = { " + ", ".join(f"{n} = VALUE" for n in names) + " }"

    return re.sub(r"locked=\{((?:'[^']*': value(?:, )?)+)\}", table, msg)


def _check_friction_joints(src: str, model: dict, robot) -> None:
    """The joints the friction tables name are joints of the robot, and not locked ones."""
    locked = model.get("locked") if isinstance(model.get("locked"), dict) else {}
    tables = [(fk, model.get(fk)) for fk in FRICTION_KEYS]
    drives = model.get("drives") if isinstance(model.get("drives"), dict) else {}
    tables += [(f"drives.{dk}", v) for dk, v in drives.items()]
    for fk, table in tables:
        for j in table if isinstance(table, dict) else ():
            if j in robot.joint_names:
                continue
            if j in locked:
                raise SpecError(
                    src,
                    f"model.{fk}.{toml_key(j)}",
                    f"joint {_toml(j)} is locked (model.locked.{toml_key(j)} = "
                    f"{toml_value(locked[j])}): it does not move, so it has no {fk} "
                    f"value; drop model.{fk}.{toml_key(j)} or unlock the joint",
                )
            raise SpecError(
                src,
                f"model.{fk}.{toml_key(j)}",
                f"unknown joint of {robot.name}{_suggest(j, robot.joint_names)}",
            )


def _robot_of(src: str, model: dict):
    """The model section's robot, built by the adapter (cached there); a model that does
    not build is a SpecError at the key its message names."""
    bare = {k: v for k, v in model.items() if k not in JOINT_VALUE_KEYS}
    try:
        robot = base_robot(model)
    except (ValueError, FileNotFoundError, TypeError) as e:
        raise SpecError(src, _model_error_key(bare, str(e)), _spec_syntax(str(e))) from None
    _check_friction_joints(src, model, robot)
    try:
        return build_robot(model)
    except (ValueError, TypeError) as e:
        key = "model"
        field = getattr(e, "field", None) or ""
        m = re.search(r"drive (\w+)", field) or re.search(r"model\.drives\.?(\w*)", str(e))
        if m:  # a bad drive: the key of its field (its joint when per joint)
            name = {"torque_speed": "stall_torque"}.get(m.group(1), m.group(1))
            key = "model.drives" + (f".{name}" if name else "")
            j = re.search(r"joint '([^']*)'", str(e))
            value = drives_value(model, name)
            if j and isinstance(value, dict) and j.group(1) in value:
                key += f".{toml_key(j.group(1))}"
        raise SpecError(src, key, _spec_syntax(str(e))) from None


def drives_value(model: dict, field: str):
    """What ``[model.drives]`` gives for ``field`` (None if absent)."""
    drives = model.get("drives") if isinstance(model.get("drives"), dict) else {}
    return drives.get(field)


def check_model(
    model: dict, source: str = "<spec>", base_dir: str | os.PathLike = "."
) -> tuple[dict, Any]:
    """Validate a spec's ``[model]`` table alone and build its robot: returns the
    normalised table and the models.Robot, or raises :class:`SpecError` naming the key."""
    spec = {"model": model, "task": {"kind": "simulate", "simulate": {"q0": [0.0], "duration": 1}}}
    out = _resolve(source, Path(base_dir), spec, frozenset())
    return out["model"], _robot_of(source, out["model"])


def _per_joint(v, n: int):
    import numpy as np

    a = np.array([np.nan if x is None else x for x in v] if isinstance(v, list) else v, float)
    return np.broadcast_to(a, (n,))


def _min_duration(points, v_max, a_max, j_max) -> float:
    """A lower bound [s] of a rest-to-rest motion through ``points`` (k, n) within the
    velocity, acceleration and jerk limits: per joint, distance D needs D/v, 2√(D/a) and
    ∛(32 D/j) (the most a profile from rest to rest covers in time T is vT, aT²/4, jT³/32)."""
    import numpy as np

    P = np.asarray(points, dtype=float)
    n = P.shape[1]
    D = np.abs(np.diff(P, axis=0)).sum(axis=0)
    v, a, j = (_per_joint(x, n) for x in (v_max, a_max, j_max))
    return float(np.max(np.maximum.reduce([D / v, 2 * np.sqrt(D / a), np.cbrt(32 * D / j)])))


def _check_samples(src: str, key: str, rate: float, duration: float, what: str) -> None:
    n = int(round(duration * rate)) + 1
    if n > MAX_SAMPLES:
        raise SpecError(
            src,
            key,
            f"{what} at {_fmt(rate)} Hz gives {n} samples or more; at most {MAX_SAMPLES} "
            "(lower the rate or shorten the motion)",
        )


def _check_lengths(src: str, kind: str, opts: dict, robot) -> None:
    """Every per-joint field has one value per joint (or one for all where it may)."""
    n, names, pre = robot.n_dof, robot.joint_names, f"task.{kind}"
    for dotted, scalar_ok in _JOINT_FIELDS[kind]:
        v = get_dotted(opts, dotted)
        if v is None or (scalar_ok and not isinstance(v, list)):
            continue
        if not isinstance(v, list) or len(v) != n:
            raise SpecError(
                src,
                f"{pre}.{dotted}",
                f"expected {_values(n)}, one per joint of {robot.name} {_toml(names)}"
                f"{' (or one number for all)' if scalar_ok else ''}, {_got(v)}",
            )
    for i, w in enumerate(opts.get("waypoints") or []):
        if len(w) != n:
            raise SpecError(
                src,
                f"{pre}.waypoints[{i}]",
                f"expected {_values(n)}, one per joint of {robot.name} {_toml(names)}, {_got(w)}",
            )


# ---------------------------------------------------------------------- the dry build
_LIB_FIELD = re.compile(r"^[\w. ]+?: ((?:[A-Za-z_]\w*)(?:\[[^\]]*\])?)(?=: )")
_QUOTED = re.compile(r"'([^']*)'")
_WHOLE_FLOAT = re.compile(r"(?<![\w.])(-?\d+)\.0(?![\d.])")


def _library_field(e: Exception) -> str | None:
    """What a library error is about, as the library names it: the InputError's field
    ("Problem: limits['q_lower']"), else the field its message starts with ("Problem: q0:
    ..."), as a dotted path below the task ("limits.q_lower", "q0", "waypoints[1]")."""
    fld = getattr(e, "field", None)
    if isinstance(fld, str) and fld:
        fld = fld.split(": ", 1)[-1]
    else:
        m = _LIB_FIELD.match(str(e))
        fld = m.group(1) if m else None
    if fld is None:
        return None
    return re.sub(r"\[\s*['\"]([^'\"\]]*)['\"]\s*\]", r".\1", fld)


def _library_detail(e: Exception) -> str:
    """A library message in spec syntax: without its 'Function: field:' prefix, names in
    TOML quotes and whole numbers without '.0'."""
    msg = str(e)
    m = _LIB_FIELD.match(msg)
    msg = msg[m.end() + 2 :] if m else msg.split(": ", 1)[-1]
    msg = _QUOTED.sub(lambda q: _toml(q.group(1)), msg)
    return _WHOLE_FLOAT.sub(r"\1", msg)


def _dry_error(src: str, pre: str, e: Exception, keys: dict, origins: dict) -> SpecError:
    """The SpecError of a dry-build error ``e``: at the spec key of the library's field
    (``keys`` maps library fields to spec paths below ``pre``; the rest are the same),
    a limit violation saying whose limits (``origins``, by library field)."""
    fld = _library_field(e)
    detail = _library_detail(e)
    if "is outside its limits" in detail and fld in origins:
        detail += f" ({origins[fld]})"
    key = f"{pre}.{keys.get(fld, fld)}" if fld else pre
    return SpecError(src, key, detail, value=getattr(e, "value", None))


def _dynamics_or_none(model: dict):
    """The model's Dynamics from the adapter (cached: the run reuses it), or None when it
    cannot be derived (the run then reports that as the case's error)."""
    try:
        return build_dynamics(model)
    except Exception:
        return None


def _problem_key(model_key: str, opts: dict) -> str:
    """What the dry build of a case's ocp.Problem depends on: the model and the Problem's
    inputs, a fixed horizon T counting only as one (its one rule, T > 0, is the schema's
    and was checked with the case's value)."""
    timed = any(not isinstance(t.get("at", "end"), str) for t in opts.get("targets", []))
    T = opts["T"] if isinstance(opts["T"], list) or timed else "fixed"
    names = ("objective", "limits", "q0", "qT", "qd0", "qdT", "drive_limits", "dwell")
    inputs = {k: opts.get(k) for k in (*names, "targets", "obstacles")}
    inputs["collisions"] = opts.get("collisions")
    return _canonical([model_key, T, inputs])


def _dry_solve(
    src: str,
    resolved: dict,
    robot,
    built: dict | None = None,
    model_key: str = "",
    problem_key: str | None = None,
) -> None:
    """Build the case's ocp.Problem as the run will (no NLP): its limit, boundary and
    objective checks are the spec's, mapped to task.solve keys. ``built`` remembers the
    Problems built (:func:`_problem_key`): cases that differ only in fields the Problem
    does not check (T's value, N, the method, rate, ...) build it once."""
    model, opts, pre = resolved["model"], resolved["task"]["solve"], "task.solve"
    T_end = opts["T"][1] if isinstance(opts["T"], list) else opts["T"]
    if opts.get("feedforward"):
        _check_samples(src, f"{pre}.rate", opts["rate"], T_end, f"a {_fmt(T_end)} s table")
    if {"trajectory", "arm"} & set(resolved["outputs"]["plots"]):  # plotted at <= 200 Hz
        rate = min(opts["rate"], 200.0)
        _check_samples(src, f"{pre}.T", rate, T_end, f"plotting {_fmt(T_end)} s")
    if built is not None:
        key = problem_key or _problem_key(model_key, opts)
        if key in built:
            return
        built[key] = True
    lim = opts.get("limits", {})
    position = (
        f"{pre}.limits" if {"q_lower", "q_upper"} & set(lim) else f"the limits of {robot.name}"
    )
    speed = f"{pre}.limits.velocity" if "velocity" in lim else f"the limits of {robot.name}"
    origins = {"q0": position, "qT": position, "qd0": speed, "qdT": speed}
    # a bound the spec does not set is the robot's: the spec's own bound is at fault
    keys = {
        f"limits.{a}": f"limits.{b}"
        for a, b in (("q_lower", "q_upper"), ("q_upper", "q_lower"))
        if a not in lim and b in lim
    }
    keys["DriveLimits"] = "drive_limits"
    dyn = _dynamics_or_none(model)
    try:
        if dyn is not None:
            build_problem(dyn, model, opts)
    except ValueError as e:
        if built is not None:
            del built[key]
        raise _dry_error(src, pre, e, keys, origins) from None


def _limit_violation(e: Exception) -> bool:
    return "is outside its limits" in str(e)


def _dry_feedforward(src: str, resolved: dict, robot) -> None:
    """Build the case's ruckig reference as the run will: positions outside the robot's
    limits are spec errors (other ruckig failures are the case's, reported by the run)."""
    model, opts, pre = resolved["model"], resolved["task"]["feedforward"], "task.feedforward"
    origin = f"the limits of {robot.name}"
    dyn = _dynamics_or_none(model)
    try:
        if dyn is not None:
            build_feedforward_reference(dyn, opts)
    except ValueError as e:
        fld = _library_field(e) or ""
        if _limit_violation(e):
            raise _dry_error(src, pre, e, {}, {fld: origin}) from None
    # The work size before any sample is made: ruckig's duration is at least this bound.
    points = opts.get("waypoints") or [opts["q0"], opts["qT"]]
    T_min = _min_duration(points, opts["v_max"], opts["a_max"], opts["j_max"])
    _check_samples(src, f"{pre}.rate", opts["rate"], T_min, f"a motion of {T_min:.3g} s or more")
    track = opts.get("track")
    if track and track.get("payload_error") and "payload_mass" not in model:
        raise SpecError(
            src,
            f"{pre}.track.payload_error",
            "needs model.payload_mass (the payload the controller's model assumes)",
        )


def _check_passive_torque(src: str, opts: dict, robot) -> None:
    """A constant torque on a passive joint is 0 (ocp.simulate checks it only while it
    runs, so the spec checks it before)."""
    import numpy as np

    if "torque" not in opts:
        return
    tau = opts["torque"]
    for i in np.flatnonzero(~robot.actuated):
        value = tau[i] if isinstance(tau, list) else tau
        if value != 0:
            hint = (
                ""
                if isinstance(tau, list)
                else " (one number applies to every joint; give one per joint, 0 for passive ones)"
            )
            raise SpecError(
                src,
                "task.simulate.torque",
                f"joint {_toml(robot.joint_names[i])} is passive (no actuator): its torque "
                f"must be 0, got {_fmt(value)}{hint}",
            )


def _dry_simulate(src: str, resolved: dict, robot) -> None:
    """The work size, passive torques, and the controller and its ruckig reference built
    as the run will (positions outside the robot's limits are spec errors)."""
    model, opts, pre = resolved["model"], resolved["task"]["simulate"], "task.simulate"
    n_steps = int(round(opts["duration"] * opts["rate"]))
    if n_steps < 1:
        raise SpecError(
            src,
            f"{pre}.rate",
            f"{_fmt(opts['duration'])} s at {_fmt(opts['rate'])} Hz is not one time step "
            "(duration × rate must be >= 1)",
        )
    _check_samples(
        src, f"{pre}.rate", opts["rate"], opts["duration"], f"{_fmt(opts['duration'])} s"
    )
    _check_passive_torque(src, opts, robot)
    if "controller" not in opts:
        return
    dyn = _dynamics_or_none(model)
    if dyn is None:
        return
    origin = f"the limits of {robot.name}"
    try:
        build_controller(dyn, opts["controller"])
    except ValueError:  # not a spec check today: the run reports it as the case's error
        pass
    try:
        build_simulate_reference(dyn, opts)
    except ValueError as e:
        if _limit_violation(e):
            keys = {"qT": "reference.qT"}
            raise _dry_error(src, pre, e, keys, {"q0": origin, "qT": origin}) from None


def _dry_identify(src: str, resolved: dict, robot) -> None:
    """Each data and validation file is a saved Trajectory with q and tau for this robot's
    joints (identification itself is the run's)."""
    opts, pre = resolved["task"]["identify"], "task.identify"
    for key in ("data", "validation"):
        for i, path in enumerate(opts.get(key, [])):
            where = f"{pre}.{key}.{i}"
            try:
                tr = Trajectory.load(path)
            except (ValueError, OSError) as e:
                raise SpecError(src, where, str(e)) from None
            if tr.q is None or tr.tau is None:
                raise SpecError(src, where, f"{path}: must hold measured q and tau")
            if tr.n_dof != robot.n_dof:
                raise SpecError(
                    src, where, f"{path}: has {tr.n_dof} joints, {robot.name} has {robot.n_dof}"
                )


_DRY_BUILDS = {
    "solve": _dry_solve,
    "feedforward": _dry_feedforward,
    "simulate": _dry_simulate,
    "identify": _dry_identify,
}


def _check_against_model(
    src: str, resolved: dict, memo: dict | None = None, keys: tuple | None = None
) -> None:
    """Build the case's robot and dry-build its task through the adapter as the run will
    (no NLP, no solve, no simulation), so that a spec that cannot run is a spec error
    (exit 2), not a failed case. ``memo`` (one per sweep) remembers the model sections
    checked (by content) and the Problems built: the cases that share them check them once.
    ``keys``: the case's model key and :func:`_problem_key` when the sweep knows them
    already, else None (computed here), and whether its lengths are still to be checked."""
    kind = resolved["task"]["kind"]
    if memo is None:
        robot = _robot_of(src, resolved["model"])
        _check_lengths(src, kind, resolved["task"][kind], robot)
        _DRY_BUILDS[kind](src, resolved, robot)
        return
    keys = keys or (None, None, True)
    key = keys[0] or _canonical(resolved["model"])
    robots = memo.setdefault("robots", {})
    robot = robots.get(key)
    if robot is None:
        robot = robots[key] = _robot_of(src, resolved["model"])
    if keys[2]:
        _check_lengths(src, kind, resolved["task"][kind], robot)
    if kind == "solve":
        _dry_solve(src, resolved, robot, memo.setdefault("problems", {}), key, keys[1])
    else:
        _DRY_BUILDS[kind](src, resolved, robot)


#: Sweep paths a rule across fields of the spec looks at (which model, which task, what
#: is given with what, the outputs): a case that sweeps one is resolved as a whole spec.
_WHOLE_CASE = re.compile(
    r"^(?:model\.(?:builtin|urdf|base|tip|locked|params$)|task\.kind|outputs|seed|name"
    r"|description|task\.\w+\.(?:objective|feedforward|torque|controller|reference)(?:\.|$))"
)


def _settable(base: dict, dotted: str) -> bool:
    """Whether a case's value of ``dotted`` can be set into the resolved shared spec
    ``base`` instead of resolving the case as a whole: no rule across fields looks at it
    (see :data:`_WHOLE_CASE`; T with a time objective), and what holds it is already in
    ``base`` (so no table is created, whose defaults the resolution would fill), or is
    the built-in's parameter table (which has no defaults: it holds what is given)."""
    if _WHOLE_CASE.match(dotted):
        return False
    parts = dotted.split(".")
    if parts[0] == "task" and len(parts) > 2 and parts[2] == "T":
        obj = get_dotted(base, f"task.{parts[1]}.objective")
        if obj == "time" or (isinstance(obj, dict) and "time" in obj):
            return False
    if len(parts) == 3 and parts[:2] == ["model", "params"] and "builtin" in base["model"]:
        return True
    node: Any = base
    for p in parts[:-1]:
        if isinstance(node, dict) and p in node:
            node = node[p]
        elif isinstance(node, list) and p.isdigit() and int(p) < len(node):
            node = node[int(p)]
        else:
            return False
    last = parts[-1]
    if isinstance(node, list):
        return last.isdigit() and int(last) < len(node)
    return isinstance(node, dict)


#: The fields of task.solve :func:`_problem_key` looks at (besides T, when it is a range).
_PROBLEM_INPUTS = frozenset(
    {"objective", "limits", "q0", "qT", "qd0", "qdT", "drive_limits", "dwell"}
    | {"targets", "obstacles", "collisions"}
)


def _overlaps(a: str, b: str) -> bool:
    """Whether dotted paths ``a`` and ``b`` name the same field or one holds the other."""
    return a == b or a.startswith(b + ".") or b.startswith(a + ".")


def _dependencies(base: dict, keys: list[str], combos: list[dict]) -> tuple[list, list, list]:
    """The swept paths a settable sweep's case's model key, :func:`_check_lengths` and
    :func:`_problem_key` depend on (the rest of the case is the shared spec's): cases
    equal in those paths' values share that key or check."""
    kind = base["task"]["kind"]
    T = base["task"][kind].get("T")
    per_joint = [f for f, _ in _JOINT_FIELDS[kind]] + ["waypoints"]
    model, lengths, problem = [], [], []
    for k in keys:
        parts = k.split(".")
        if parts[0] == "model":
            model.append(k)
        elif parts[:2] == ["task", kind]:
            below = ".".join(parts[2:])
            if any(_overlaps(below, f) for f in per_joint):
                lengths.append(k)
            if parts[2] in _PROBLEM_INPUTS or (
                parts[2] == "T"
                and (
                    len(parts) > 3
                    or isinstance(T, list)
                    or any(isinstance(c[k], list) for c in combos)
                )
            ):
                problem.append(k)
    return model, model + lengths, model + problem


def _copy_along(tree, plan: dict):
    """A copy of ``tree`` (a table or a list) that copies the tables and lists on the
    paths of ``plan`` (a tree of keys and list indices) and shares all else."""
    out = tree.copy()
    for step, sub in plan.items():
        out[step] = _copy_along(tree[step], sub)
    return out


def _form(value) -> Any:
    """A hashable form of a (raw) swept value: equal forms, equal values (0.0 is not
    -0.0, 1 is not 1.0 nor true)."""
    if isinstance(value, (int, float, str)):
        return type(value), repr(value)
    return _canonical(value)


class _SharedCases:
    """The cases of a sweep whose swept fields can all be set into the shared spec
    (:func:`_settable`): the shared spec is resolved and checked once, a case only
    checks its swept values and sets them into a copy of the tables holding them (the
    rest of its tree is shared by all cases; nothing changes it, and
    :meth:`Spec.cases` hands out deep copies). What a case's checks depend on is keyed
    by the normal forms of the swept values it depends on (:func:`_dependencies`), so
    a model key, a Problem key or a lengths check is worked out once per distinct
    value of those, not per case."""

    def __init__(self, base: dict, keys: list[str], combos: list[dict], builtin: str | None):
        self.template = copy.deepcopy(base)  # not base itself: Spec.data stays apart
        if any(k.startswith("model.params.") for k in keys):
            self.template["model"].setdefault("params", {})  # a case sets one at least
        self.plan: dict = {}
        self.steps: dict[str, list] = {}
        for k in keys:
            node, sub, steps = self.template, self.plan, []
            for p in k.split("."):
                steps.append(int(p) if isinstance(node, list) else p)
                if len(steps) < len(k.split(".")):
                    node, sub = node[steps[-1]], sub.setdefault(steps[-1], {})
            self.steps[k] = steps
        self.deps = _dependencies(base, keys, combos)
        self.in_id = [k for k in keys if k.split(".")[0] in ("model", "task", "outputs", "seed")]
        self.builtin = builtin
        self.normalised: dict[tuple, tuple] = {}  # (path, raw form) -> (value, canonical)
        self.known: dict[tuple, Any] = {}  # (what, dependencies' forms) -> key, or checked

    def resolve(self, combo: dict) -> tuple[dict, dict, dict]:
        """The case's resolved spec, its swept values (as set) and their canonical forms."""
        resolved = _copy_along(self.template, self.plan)
        values, forms = {}, {}
        for dotted, value in combo.items():
            nk = (dotted, _form(value))
            if nk not in self.normalised:  # the sweep checked it: this is its normal form
                v = _check_sweep_value(dotted, value, self.builtin)
                self.normalised[nk] = (v, _canonical(v))
            v, forms[dotted] = self.normalised[nk]
            *path, last = self.steps[dotted]
            node = resolved
            for s in path:
                node = node[s]
            node[last] = values[dotted] = (
                v if isinstance(v, (int, float, str)) else copy.deepcopy(v)
            )
        return resolved, values, forms

    def keys(self, resolved: dict, forms: dict) -> tuple:
        """The case's model key, its Problem key (a solve), whether its lengths are to be
        checked, and what they depend on (see :func:`_check_against_model`)."""
        mk, lk, pk = (tuple(forms[k] for k in d) for d in self.deps)
        model_key = self.known.get(("model", mk))
        if model_key is None:
            model_key = self.known["model", mk] = _canonical(resolved["model"])
        problem_key = None
        if resolved["task"]["kind"] == "solve":
            problem_key = self.known.get(("problem", pk))
            if problem_key is None:
                opts = resolved["task"]["solve"]
                problem_key = self.known["problem", pk] = _problem_key(model_key, opts)
        return model_key, problem_key, ("lengths", lk) not in self.known, lk

    def checked(self, lk: tuple) -> None:
        """The lengths of the cases with these forms were checked."""
        self.known["lengths", lk] = True

    def case_id(self, forms: dict) -> tuple:
        """What tells the case from the others (as :func:`case_id` does, the rest being
        shared): its swept values' normal forms."""
        return tuple(forms[k] for k in self.in_id)


@contextlib.contextmanager
def _gc_paused():
    """The cyclic garbage collector off for the block (on again after, if it was on)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def load_spec(path: str | os.PathLike) -> Spec:
    """Read and validate a TOML spec file (raises :class:`SpecError`)."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise SpecError(
            src, "", "spec file not found" + (" (it is a folder)" if path.is_dir() else "")
        )
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(src, "", f"not valid TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise SpecError(
            src, "", f"not a UTF-8 text file (byte {e.start}: {e.reason}); a spec is TOML text"
        ) from None
    except OSError as e:
        raise SpecError(src, "", f"cannot read the spec file ({e.strerror or e})") from None
    return validate(data, src, path.parent)


def validate(data: dict, source: str = "<spec>", base_dir: str | os.PathLike = ".") -> Spec:
    """Validate a parsed spec dict; returns a :class:`Spec` or raises :class:`SpecError`.

    The spec is checked, then every case of its sweep as a whole spec (model built, vectors,
    limits and work size checked against it); an error in a case names the case."""
    base_dir = Path(base_dir)
    if not isinstance(data, dict):
        raise SpecError(source, "", f"expected a table of spec keys, {_got(data)}")
    raw = {k: v for k, v in data.items() if k != "sweep"}
    keys, combos, places = [], [{}], [({}, "")]
    if "sweep" in data:
        keys, combos, places = _validate_sweep(source, data["sweep"], raw)
    swept = frozenset(keys)
    base = _resolve(source, base_dir, raw, swept)
    # The shared structure is resolved once (above); a case whose swept fields no rule
    # across fields looks at only sets its (checked, normalised) values into a copy.
    shared = None
    if keys and all(set(c) == swept for c in combos) and all(_settable(base, k) for k in keys):
        shared = _SharedCases(base, keys, combos, _builtin_of(raw))
    memo: dict[str, dict] = {}  # model sections checked and Problems built, by content
    cases: list = []
    forms_of: list[dict] = []  # a shared sweep's cases' swept values' canonical forms
    ids: dict[Any, int] = {}  # case id -> index: a case given twice is an error
    # The cases' trees stay alive: the cyclic GC would scan them again and again as they
    # grow in number (half the CPU time of 100,000 cases); the loop makes no cycles.
    with _gc_paused():
        for combo, (where, name) in zip(combos, places):
            try:
                if shared is not None:
                    resolved, overrides, forms = shared.resolve(combo)
                    *fixed, lk = shared.keys(resolved, forms)
                    _check_against_model(source, resolved, memo, tuple(fixed))
                    shared.checked(lk)
                    cid: Any = shared.case_id(forms)
                    forms_of.append(forms)
                else:
                    if combo:
                        case_raw, builtin = copy.deepcopy(raw), _builtin_of(raw, combo)
                        for dotted, value in combo.items():
                            try:
                                _apply(case_raw, dotted, copy.deepcopy(value), builtin)
                            except _PathError as e:
                                raise SpecError(source, where[dotted], str(e)) from None
                        resolved = _resolve(source, base_dir, case_raw, frozenset())
                    else:
                        resolved = base
                    _check_against_model(source, resolved, memo)
                    overrides = {d: get_dotted(resolved, d) for d in combo}
                    cid = case_id(resolved) if combo else None
            except SpecError as e:
                label = f" (in {name} {case_label(combo)})" if combo else ""
                raise SpecError(e.source, e.key, e.detail + label) from None
            if combo:
                if cid in ids:
                    j = ids[cid]
                    if "cases" in data["sweep"]:
                        raise SpecError(
                            source,
                            f"sweep.cases[{len(cases)}]",
                            f"{case_label(combo)} repeats sweep.cases[{j}] ({case_label(combos[j])}): "
                            "both resolve to the same case; give each case once",
                        )
                    raise SpecError(
                        source,
                        "sweep.grid",
                        f"the cases {case_label(combos[j])} and {case_label(combo)} resolve to the "
                        "same case; give each value once",
                    )
                ids[cid] = len(cases)
            cases.append((overrides, resolved if combo else copy.deepcopy(resolved)))
    if keys:
        if "grid" in data["sweep"]:
            grid: dict[str, list] = {k: [] for k in keys}
            listed: set[tuple[str, str]] = set()
            for c, (o, _) in enumerate(cases):
                for k in keys:
                    form = (k, forms_of[c][k] if shared else _canonical(o[k]))
                    if form not in listed:
                        listed.add(form)
                        grid[k].append(o[k])
            base["sweep"] = {"grid": grid}
        else:
            base["sweep"] = {"cases": [o for o, _ in cases]}
    return Spec(base, source, base_dir, cases)


def default_spec() -> Spec:
    """The built-in default experiment (needs no files)."""
    return validate(json.loads(json.dumps(DEFAULT_SPEC)), "<built-in default experiment>")
