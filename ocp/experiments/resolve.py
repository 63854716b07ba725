"""A spec (without its sweep) checked against the schema and normalised: the model
section's rules (one of builtin or urdf, its parameters, the URDF path), the task's
required fields and combinations, and the defaults filled in."""

from __future__ import annotations

import copy
from pathlib import Path

from ocp.experiments.forms import _toml, toml_value
from ocp.experiments.model_params import _check_builtin_params
from ocp.experiments.schema import SCHEMA, SpecError, _Check, walk_all


def _swept_test(swept):
    def is_swept(path: str) -> bool:
        return any(s == path or s.startswith(path + ".") for s in swept)

    return is_swept


def _resolve_model(src: str, base_dir: Path, model: dict | None, swept) -> dict:
    """The model section's rules: one of builtin or urdf, the built-in's parameters, the
    URDF file (made absolute) and the URDF-only keys."""
    is_swept = _swept_test(swept)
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
    return model


_REQUIRED = {
    "solve": ("T", "q0", "qT"),
    "feedforward": ("v_max", "a_max", "j_max"),
    "simulate": ("q0", "duration"),
    "identify": ("data",),
}
_KINDS = ("solve", "feedforward", "simulate", "identify")


def _resolve_files(src: str, base_dir: Path, opts: dict, pre: str) -> None:
    """``task.identify.data`` and ``.validation``: files relative to the spec, made absolute."""
    for key in ("data", "validation"):
        if key not in opts:
            continue
        paths = []
        for i, name in enumerate(opts[key]):
            path = (base_dir / name).resolve()
            if not path.is_file():
                raise SpecError(
                    src, f"{pre}.{key}.{i}", f"file not found: {_toml(name)} (looked at {path})"
                )
            paths.append(str(path))
        opts[key] = paths


def _resolve_task(src: str, task: dict | None, swept) -> tuple[str, dict]:
    """The task's kind, its required fields and combinations, and its defaults."""
    is_swept = _swept_test(swept)
    kinds = ", ".join(_toml(k) for k in _KINDS)
    if task is None or "kind" not in task:
        raise SpecError(src, "task.kind", f"missing: expected one of {kinds}")
    kind = task["kind"]
    for other in _KINDS:
        if other != kind and other in task:
            raise SpecError(
                src,
                f"task.{other}",
                f"options for {_toml(other)} given, but task.kind is {_toml(kind)}",
            )
    opts = task.setdefault(kind, {})
    pre = f"task.{kind}"
    for r in _REQUIRED[kind]:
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
    for k, chk in SCHEMA["task"][kind].items():  # defaults
        if isinstance(chk, _Check) and chk.default is not None and k not in opts:
            opts[k] = copy.deepcopy(chk.default)
    return kind, opts


def _resolve(src: str, base_dir: Path, raw: dict, swept) -> dict:
    """The checked, normalised spec ``raw`` (without its sweep), defaults filled in.
    Fields in ``swept`` may be missing (the sweep gives them)."""
    out = walk_all(src, raw, {k: v for k, v in SCHEMA.items() if k != "sweep"}, swept)
    model = _resolve_model(src, base_dir, out.get("model"), swept)
    kind, opts = _resolve_task(src, out.get("task"), swept)
    pre = f"task.{kind}"
    if kind == "identify":
        _resolve_files(src, base_dir, opts, pre)
    outs = out.setdefault("outputs", {})
    for k, chk in SCHEMA["outputs"].items():
        outs.setdefault(k, copy.deepcopy(chk.default))
    explicit = (
        raw.get("outputs", {}).get("plots", []) if isinstance(raw.get("outputs"), dict) else []
    )
    if "terms" in explicit and not _swept_test(swept)(f"{pre}.feedforward"):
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
