"""Validating a spec: the schema, then every case of its sweep as a whole spec, checked
against its model by a dry build through the adapter. Every error names the file, the key
path, what was expected and what was given (in TOML syntax).
"""

from __future__ import annotations

import copy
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

from ocp.experiments.adapter import build_robot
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
from ocp.experiments.schema import DEFAULT_SPEC, MAX_SAMPLES, SpecError, _resolve, get_dotted
from ocp.experiments.store import case_id
from ocp.experiments.sweep import _apply, _builtin_of, _PathError, _validate_sweep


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
}


_FRICTION_KEYS = ("viscous", "coulomb", "armature")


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
    return re.sub(r"locked=\{'([^']*)': value\}", r"locked = { \1 = VALUE }", msg)


def _robot_of(src: str, model: dict, cache: dict):
    core = {k: v for k, v in model.items() if k not in ("payload_mass", "compile")}
    key = json.dumps(core, sort_keys=True)
    if key in cache:
        return cache[key]
    bare = {k: v for k, v in core.items() if k not in _FRICTION_KEYS}
    try:
        robot = build_robot(bare)
    except (ValueError, FileNotFoundError, TypeError) as e:
        raise SpecError(src, _model_error_key(bare, str(e)), _spec_syntax(str(e))) from None
    locked = model.get("locked") if isinstance(model.get("locked"), dict) else {}
    for fk in _FRICTION_KEYS:
        for j in model.get(fk) if isinstance(model.get(fk), dict) else ():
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
    if core != bare:  # the friction tables, on a robot built again with them
        try:
            robot = build_robot(core)
        except (ValueError, TypeError) as e:
            raise SpecError(src, "model", _spec_syntax(str(e))) from None
    cache[key] = robot
    return robot


def check_model(
    model: dict, source: str = "<spec>", base_dir: str | os.PathLike = "."
) -> tuple[dict, Any]:
    """Validate a spec's ``[model]`` table alone and build its robot: returns the
    normalised table and the models.Robot, or raises :class:`SpecError` naming the key."""
    spec = {"model": model, "task": {"kind": "simulate", "simulate": {"q0": [0.0], "duration": 1}}}
    out = _resolve(source, Path(base_dir), spec, frozenset())
    return out["model"], _robot_of(source, out["model"], {})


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


