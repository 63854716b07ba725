"""A built-in model's parameters as a spec gives them (``model.params``): each checked
from the catalogue constructor's signature (its annotations and defaults)."""

from __future__ import annotations

import inspect

from models.catalogue import CATALOGUE
from ocp.experiments.forms import _suggest, toml_key, toml_value
from ocp.experiments.schema import (
    SpecError,
    _Bad,
    _Check,
    _fail,
    _number,
    boolean,
    num,
    string,
    vec,
)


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
