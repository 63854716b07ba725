"""Sweeps: dotted paths to spec fields, grid and case flattening, and the sweep's cases.

A sweep names spec fields by dotted path: ``task.solve.T``, an entry of a list
(``task.solve.qT.1``, the second joint; ``model.params.masses.0`` of a built-in's list
parameter) or of a table (``model.params.m2``, ``model.viscous.joint1``,
``model.locked.elbow_joint``); nested TOML tables in a grid or a case are dotted paths
too. Two swept paths of one grid or case may not overlap (``task.solve.qT`` and
``task.solve.qT.1``), a grid may not list a value twice.
"""

from __future__ import annotations

import copy
import functools
import itertools
import json
import re
from typing import Any

from models.catalogue import CATALOGUE
from models.errors import RobotOcpError
from ocp.experiments.forms import _got, _suggest, _toml, toml_key, toml_value
from ocp.experiments.model_params import _builtin_signature, _param_check
from ocp.experiments.schema import (
    _NOT_SWEEPABLE,
    MAX_CASES,
    PARAMS,
    SCHEMA,
    SpecError,
    _Bad,
    _Check,
    _fail,
    _schema_at,
    get_dotted,
)


class _PathError(RobotOcpError):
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
    fields = getattr(chk, "fields", None)
    if fields is not None:  # a record: each field its own check
        if part in fields:
            return fields[part]
        if strict:
            raise _PathError(f"{part}: unknown key{_suggest(part, fields)}")
        return _ANY_PARAM
    return chk.item


def _bracket_hint(dotted: str) -> str | None:
    """'a.b[1]' or 'a["k"]' written as a dotted path ('a.b.1', 'a.k'), if it has brackets."""
    if "[" not in dotted and "]" not in dotted:
        return None
    fixed = re.sub(r"\[\s*(-?\d+)\s*\]", r".\1", dotted)
    fixed = re.sub(r"""\[\s*["']([^"'\]]*)["']\s*\]""", r".\1", fixed)
    return fixed if fixed != dotted else None


@functools.lru_cache(maxsize=256)  # a grid checks each of its values at the same path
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


class _Twice(RobotOcpError):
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
                same = _same(norm)
                if same in seen:
                    raise SpecError(
                        src,
                        key,
                        f"{toml_value(norm)} is listed twice (values {seen[same]} and "
                        f"{i} of {toml_value(values)}): each value gives one case, give it once",
                    )
                seen[same] = i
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
