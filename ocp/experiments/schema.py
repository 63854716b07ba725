"""The spec schema and its checker: SpecError, the field checks, SCHEMA, built-in
parameters, and the checked, normalised spec (defaults filled in) without its sweep.

Layout (see ``examples/*.toml``)::

    name = "2r_horizon_sweep"
    [model]            # builtin = "planar_2r" + params, or urdf = "robot.urdf" + base/tip/locked
    [task]             # kind = "solve" | "feedforward" | "simulate", options in [task.<kind>]
    [sweep]            # grid = {"task.solve.T" = [1, 2]} or cases = [{...}, ...]
    [outputs]          # plots = [...], formats = [...]

Numbers in real-valued fields become floats (``T = 2`` and ``T = 2.0`` are the same case)
and ``outputs.plots``/``outputs.formats`` are sorted sets. Nothing in a spec is executed
as code. This module imports nothing from the rest of ocp.experiments but its TOML forms.
"""

from __future__ import annotations

import math
import re
from typing import Any

from models.catalogue import CATALOGUE
from models.errors import InputError, RobotOcpError
from ocp.collocation.problem import OBJECTIVE_TERMS
from ocp.experiments.forms import _fmt, _got, _suggest, _toml, toml_key, toml_value

#: Work-size bounds (a spec beyond them is an error, not an hour of swapping); the bound on
#: samples of one trajectory or table is ocp.trajectory.MAX_SAMPLES, the Python API's too.


MAX_INTERVALS = 10_000  # task.solve.N


MAX_RATE = 1e6  # Hz


MAX_REFINEMENTS = 100  # task.solve.max_refinements


MAX_CASES = 100_000  # cases of one sweep


class SpecError(InputError):
    """A spec that cannot run. ``str(err)`` is 'FILE: KEY.PATH: message'; the parts are
    ``err.source``, ``err.key`` and ``err.detail``. As an InputError, ``err.field`` is the
    key path (``"task.solve.q0"``; the spec file itself when empty), ``err.rule`` the
    message and ``err.value`` the offending value where it is known."""

    def __init__(self, source: str, key: str, message: str, *, value: Any = None):
        self.source, self.key, self.detail = source, key, message
        super().__init__(
            f"{source}: {key}: {message}" if key else f"{source}: {message}",
            field=key or source,
            value=value,
            rule=message,
        )


class _Check:
    """A leaf of the schema: ``check(value) -> normalised value`` or raise ``_Bad``.

    ``entries`` says whether a sweep may address the value's entries by dotted path:
    "list" (``task.solve.q0.1``) or "table" (``model.viscous.joint1``); ``item`` checks
    one entry. ``required`` fields must be present when their table is."""

    def __init__(self, expected: str, fn, default=None, *, item=None, entries=None, required=False):
        self.expected, self.fn, self.default = expected, fn, default
        self.item, self.entries, self.required = item, entries, required

    def __call__(self, v):
        return self.fn(v)


class _Bad(RobotOcpError):
    """A value that fails its check: ``_Bad(why)`` says which part and why; ``sub`` and
    ``check`` name the failing entry of a table and what that entry expects."""

    def __init__(self, why: str | None = None, *, sub: str | None = None, check=None):
        super().__init__(*([why] if why else []))
        self.sub, self.check = sub, check


def _fail(src: str, key: str, chk: _Check, v, e: Exception):
    """The SpecError for value ``v`` at ``key`` failing ``chk`` (raised as ``e``)."""
    if isinstance(e, _Bad) and e.sub is not None:
        entry = v.get(e.sub) if isinstance(v, dict) else None
        return _fail(src, f"{key}.{toml_key(e.sub)}", e.check, entry, _Bad())
    why = f" ({e.args[0]})" if isinstance(e, _Bad) and e.args else ""
    return SpecError(src, key, f"expected {chk.expected}, {_got(v)}{why}")


