"""Values in TOML syntax for messages: keys, values, "got ..." texts and did-you-mean hints."""

from __future__ import annotations

import datetime as _dt
import difflib
import json
import math
import re
from typing import Any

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


def _suggest(key: str, options) -> str:
    options = [str(o) for o in options]
    same = [o for o in options if o.casefold() == key.casefold()]  # L1 printed, l1 the name
    close = same or difflib.get_close_matches(key, options, n=1, cutoff=0.5)
    if close:
        return f" (did you mean {_toml(close[0])}?)"
    return f" (allowed: {', '.join(sorted(options))})" if options else ""


def _values(n: int) -> str:
    return "1 value" if n == 1 else f"{n} values"