def _check_against_model(src: str, resolved: dict, robots: dict) -> None:
    """Build the case's robot (no dynamics) and check the task against it: per-joint
    lengths, limits, passive joints and the work size, so that a spec that cannot run is
    a spec error (exit 2), not a failed case."""
    import numpy as np

    model = resolved["model"]
    robot = _robot_of(src, model, robots)
    n, names = robot.n_dof, robot.joint_names
    kind = resolved["task"]["kind"]
    opts = resolved["task"][kind]
    pre = f"task.{kind}"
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

    def within(field: str, q, lo, hi, source: str) -> None:
        q = _per_joint(q, n)
        for i in range(n):
            if not np.isnan(q[i]) and (q[i] < lo[i] - 1e-9 or q[i] > hi[i] + 1e-9):
                raise SpecError(
                    src,
                    field,
                    f"joint {_toml(names[i])} value {_fmt(q[i])} is outside its limits "
                    f"[{_fmt(lo[i])}, {_fmt(hi[i])}] ({source})",
                )

    if kind == "solve":
        lim = opts.get("limits", {})
        lo = _per_joint(lim["q_lower"], n) if "q_lower" in lim else robot.limits.q_lower
        hi = _per_joint(lim["q_upper"], n) if "q_upper" in lim else robot.limits.q_upper
        for i in np.flatnonzero(lo > hi):
            key = f"{pre}.limits.{'q_lower' if 'q_lower' in lim else 'q_upper'}"
            raise SpecError(
                src,
                key,
                f"joint {_toml(names[i])} has q_lower {_fmt(lo[i])} > q_upper {_fmt(hi[i])}",
            )
        origin = (
            f"{pre}.limits" if {"q_lower", "q_upper"} & set(lim) else f"the limits of {robot.name}"
        )
        for f in ("q0", "qT"):
            within(f"{pre}.{f}", opts[f], lo, hi, origin)
        vel = _per_joint(lim["velocity"], n) if "velocity" in lim else robot.limits.velocity
        vorigin = f"{pre}.limits.velocity" if "velocity" in lim else f"the limits of {robot.name}"
        for f in ("qd0", "qdT"):
            within(f"{pre}.{f}", opts[f], -vel, vel, vorigin)
        T_end = opts["T"][1] if isinstance(opts["T"], list) else opts["T"]
        if opts.get("feedforward"):
            _check_samples(src, f"{pre}.rate", opts["rate"], T_end, f"a {_fmt(T_end)} s table")
        if {"trajectory", "arm"} & set(resolved["outputs"]["plots"]):  # plotted at <= 200 Hz
            rate = min(opts["rate"], 200.0)
            _check_samples(src, f"{pre}.T", rate, T_end, f"plotting {_fmt(T_end)} s")
    elif kind == "feedforward":
        origin = f"the limits of {robot.name}"
        points = opts.get("waypoints") or [opts["q0"], opts["qT"]]
        for f in ("q0", "qT"):
            if f in opts:
                within(f"{pre}.{f}", opts[f], robot.limits.q_lower, robot.limits.q_upper, origin)
        for i, w in enumerate(opts.get("waypoints") or []):
            within(f"{pre}.waypoints[{i}]", w, robot.limits.q_lower, robot.limits.q_upper, origin)
        T_min = _min_duration(points, opts["v_max"], opts["a_max"], opts["j_max"])
        _check_samples(
            src, f"{pre}.rate", opts["rate"], T_min, f"a motion of {T_min:.3g} s or more"
        )
        track = opts.get("track")
        if track and track.get("payload_error") and "payload_mass" not in model:
            raise SpecError(
                src,
                f"{pre}.track.payload_error",
                "needs model.payload_mass (the payload the controller's model assumes)",
            )
    else:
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
        if "torque" in opts:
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
                        f"{pre}.torque",
                        f"joint {_toml(names[i])} is passive (no actuator): its torque must be 0, "
                        f"got {_fmt(value)}{hint}",
                    )
        if "controller" in opts:  # the controller follows a ruckig reference within the limits
            origin = f"the limits of {robot.name}"
            within(f"{pre}.q0", opts["q0"], robot.limits.q_lower, robot.limits.q_upper, origin)
            if "qT" in opts.get("reference", {}):
                within(
                    f"{pre}.reference.qT",
                    opts["reference"]["qT"],
                    robot.limits.q_lower,
                    robot.limits.q_upper,
                    origin,
                )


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
    robots: dict[str, Any] = {}
    cases: list = []
    ids: dict[str, int] = {}  # case id -> index: a case given twice is an error
    for combo, (where, name) in zip(combos, places):
        label = f" (in {name} {case_label(combo)})" if combo else ""
        if combo:
            case_raw, builtin = copy.deepcopy(raw), _builtin_of(raw, combo)
            for dotted, value in combo.items():
                try:
                    _apply(case_raw, dotted, copy.deepcopy(value), builtin)
                except _PathError as e:
                    raise SpecError(source, where[dotted], str(e)) from None
        try:
            resolved = _resolve(source, base_dir, case_raw, frozenset()) if combo else base
            _check_against_model(source, resolved, robots)
        except SpecError as e:
            raise SpecError(e.source, e.key, e.detail + label) from None
        overrides = {d: get_dotted(resolved, d) for d in combo}
        if combo:
            cid = case_id(resolved)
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
        cases.append((overrides, copy.deepcopy(resolved)))
    if keys:
        if "grid" in data["sweep"]:
            grid: dict[str, list] = {k: [] for k in keys}
            for o, _ in cases:
                for k in keys:
                    if o[k] not in grid[k]:
                        grid[k].append(o[k])
            base["sweep"] = {"grid": grid}
        else:
            base["sweep"] = {"cases": [o for o, _ in cases]}
    return Spec(base, source, base_dir, cases)


def default_spec() -> Spec:
    """The built-in default experiment (needs no files)."""
    return validate(json.loads(json.dumps(DEFAULT_SPEC)), "<built-in default experiment>")