def _number(lo=None, hi=None, *, strict_lo=False, integer=False):
    def fn(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _Bad
        if integer and not isinstance(v, int):
            raise _Bad
        if not math.isfinite(v):
            raise _Bad
        if lo is not None and (v < lo or (strict_lo and v == lo)):
            raise _Bad
        if hi is not None and v > hi:
            raise _Bad
        return v if integer else float(v)

    return fn


def _range_text(lo, hi, strict_lo) -> str:
    rng = ""
    if lo is not None:
        rng += f" {'>' if strict_lo else '>='} {_fmt(lo)}"
    if hi is not None:
        rng += f"{' and' if rng else ''} <= {_fmt(hi)}"
    return rng


def num(lo=None, hi=None, *, strict_lo=False, integer=False, default=None) -> _Check:
    kind = "an integer" if integer else "a number"
    return _Check(
        kind + _range_text(lo, hi, strict_lo),
        _number(lo, hi, strict_lo=strict_lo, integer=integer),
        default,
    )


def vec(*, allow_scalar=False, allow_none=False, default=None, lo=None, strict_lo=False) -> _Check:
    number = _number(lo, strict_lo=strict_lo)

    def item(x):
        if allow_none and isinstance(x, str) and x.lower() in ("free", "nan"):
            return None
        return number(x)

    def fn(v):
        if allow_scalar and not isinstance(v, list):
            return number(v)
        if not isinstance(v, list) or not v:
            raise _Bad
        out = []
        for i, x in enumerate(v):
            try:
                out.append(item(x))
            except _Bad:
                raise _Bad(f"entry {i} is {toml_value(x)}") from None
        return out

    each = "a number" + _range_text(lo, None, strict_lo)
    what = "a list of numbers" + (" or a number" if allow_scalar else "")
    if allow_none:
        what += ' ("free" marks a free entry)'
    if lo is not None:
        what += f", each{_range_text(lo, None, strict_lo)}"
    each_check = _Check(each + (' or "free"' if allow_none else ""), item)
    return _Check(what, fn, default, item=each_check, entries="list")


def choice(*options, default=None, required=False) -> _Check:
    def fn(v):
        if not isinstance(v, str) or v not in options:
            raise _Bad
        return v

    expected = "one of " + ", ".join(_toml(o) for o in options)
    return _Check(expected, fn, default, required=required)


def boolean(default=None) -> _Check:
    def fn(v):
        if not isinstance(v, bool):
            raise _Bad
        return v

    return _Check("true or false", fn, default)


def string(default=None) -> _Check:
    def fn(v):
        if not isinstance(v, str) or not v:
            raise _Bad
        return v

    return _Check("a non-empty string", fn, default)


_FILE_NAME = re.compile(r"\w[\w.+-]*")


def _file_name(v):
    if not isinstance(v, str) or len(v) > 100 or not _FILE_NAME.fullmatch(v):
        raise _Bad
    return v


def _files(v):
    """A non-empty list of file names (paths relative to the spec file)."""
    if not isinstance(v, list) or not v or not all(isinstance(x, str) and x for x in v):
        raise _Bad
    return list(v)


def str_set(options=None, default=None) -> _Check:
    """A list of strings used as a set: normalised to sorted, without repeats."""

    def fn(v):
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise _Bad
        if options is not None:
            for x in v:
                if x not in options:
                    raise _Bad(f"{_toml(x)} is not one of them{_suggest(x, options)}")
        return sorted(set(v))

    what = "a list of strings" + (f" from {_toml(list(options))}" if options else "")
    return _Check(what, fn, default)


def table_of(check: _Check, default=None) -> _Check:
    """A table with free string keys whose values pass ``check``."""

    def fn(v):
        if not isinstance(v, dict):
            raise _Bad
        out = {}
        for k, x in v.items():
            try:
                out[k] = check(x)
            except _Bad:
                raise _Bad(sub=k, check=check) from None
        return out

    return _Check(
        f"a table {{ name = {check.expected} }}", fn, default, item=check, entries="table"
    )


def horizon(v):
    if isinstance(v, list):
        if len(v) != 2:
            raise _Bad
        lo, hi = (_number(0, strict_lo=True)(x) for x in v)
        if lo > hi:
            raise _Bad("T_min > T_max")
        return [lo, hi]
    return _number(0, strict_lo=True)(v)


def objective(v):
    terms = tuple(OBJECTIVE_TERMS)
    if isinstance(v, str):
        if v not in terms:
            hint = _suggest(v, terms)  # " (did you mean ...?)", else the list, said already
            raise _Bad(hint[2:-1] if "did you mean" in hint else None)
        return v
    if isinstance(v, dict) and v:
        out = {}
        for k, w in v.items():
            if k not in terms:
                raise _Bad(f"unknown term {toml_key(k)}{_suggest(k, terms)}")
            try:
                out[k] = NONNEG(w)
            except _Bad:
                raise _Bad(sub=k, check=NONNEG) from None
        return out
    raise _Bad


def scalar_or_joint_table(v):
    return table_of(NONNEG)(v) if isinstance(v, dict) else NONNEG(v)


def builtin_params(v):
    if not isinstance(v, dict):
        raise _Bad
    return v  # checked against the built-in's signature by _check_builtin_params


NONNEG = num(0)


OBJECTIVE = _Check(
    f"an objective name ({', '.join(_toml(t) for t in OBJECTIVE_TERMS)}) or a table of weights",
    objective,
    "torque",
    item=NONNEG,
    entries="table",
)


FRICTION = _Check(
    "a number >= 0 or a table { joint = number }",
    scalar_or_joint_table,
    item=NONNEG,
    entries="table",
)


PARAMS = _Check("a table of the built-in's parameters", builtin_params, entries="table")


def _joint_values(lo=None, hi=None, *, strict_lo=False) -> _Check:
    """A number (every joint) or a table { joint = number }, each in the given range."""
    item = num(lo, hi, strict_lo=strict_lo)

    def fn(v):
        return table_of(item)(v) if isinstance(v, dict) else item(v)

    return _Check(
        f"{item.expected} or a table {{ joint = number }}", fn, item=item, entries="table"
    )


#: ``[model.drives]``: each models.Drive field, for every joint or per joint (a joint
#: gets a drive when it has a gear_ratio); stall_torque/no_load_speed: the linear envelope.
DRIVES = {
    "gear_ratio": _joint_values(0, strict_lo=True),
    "efficiency": _joint_values(0, 1, strict_lo=True),
    "back_efficiency": _joint_values(0, 1, strict_lo=True),
    "rotor_inertia": _joint_values(0),
    "torque_constant": _joint_values(0, strict_lo=True),
    "resistance": _joint_values(0),
    "peak_torque": _joint_values(0, strict_lo=True),
    "continuous_torque": _joint_values(0, strict_lo=True),
    "max_speed": _joint_values(0, strict_lo=True),
    "stall_torque": _joint_values(0, strict_lo=True),
    "no_load_speed": _joint_values(0, strict_lo=True),
}


_VECTOR = vec()


WAYPOINTS = _Check(
    "a list of at least 2 joint vectors",
    lambda v: [_VECTOR(w) for w in _list(v, 2)],
    item=_VECTOR,
    entries="list",
)


RATE = num(0, MAX_RATE, strict_lo=True, default=1000.0)


def record(fields: dict, expected: str, required: tuple = (), check=None) -> _Check:
    """A table of named fields, each with its own check (``fields``); ``required`` keys
    must be there and ``check(out)`` may refuse a combination (raise _Bad). A sweep
    addresses its fields by name (``.fields``)."""

    def fn(v):
        if not isinstance(v, dict):
            raise _Bad
        out = {}
        for k, x in v.items():
            if k not in fields:
                raise _Bad(f"unknown key {toml_key(k)}{_suggest(k, fields)}")
            try:
                out[k] = fields[k](x)
            except _Bad as e:
                why = f": {e.args[0]}" if e.args else ""
                raise _Bad(f"{toml_key(k)} must be {fields[k].expected}{why}") from None
        for k in required:
            if k not in out:
                raise _Bad(f"{toml_key(k)} is missing")
        if check is not None:
            check(out)
        return out

    chk = _Check(expected, fn, entries="table")
    chk.fields = fields
    return chk


def list_of(item: _Check, expected: str) -> _Check:
    """A list (TOML array of tables) whose entries pass ``item``."""

    def fn(v):
        if not isinstance(v, list):
            raise _Bad
        out = []
        for i, x in enumerate(v):
            try:
                out.append(item(x))
            except _Bad as e:
                why = f": {e.args[0]}" if e.args else ""
                raise _Bad(f"entry {i}{why}") from None
        return out

    return _Check(expected, fn, item=item, entries="list")


def _point3() -> _Check:
    chk = vec()
    inner = chk.fn

    def fn(v):
        out = inner(v)
        if len(out) != 3:
            raise _Bad(f"{len(out)} numbers, not 3")
        return out

    return _Check("a list of 3 numbers", fn, item=chk.item, entries="list")


def _matrix3(v):
    if not isinstance(v, list) or len(v) != 3:
        raise _Bad("3 rows of 3 numbers")
    return [_point3()(row) for row in v]


def _at(v):
    if isinstance(v, str):
        if v not in ("start", "end"):
            raise _Bad
        return v
    return _number(0)(v)


def _target_check(out: dict) -> None:
    if "rotation" in out and "rpy" in out:
        raise _Bad("give rotation or rpy, not both")
    if not ({"position", "rotation", "rpy"} & set(out)):
        raise _Bad("give position, rotation (or rpy) or both")


def _obstacle_check(out: dict) -> None:
    kind, size = out["kind"], out.get("size")
    if kind == "sphere" and (size is None or isinstance(size, list)):
        raise _Bad("a sphere's size is its radius, one number > 0")
    if kind == "box" and (not isinstance(size, list) or len(size) != 3):
        raise _Bad("a box's size is its half extents [hx, hy, hz], each > 0")
    if kind == "half_space" and "normal" not in out:
        raise _Bad("a half_space needs its outward normal (center is a point on its plane)")
    if kind != "half_space" and "normal" in out:
        raise _Bad("normal is for a half_space")
    if kind != "box" and "rpy" in out:
        raise _Bad("rpy is for a box")


TARGET = record(
    {
        "frame": string(),
        "position": _point3(),
        "rotation": _Check("a 3x3 rotation matrix (a list of 3 rows)", _matrix3),
        "rpy": _point3(),
        "at": _Check('"start", "end" or a time >= 0 [s]', _at, "end"),
    },
    "a table { frame, position, rotation or rpy, at }",
    required=("frame",),
    check=_target_check,
)


OBSTACLE = record(
    {
        "kind": choice("sphere", "box", "half_space"),
        "center": _point3(),
        "size": vec(allow_scalar=True, lo=0, strict_lo=True),
        "rpy": _point3(),
        "normal": _point3(),
    },
    "a table { kind, center, size[, rpy][, normal] }",
    required=("kind", "center"),
    check=_obstacle_check,
)


def _sphere4(v):
    out = vec(lo=None)(v)
    if len(out) != 4 or out[3] <= 0:
        raise _Bad("[x, y, z, radius] with radius > 0")
    return out


_SPHERE4 = _Check("a sphere [x, y, z, radius] (radius > 0)", _sphere4, item=num(), entries="list")
LINK_SPHERES = _Check(
    "a list of spheres [x, y, z, radius] [m] in the link frame",
    lambda v: [_SPHERE4(x) for x in _list(v)],
    item=_SPHERE4,
    entries="list",
)


def _gain() -> _Check:
    return vec(allow_scalar=True, lo=0)


def _ruckig_limit() -> _Check:
    return vec(allow_scalar=True, lo=0, strict_lo=True)


SCHEMA: dict[str, Any] = {
    "name": _Check(
        'a plain file name (letters, digits, ".", "_", "+", "-"; it names the output folder)',
        _file_name,
    ),
    "description": string(),
    "seed": num(0, integer=True, default=0),
    "model": {
        "builtin": choice(*sorted(CATALOGUE)),
        "params": PARAMS,  # validated against the constructor signature
        "urdf": string(),
        "base": string(),
        "tip": string(),
        "locked": table_of(num()),
        "payload_mass": num(0),
        "viscous": FRICTION,
        "coulomb": FRICTION,
        "armature": FRICTION,
        "drives": DRIVES,
        "compile": boolean(False),
    },
    "task": {
        "kind": choice("solve", "feedforward", "simulate", "identify"),
        "solve": {
            "T": _Check("a number > 0 or [T_min, T_max]", horizon),
            "q0": vec(allow_none=True),
            "qT": vec(allow_none=True),
            "qd0": vec(allow_scalar=True, allow_none=True, default=0.0),
            "qdT": vec(allow_scalar=True, allow_none=True, default=0.0),
            "objective": OBJECTIVE,
            "method": choice("trapezoidal", "hermite_simpson", "radau", default="hermite_simpson"),
            "N": num(1, MAX_INTERVALS, integer=True, default=25),
            "degree": num(1, 9, integer=True, default=3),
            "formulation": choice("inverse", "forward", default="inverse"),
            "solver": choice("ipopt", "fatrop", default="ipopt"),
            "max_iter": num(1, 1_000_000, integer=True, default=1000),
            # ocp.solve's refinement; absent: its defaults (1e-3, 8), not filled in, so
            # the ids of cases that do not set them stay what they were
            "tolerance": num(0, 1, strict_lo=True),
            "max_refinements": num(0, MAX_REFINEMENTS, integer=True),
            "limits": {
                "q_lower": vec(allow_scalar=True),
                "q_upper": vec(allow_scalar=True),
                "velocity": vec(allow_scalar=True, lo=0, strict_lo=True),
                "effort": vec(allow_scalar=True, lo=0, strict_lo=True),
            },
            "verify": boolean(False),
            "feedforward": boolean(False),
            "rate": RATE,
            # absent unless set, so the ids of cases without drives stay what they were
            "drive_limits": boolean(),
            "dwell": num(0),
            "targets": list_of(TARGET, "a list of targets (TOML [[task.solve.targets]])"),
            "obstacles": list_of(OBSTACLE, "a list of obstacles (TOML [[task.solve.obstacles]])"),
            "collisions": {
                "margin": num(0),
                "self_collision": boolean(),
                "geometry": table_of(LINK_SPHERES),
            },
        },
        "feedforward": {
            "q0": vec(),
            "qT": vec(),
            "waypoints": WAYPOINTS,
            "v_max": _ruckig_limit(),
            "a_max": _ruckig_limit(),
            "j_max": _ruckig_limit(),
            "rate": RATE,
            "fit_to_limits": boolean(False),
            "retime": boolean(False),
            "dwell": num(0),
            "track": {"Kp": _gain(), "Kd": _gain(), "payload_error": num(0)},
        },
        "simulate": {
            "q0": vec(),
            "qd0": vec(allow_scalar=True, default=0.0),
            "duration": num(0, strict_lo=True),
            "rate": RATE,
            "method": choice("cvodes", "idas", "rk", "collocation", "rk4", default="cvodes"),
            "torque": vec(allow_scalar=True),
            "controller": {
                "type": choice("pd", "gravity_pd", "computed_torque", required=True),
                "Kp": _gain(),
                "Kd": _gain(),
            },
            "reference": {
                "qT": vec(),
                "v_max": _ruckig_limit(),
                "a_max": _ruckig_limit(),
                "j_max": _ruckig_limit(),
            },
        },
        "identify": {
            "data": _Check("a list of .npz trajectory files", _files),
            "validation": _Check("a list of .npz trajectory files", _files),
            "physically_consistent": boolean(True),
            "window": num(0, strict_lo=True, default=0.05),
        },
    },
    "sweep": {"grid": "sweep-grid", "cases": "sweep-cases"},
    "outputs": {
        "plots": str_set(
            ("trajectory", "arm", "terms", "sweep"), default=["arm", "sweep", "terms", "trajectory"]
        ),
        "formats": str_set(("npz", "csv", "c_header"), default=["csv", "npz"]),
    },
}


#: Fields a sweep may not vary, and why.
_NOT_SWEEPABLE = {
    "task.kind": "each task kind has its own options; write one spec per task kind",
    "name": "it names the experiment and its output folder, not a case",
    "description": "it describes the experiment, not a case",
}


def _list(v, at_least: int = 1):
    if not isinstance(v, list) or len(v) < at_least:
        raise _Bad
    return v


def _schema_at(path: list[str]):
    node: Any = SCHEMA
    for k in path:
        if not isinstance(node, dict) or k not in node:
            return None
        node = node[k]
    return node


def _walk(
    src: str,
    data: Any,
    node: dict,
    path: list[str],
    swept=frozenset(),
    errors: list | None = None,
) -> dict:
    """``data`` checked against the schema ``node``. With ``errors`` (a list), every
    field's error is appended there and the walk goes on; without, the first is raised."""

    def fail(e: SpecError) -> None:
        if errors is None:
            raise e
        errors.append(e)

    if not isinstance(data, dict):
        fail(SpecError(src, ".".join(path), f"expected a table, {_got(data)}"))
        return {}
    out = {}
    for k, v in data.items():
        key = ".".join([*path, toml_key(k)])
        if k not in node:
            fail(SpecError(src, key, f"unknown key{_suggest(k, node)}"))
            continue
        sub = node[k]
        if isinstance(sub, dict):
            out[k] = _walk(src, v, sub, [*path, k], swept, errors)
        else:
            try:
                out[k] = sub(v)
            except (_Bad, TypeError, ValueError) as e:
                fail(_fail(src, key, sub, v, e))
    for k, sub in node.items():
        dotted = ".".join([*path, k])
        if isinstance(sub, _Check) and sub.required and k not in data and dotted not in swept:
            fail(SpecError(src, dotted, f"missing: expected {sub.expected}"))
    return out


class SpecErrors(SpecError):
    """Several errors of one spec, found in one pass: ``errors`` is the list of
    :class:`SpecError`; the field, value and rule are the first's, and ``str(err)`` lists
    them all, one per line."""

    def __init__(self, errors: list[SpecError]):
        first = errors[0]
        super().__init__(first.source, first.key, first.detail, value=first.value)
        self.errors = list(errors)
        lines = [f"{first.source}: {len(errors)} errors:"]
        lines += [f"  {e.key}: {e.detail}" if e.key else f"  {e.detail}" for e in errors]
        self.args = ("\n".join(lines),)

    def __str__(self) -> str:
        return self.args[0]


def walk_all(src: str, data: Any, node: dict, swept=frozenset()) -> dict:
    """:func:`_walk` reporting every field's error at once: one SpecError is raised as it
    is, several as :class:`SpecErrors`."""
    errors: list[SpecError] = []
    out = _walk(src, data, node, [], swept, errors)
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise SpecErrors(errors)
    return out


def get_dotted(d: dict, dotted: str, default=None):
    """``d[a][b][c]`` for "a.b.c" (a numeric part indexes a list), or ``default``."""
    node: Any = d
    for p in dotted.split("."):
        if isinstance(node, dict) and p in node:
            node = node[p]
        elif isinstance(node, list) and p.isdigit() and int(p) < len(node):
            node = node[int(p)]
        else:
            return default
    return node


DEFAULT_SPEC: dict = {
    "name": "default_2r",
    "description": "The lecture's planar 2R arm: a minimum-torque swing, its feedforward table and plots.",
    "model": {"builtin": "planar_2r"},
    "task": {
        "kind": "solve",
        "solve": {
            "T": 2.0,
            "q0": [-1.5707963267948966, 0.0],
            "qT": [0.5235987755982988, 1.0471975511965976],
            "method": "hermite_simpson",
            "N": 40,
            "verify": True,
            "feedforward": True,
            "rate": 1000.0,
        },
    },
    "outputs": {"plots": ["trajectory", "arm", "terms"], "formats": ["npz", "csv", "c_header"]},
}
