"""Experiment specs: TOML files that describe a model, a task, a sweep and outputs.

A spec is validated completely before any work starts: the spec itself, then every case
of its sweep as a whole spec (the case's model is built and the task's vectors, limits and
work size are checked against it). Every error names the file, the key path, what was
expected and what was given (in TOML syntax); unknown keys get a did-you-mean hint.
Nothing in a spec is executed as code.

Layout (see ``examples/*.toml``)::

    name = "2r_horizon_sweep"
    [model]            # builtin = "planar_2r" + params, or urdf = "robot.urdf" + base/tip/locked
    [task]             # kind = "solve" | "feedforward" | "simulate", options in [task.<kind>]
    [sweep]            # grid = {"task.solve.T" = [1, 2]} or cases = [{...}, ...]
    [outputs]          # plots = [...], formats = [...]

A sweep names spec fields by dotted path: ``task.solve.T``, an entry of a list
(``task.solve.qT.1``, the second joint; ``model.params.masses.0`` of a built-in's list
parameter) or of a table (``model.params.m2``, ``model.viscous.joint1``,
``model.locked.elbow_joint``); nested TOML tables in a grid or a case are dotted paths
too. Two swept paths of one grid or case may not overlap (``task.solve.qT`` and
``task.solve.qT.1``), a grid may not list a value twice and no two cases may resolve to
the same case. Validation normalises the spec:
numbers in real-valued fields become floats (``T = 2`` and ``T = 2.0`` are the same case)
and ``outputs.plots``/``outputs.formats`` are sorted sets.
"""

from __future__ import annotations

import copy
import datetime as _dt
import difflib
import inspect
import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from models.catalogue import CATALOGUE
from ocp.collocation.problem import OBJECTIVE_TERMS

#: Work-size bounds (a spec beyond them is an error, not an hour of swapping).
MAX_SAMPLES = 1_000_000  # samples of one trajectory or table (rate × duration)
MAX_INTERVALS = 10_000  # task.solve.N
MAX_RATE = 1e6  # Hz
MAX_CASES = 100_000  # cases of one sweep


class SpecError(ValueError):
    """A spec that cannot run. ``str(err)`` is 'FILE: KEY.PATH: message'; the parts are
    ``err.source``, ``err.key`` and ``err.detail``."""

    def __init__(self, source: str, key: str, message: str):
        self.source, self.key, self.detail = source, key, message
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


# ---------------------------------------------------------------------- TOML forms
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def toml_key(k: str) -> str:
    """A table key as TOML writes it (quoted unless bare)."""
    return k if _BARE_KEY.fullmatch(k) else json.dumps(k, ensure_ascii=False)


def toml_value(v: Any, limit: int = 120) -> str:
    """``v`` in TOML syntax (true, "text", [1.0, 2.0], { a = 1 }), cut to ``limit`` chars."""
    s = _toml(v)
    return s if len(s) <= limit else s[: limit - 4] + " ..."


def _toml(v: Any) -> str:
    if v is None:
        return '"free"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{toml_key(str(k))} = {_toml(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (_dt.date, _dt.time)):
        return v.isoformat()
    return str(v)


def _type_name(v) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a number"
    if isinstance(v, (_dt.date, _dt.time)):
        return "a date/time"
    return {dict: "a table", list: "a list", str: "a string"}.get(type(v), type(v).__name__)


def _got(v) -> str:
    """'got VALUE' for a message; tables and lists also say what they are."""
    s = toml_value(v)
    return f"got {_type_name(v)} {s}" if isinstance(v, (dict, list)) else f"got {s}"


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def case_label(overrides: dict) -> str:
    """A case's overrides in TOML syntax: 'task.solve.T = 1.0, model.params.m2 = 2.0'."""
    return ", ".join(f"{k} = {toml_value(v, 60)}" for k, v in overrides.items())


# ---------------------------------------------------------------------- field checkers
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


class _Bad(Exception):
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
            raise _Bad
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
_VECTOR = vec()
WAYPOINTS = _Check(
    "a list of at least 2 joint vectors",
    lambda v: [_VECTOR(w) for w in _list(v, 2)],
    item=_VECTOR,
    entries="list",
)
RATE = num(0, MAX_RATE, strict_lo=True, default=1000.0)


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
        "compile": boolean(False),
    },
    "task": {
        "kind": choice("solve", "feedforward", "simulate"),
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
            "limits": {
                "q_lower": vec(allow_scalar=True),
                "q_upper": vec(allow_scalar=True),
                "velocity": vec(allow_scalar=True, lo=0, strict_lo=True),
                "effort": vec(allow_scalar=True, lo=0, strict_lo=True),
            },
            "verify": boolean(False),
            "feedforward": boolean(False),
            "rate": RATE,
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


def _suggest(key: str, options) -> str:
    options = [str(o) for o in options]
    close = difflib.get_close_matches(key, options, n=1, cutoff=0.5)
    if close:
        return f" (did you mean {_toml(close[0])}?)"
    return f" (allowed: {', '.join(sorted(options))})" if options else ""


def _schema_at(path: list[str]):
    node: Any = SCHEMA
    for k in path:
        if not isinstance(node, dict) or k not in node:
            return None
        node = node[k]
    return node


def _walk(src: str, data: Any, node: dict, path: list[str], swept=frozenset()) -> dict:
    if not isinstance(data, dict):
        raise SpecError(src, ".".join(path), f"expected a table, {_got(data)}")
    out = {}
    for k, v in data.items():
        key = ".".join([*path, toml_key(k)])
        if k not in node:
            raise SpecError(src, key, f"unknown key{_suggest(k, node)}")
        sub = node[k]
        if isinstance(sub, dict):
            out[k] = _walk(src, v, sub, [*path, k], swept)
        else:
            try:
                out[k] = sub(v)
            except (_Bad, TypeError, ValueError) as e:
                raise _fail(src, key, sub, v, e) from None
    for k, sub in node.items():
        dotted = ".".join([*path, k])
        if isinstance(sub, _Check) and sub.required and k not in data and dotted not in swept:
            raise SpecError(src, dotted, f"missing: expected {sub.expected}")
    return out


# ---------------------------------------------------------------------- built-in params
def _param_check(name: str, p: inspect.Parameter) -> _Check:
    """What a built-in's constructor parameter accepts, from its annotation or default."""
    ann = p.annotation if isinstance(p.annotation, str) else getattr(p.annotation, "__name__", "")
    ann = ann.replace(" ", "")
    default = p.default
    if ann == "bool" or isinstance(default, bool):
        return boolean()
    if ann == "int" or (ann == "" and isinstance(default, int)):
        return num(integer=True)
    if ann == "float":
        return num()
    if ann in ("str", "str|None", "Optional[str]") or isinstance(default, str):
        return string()
    if isinstance(default, float):  # e.g. masses=1.0: one number, or one per joint
        return vec(allow_scalar=True)
    if isinstance(default, (tuple, list)):  # a sweep of an entry starts from the default
        return vec(default=list(default))

    def anything(v):
        if isinstance(v, dict):
            raise _Bad
        if isinstance(v, list):
            return vec()(v)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return _number()(v) if isinstance(v, float) else v
        return v

    return _Check(
        "a number, a list of numbers, a string or true/false",
        anything,
        item=num(),
        entries="list",
    )


def _builtin_signature(builtin: str) -> dict[str, inspect.Parameter]:
    sig = inspect.signature(CATALOGUE[builtin])
    return {
        n: p
        for n, p in sig.parameters.items()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    }


def builtin_parameters(builtin: str) -> list[str]:
    """The parameters of a built-in model as a spec writes them: 'm1 = 1.0', or
    'n (required, an integer)' for one without a default."""
    out = []
    for k, p in _builtin_signature(builtin).items():
        if p.default is inspect.Parameter.empty:
            out.append(f"{k} (required, {_param_check(k, p).expected})")
        elif p.default is None:
            out.append(f"{k} (optional, {_param_check(k, p).expected})")
        else:
            out.append(f"{k} = {toml_value(p.default)}")
    return out


def _check_builtin_params(src: str, builtin: str, params: dict, swept) -> dict:
    allowed = _builtin_signature(builtin)
    out = {}
    for k, v in params.items():
        key = f"model.params.{toml_key(k)}"
        if k not in allowed:
            raise SpecError(src, key, f"unknown parameter of {builtin}{_suggest(k, allowed)}")
        chk = _param_check(k, allowed[k])
        try:
            out[k] = chk(v)
        except (_Bad, TypeError, ValueError) as e:
            raise _fail(src, key, chk, v, e) from None
    for k, p in allowed.items():
        if p.default is inspect.Parameter.empty and k not in out:
            if f"model.params.{k}" in swept or "model.params" in swept:
                continue
            chk = _param_check(k, p)
            raise SpecError(
                src, f"model.params.{toml_key(k)}", f"missing: {builtin} needs {k} ({chk.expected})"
            )
    return out


# ---------------------------------------------------------------------- spec and cases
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


class _PathError(Exception):
    pass


#: What an entry of a built-in parameter is when the built-in is not known yet (it is
#: swept): the case's own check (against the built-in it names) decides.
_ANY_PARAM = _Check("the built-in's parameter", lambda v: v, entries="any")
_ANY_PARAM.item = _ANY_PARAM


def _builtin_of(raw: dict, overrides: dict | None = None) -> str | None:
    """The built-in a (raw) spec, with ``overrides`` applied, names, if it names one."""
    model = raw.get("model") if isinstance(raw, dict) else None
    b = model.get("builtin") if isinstance(model, dict) else None
    if overrides and "model.builtin" in overrides:
        b = overrides["model.builtin"]
    if overrides and "model.urdf" in overrides:
        return None
    return b if isinstance(b, str) and b in CATALOGUE else None


def _entry_check(chk: _Check, part: str, builtin: str | None, strict: bool) -> _Check:
    """The check of entry ``part`` of a value checked by ``chk`` (a built-in parameter's
    from the built-in's signature). ``strict``: an unknown parameter is a _PathError."""
    if chk is PARAMS:
        if builtin is None:
            return _ANY_PARAM
        sig = _builtin_signature(builtin)
        if part in sig:
            return _param_check(part, sig[part])
        if strict:
            raise _PathError(
                f"model.params.{toml_key(part)}: unknown parameter of {builtin}"
                f"{_suggest(part, sig)}"
            )
        return _ANY_PARAM
    return chk.item


def _bracket_hint(dotted: str) -> str | None:
    """'a.b[1]' or 'a["k"]' written as a dotted path ('a.b.1', 'a.k'), if it has brackets."""
    if "[" not in dotted and "]" not in dotted:
        return None
    fixed = re.sub(r"\[\s*(-?\d+)\s*\]", r".\1", dotted)
    fixed = re.sub(r"""\[\s*["']([^"'\]]*)["']\s*\]""", r".\1", fixed)
    return fixed if fixed != dotted else None


def _field_at(dotted: str, builtin: str | None = None) -> _Check:
    """The check of what a sweep path names: a schema leaf, or an entry of a leaf's value
    (a list element or a table entry; a built-in parameter as ``builtin`` takes it, or
    any value when the built-in is not known). Raises _PathError saying why the path
    names nothing."""
    if dotted in _NOT_SWEEPABLE:
        raise _PathError(f"{dotted} cannot be swept: {_NOT_SWEEPABLE[dotted]}")
    hint = _bracket_hint(dotted)
    if hint is not None:
        raise _PathError(
            f"{dotted} is not a dotted path: entries are written with dots, "
            f"not brackets (did you mean {_toml(hint)}?)"
        )
    parts = dotted.split(".")
    if not all(parts):
        raise _PathError(f"{json.dumps(dotted)} is not a dotted path (an empty part)")
    node: Any = {k: v for k, v in SCHEMA.items() if k != "sweep"}
    for i, p in enumerate(parts):
        if isinstance(node, dict):
            if p not in node:
                where = ".".join(parts[:i]) or "the spec"
                raise _PathError(
                    f"{dotted} is not a spec field: {where} has no key {toml_key(p)}"
                    f"{_suggest(p, node)}"
                )
            node = node[p]
            continue
        # below a leaf: entries of its value
        leaf_path = ".".join(parts[:i])
        chk = node
        if chk.entries == "any":
            continue
        if chk.entries is None:
            raise _PathError(
                f"{dotted} names nothing: {leaf_path} is a single value ({chk.expected}), "
                "without entries; sweep the whole field"
            )
        if chk.entries == "list":
            if not p.isdigit():
                raise _PathError(
                    f"{dotted} names nothing: {leaf_path} is a list ({chk.expected}); its "
                    "entries are numbered 0, 1, ..."
                )
            if str(int(p)) != p:
                fixed = ".".join([*parts[:i], str(int(p)), *parts[i + 1 :]])
                raise _PathError(
                    f"{dotted}: write list entries without leading zeros "
                    f"(did you mean {_toml(fixed)}?)"
                )
        node = _entry_check(chk, p, builtin, strict=True)
    if isinstance(node, dict):
        raise _PathError(f"{dotted} is a table: sweep its fields, e.g. {dotted}.<key>")
    return node


def _leaf_depth(dotted: str) -> int:
    """How many parts of ``dotted`` name schema tables and the leaf (the rest are entries)."""
    node: Any = SCHEMA
    for i, p in enumerate(dotted.split(".")):
        if not isinstance(node, dict):
            return i
        node = node.get(p)
    return len(dotted.split("."))


def _apply(raw: dict, dotted: str, value, builtin: str | None = None) -> None:
    """Set the (raw, unvalidated) spec's field ``dotted`` to ``value`` (entries of
    model.params as ``builtin`` takes them); raises _PathError when the spec has no such
    entry."""
    parts = dotted.split(".")
    depth = _leaf_depth(dotted)
    node = raw
    for i, p in enumerate(parts[: depth - 1]):
        nxt = node.get(p)
        if nxt is None:
            nxt = node[p] = {}
        elif not isinstance(nxt, dict):
            raise _PathError(
                f"{'.'.join(parts[: i + 1])} is {toml_value(nxt)}, not a table ({dotted})"
            )
        node = nxt
    container: Any = node
    key: Any = parts[depth - 1]
    chk: Any = _schema_at(parts[:depth])
    for j, p in enumerate(parts[depth:]):
        here = ".".join(parts[: depth + j])
        missing = isinstance(container, dict) and key not in container
        cur = None if missing else container[key]
        if missing and chk.entries == "list" and isinstance(chk.default, list):
            missing, cur = False, container.setdefault(key, copy.deepcopy(chk.default))
        if missing:
            if chk.entries != "table":
                raise _PathError(
                    f"{here} is not set in the spec, so {dotted} names nothing: give {here} "
                    "in full, then sweep its entries"
                )
            cur = container[key] = {}
        if isinstance(cur, list) and chk.entries in ("list", "any"):
            if not p.isdigit():
                raise _PathError(f"{here} is a list: its entries are numbered 0, 1, ... ({dotted})")
            i = int(p)
            if i >= len(cur):
                raise _PathError(
                    f"{here} has {len(cur)} entries (0 to {len(cur) - 1}): {dotted} is out of range"
                )
            container, key = cur, i
        elif isinstance(cur, dict) and chk.entries in ("table", "any"):
            container, key = cur, p
        else:
            hint = " (give it as a table { name = value } to set entries one by one)"
            raise _PathError(
                f"{here} is {toml_value(cur)}, a single value: {dotted} names nothing"
                + (hint if chk.entries == "table" else "")
            )
        chk = _entry_check(chk, p, builtin, strict=False)
    container[key] = value


def _check_sweep_value(dotted: str, value, builtin: str | None = None):
    """One swept value checked against its field (or entry) where the schema knows it:
    the normalised value (raises _PathError)."""
    chk = _field_at(dotted, builtin)
    try:
        return chk(value)
    except (_Bad, TypeError, ValueError) as e:
        err = _fail("", dotted, chk, value, e)
        raise _PathError(f"{err.key}: {err.detail}") from None


class _Twice(Exception):
    """A dotted path given twice in one table (as nested tables and as a quoted key)."""


def _flatten_grid(grid: dict, prefix: str = "", out: dict | None = None) -> dict:
    """[sweep.grid] with TOML dotted keys (nested tables) -> {"a.b.c": [values]}."""
    out = {} if out is None else out
    for k, v in grid.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            _flatten_grid(v, key + ".", out)
        elif key in out:
            raise _Twice(key)
        else:
            out[key] = v
    return out


def _flatten_case(
    d: dict, base: dict, builtin: str | None, prefix: str = "", out: dict | None = None
) -> dict:
    """A case table, nested (TOML dotted keys) or with quoted dotted keys -> {"a.b.c": v},
    as the grid flattens: a table below a spec table, a list field or a table field the
    spec leaves unset or sets to a table names entries. A table for a field the spec
    sets to a single value replaces it (``model.viscous = { joint1 = 0.1 }`` over 0.1)."""
    out = {} if out is None else out
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            node = _schema_at(key.split("."))
            if not isinstance(node, dict):
                try:
                    node = _field_at(key, builtin)
                except _PathError:
                    node = None
            if isinstance(node, dict) or (
                isinstance(node, _Check)
                and (
                    node.entries in ("list", "any")
                    or (node.entries == "table" and isinstance(get_dotted(base, key, {}), dict))
                )
            ):
                _flatten_case(v, base, builtin, key + ".", out)
                continue
        if key in out:
            raise _Twice(key)
        out[key] = v
    return out


def _overlap(keys) -> tuple[str, str] | None:
    """Two swept paths of which one is part of the other ("a.b" and "a.b.1"), if any."""
    for a in keys:
        for b in keys:
            if b.startswith(a + "."):
                return a, b
    return None


def _same(v) -> str:
    """A normalised value as a comparable text."""
    return json.dumps(v, sort_keys=True, default=str)


def _validate_sweep(src: str, sweep: Any, base: dict) -> tuple[list[str], list[dict], list]:
    """(keys, combos, places) of a [sweep] table: combos are {dotted: raw value}, places
    say per combo where it comes from ({dotted: key path}, label). Overlapping paths,
    repeated grid values and empty cases are errors."""
    if not isinstance(sweep, dict):
        raise SpecError(src, "sweep", f"expected a table with grid or cases, {_got(sweep)}")
    for k in sweep:
        if k not in ("grid", "cases"):
            raise SpecError(
                src, f"sweep.{toml_key(k)}", f"unknown key{_suggest(k, SCHEMA['sweep'])}"
            )
    if "grid" in sweep and "cases" in sweep:
        raise SpecError(src, "sweep", "give either grid or cases, not both")
    if not sweep:
        raise SpecError(
            src, "sweep", 'empty: give grid = { "dotted.path" = [values] } or cases = [{ ... }]'
        )

    def twice(where: str, dotted: str) -> SpecError:
        return SpecError(
            src,
            f"{where}.{json.dumps(dotted)}",
            "given twice (as nested tables and as a quoted dotted key): give it once",
        )

    def overlap(where: str, a: str, b: str) -> SpecError:
        return SpecError(
            src,
            f"{where}.{json.dumps(b)}",
            f"overlaps {where}.{json.dumps(a)}: {b} is part of {a}, so the two would "
            "set the same value; sweep one of them",
        )

    if "grid" in sweep:
        where: dict[str, str] = {}
        grid = sweep["grid"]
        if not isinstance(grid, dict) or not grid:
            raise SpecError(
                src, "sweep.grid", f'expected a table {{ "dotted.path" = [values] }}, {_got(grid)}'
            )
        try:
            grid = _flatten_grid(grid)
        except _Twice as e:
            raise twice("sweep.grid", e.args[0]) from None
        builtin = None if {"model.builtin", "model.urdf"} & set(grid) else _builtin_of(base)
        n = 1
        for dotted, values in grid.items():
            key = f"sweep.grid.{json.dumps(dotted)}"
            where[dotted] = key
            if not isinstance(values, list) or not values:
                raise SpecError(src, key, f"expected a non-empty list of values, {_got(values)}")
            seen: dict[str, int] = {}
            for i, v in enumerate(values):
                try:
                    norm = _check_sweep_value(dotted, v, builtin)
                except _PathError as e:
                    raise SpecError(src, key, str(e)) from None
                if _same(norm) in seen:
                    raise SpecError(
                        src,
                        key,
                        f"{toml_value(norm)} is listed twice (values {seen[_same(norm)]} and "
                        f"{i} of {toml_value(values)}): each value gives one case, give it once",
                    )
                seen[_same(norm)] = i
            n *= len(values)
        pair = _overlap(grid)
        if pair:
            raise overlap("sweep.grid", *pair)
        if n > MAX_CASES:
            raise SpecError(
                src, "sweep.grid", f"{n} cases; at most {MAX_CASES} (split the sweep into specs)"
            )
        keys = list(grid)
        combos = [dict(zip(keys, vals)) for vals in itertools.product(*grid.values())]
        return keys, combos, [(where, "sweep case")] * len(combos)
    cases = sweep["cases"]
    if not isinstance(cases, list) or not cases or not all(isinstance(c, dict) for c in cases):
        raise SpecError(src, "sweep.cases", f"expected a non-empty list of tables, {_got(cases)}")
    if len(cases) > MAX_CASES:
        raise SpecError(src, "sweep.cases", f"{len(cases)} cases; at most {MAX_CASES}")
    combos, keys, places = [], [], []
    for i, c in enumerate(cases):
        where = {}
        try:  # the case's built-in (it may set model.builtin itself) decides model.params
            flat = _flatten_case(c, base, _builtin_of(base))
            builtin = _builtin_of(base, flat)
            flat = _flatten_case(c, base, builtin)
        except _Twice as e:
            raise twice(f"sweep.cases[{i}]", e.args[0]) from None
        if not flat:
            raise SpecError(src, f"sweep.cases[{i}]", "empty: a case sets at least one field")
        for dotted, v in flat.items():
            key = f"sweep.cases[{i}].{json.dumps(dotted)}"
            where[dotted] = key
            try:
                _check_sweep_value(dotted, v, builtin)
            except _PathError as e:
                raise SpecError(src, key, str(e)) from None
            if dotted not in keys:
                keys.append(dotted)
        pair = _overlap(flat)
        if pair:
            raise overlap(f"sweep.cases[{i}]", *pair)
        combos.append(flat)
        places.append((where, f"sweep.cases[{i}]:"))
    return keys, combos, places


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
    from ocp.experiments import case_id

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


def _resolve(src: str, base_dir: Path, raw: dict, swept) -> dict:
    """The checked, normalised spec ``raw`` (without its sweep), defaults filled in.
    Fields in ``swept`` may be missing (the sweep gives them)."""
    out = _walk(src, raw, {k: v for k, v in SCHEMA.items() if k != "sweep"}, [], swept)

    def is_swept(path: str) -> bool:
        return any(s == path or s.startswith(path + ".") for s in swept)

    model = out.get("model")
    if model is None:
        if not (is_swept("model.builtin") or is_swept("model.urdf")):
            raise SpecError(src, "model", "missing: give model.builtin or model.urdf")
        model = {}
    if "builtin" in model and "urdf" in model:
        raise SpecError(src, "model", "give exactly one of model.builtin or model.urdf, not both")
    if not ({"builtin", "urdf"} & set(model)) and not (
        is_swept("model.builtin") or is_swept("model.urdf")
    ):
        raise SpecError(src, "model", "give model.builtin or model.urdf")
    if "builtin" in model:
        model["params"] = _check_builtin_params(
            src, model["builtin"], model.get("params", {}), swept
        )
        if not model["params"]:
            del model["params"]
    elif "params" in model and not is_swept("model.builtin"):
        raise SpecError(src, "model.params", "only valid with model.builtin")
    if "urdf" in model:
        path = (base_dir / model["urdf"]).resolve()
        if not path.is_file():
            what = "is a folder, not a file" if path.is_dir() else "not found"
            raise SpecError(
                src, "model.urdf", f"model file {what}: {_toml(model['urdf'])} (looked at {path})"
            )
        model["urdf"] = str(path)
    elif not is_swept("model.urdf"):
        for k in ("base", "tip", "locked"):
            if k in model:
                raise SpecError(src, f"model.{k}", "only valid with model.urdf")

    task = out.get("task")
    kinds = ", ".join(_toml(k) for k in ("solve", "feedforward", "simulate"))
    if task is None or "kind" not in task:
        raise SpecError(src, "task.kind", f"missing: expected one of {kinds}")
    kind = task["kind"]
    for other in ("solve", "feedforward", "simulate"):
        if other != kind and other in task:
            raise SpecError(
                src,
                f"task.{other}",
                f"options for {_toml(other)} given, but task.kind is {_toml(kind)}",
            )
    opts = task.setdefault(kind, {})
    pre = f"task.{kind}"
    required = {
        "solve": ("T", "q0", "qT"),
        "feedforward": ("v_max", "a_max", "j_max"),
        "simulate": ("q0", "duration"),
    }
    for r in required[kind]:
        if r not in opts and f"{pre}.{r}" not in swept:
            raise SpecError(src, f"{pre}.{r}", "missing required field")
    if kind == "solve":
        obj = opts.get("objective", "torque")
        has_time = obj == "time" or (isinstance(obj, dict) and "time" in obj)
        if has_time and "T" in opts and not isinstance(opts["T"], list) and f"{pre}.T" not in swept:
            raise SpecError(
                src,
                f"{pre}.objective",
                f"the {_toml('time')} objective needs a free horizon T = [T_min, T_max], "
                f"got T = {toml_value(opts['T'])}",
            )
    if kind == "feedforward":
        given = {k for k in ("q0", "qT", "waypoints") if k in opts or is_swept(f"{pre}.{k}")}
        if "waypoints" in given and given & {"q0", "qT"}:
            raise SpecError(src, pre, "give q0 and qT, or waypoints, not both")
        if "waypoints" not in given and given != {"q0", "qT"}:
            missing = "qT" if "q0" in given else "q0"
            raise SpecError(src, f"{pre}.{missing}", "missing: give q0 and qT, or waypoints")
    if kind == "simulate":
        if "torque" in opts and "controller" in opts:
            raise SpecError(src, pre, "give torque or controller, not both")
        if "reference" in opts and "controller" not in opts and not is_swept(f"{pre}.controller"):
            raise SpecError(
                src,
                f"{pre}.reference",
                "a reference needs a controller to follow it: add [task.simulate.controller]",
            )
    # defaults
    for k, chk in SCHEMA["task"][kind].items():
        if isinstance(chk, _Check) and chk.default is not None and k not in opts:
            opts[k] = copy.deepcopy(chk.default)
    outs = out.setdefault("outputs", {})
    for k, chk in SCHEMA["outputs"].items():
        outs.setdefault(k, copy.deepcopy(chk.default))
    explicit = (
        raw.get("outputs", {}).get("plots", []) if isinstance(raw.get("outputs"), dict) else []
    )
    if "terms" in explicit and not is_swept(f"{pre}.feedforward"):
        if not (kind == "feedforward" or (kind == "solve" and opts.get("feedforward"))):
            raise SpecError(
                src,
                "outputs.plots",
                f'"terms" (the torque-term breakdown) needs a feedforward table: '
                f'task.kind = "feedforward", or task.solve.feedforward = true; '
                f"the task is {_toml(kind)}" + (" without feedforward" if kind == "solve" else ""),
            )
    out.setdefault("seed", 0)
    out["model"] = model
    return out


# ---------------------------------------------------------------------- against the model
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
    from ocp.experiments import build_robot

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


def _values(n: int) -> str:
    return "1 value" if n == 1 else f"{n} values"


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
