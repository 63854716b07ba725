"""Units and texts of spec fields in figures: :func:`parameter_unit`, :func:`parameter_label`,
:func:`format_value` and :func:`case_title` (a sweep case's subtitle)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from models.units import JOINT_UNITS as _UNIT
from ocp.plotting.figures import display_unit

# ---------------------------------------------------------------------------- spec units
#: Units of spec fields that do not depend on the joint type, by the last part of their
#: dotted path (built-in model constructor arguments included).
SPEC_UNITS = {
    "T": "s",
    "duration": "s",
    "rate": "Hz",
    "payload_mass": "kg",
    "payload_error": "kg",
    "m": "kg",
    "m1": "kg",
    "m2": "kg",
    "m_cart": "kg",
    "m_pole": "kg",
    "masses": "kg",
    "l": "m",
    "l1": "m",
    "l2": "m",
    "lengths": "m",
    "g": "m/s²",
    "gravity": "m/s²",
    "damping": "N·m·s/rad",
}
# quantity -> (unit on a revolute joint, unit on a prismatic joint); the trajectory
# fields' units are those of ocp.trajectory
_JOINT_QUANTITY = {
    **{
        quantity: (display_unit(_UNIT["rad"][f]), display_unit(_UNIT["m"][f]))
        for quantity, f in (
            ("position", "q"),
            ("velocity", "qd"),
            ("acceleration", "qdd"),
            ("jerk", "jerk"),
            ("effort", "tau"),
        )
    },
    "viscous": ("N·m·s/rad", "N·s/m"),
    "armature": ("kg·m²", "kg"),
    "stiffness": ("N·m/rad", "N/m"),
    "damping_gain": ("N·m·s/rad", "N·s/m"),
}
# last part of a dotted path -> quantity (per joint)
_JOINT_FIELDS = {
    "q0": "position",
    "qT": "position",
    "q_lower": "position",
    "q_upper": "position",
    "waypoints": "position",
    "qd0": "velocity",
    "qdT": "velocity",
    "velocity": "velocity",
    "v_max": "velocity",
    "a_max": "acceleration",
    "j_max": "jerk",
    "effort": "effort",
    "torque": "effort",
    "coulomb": "effort",
    "viscous": "viscous",
    "armature": "armature",
}
# gains: PD-type laws (N·m/rad, N·m·s/rad) or computed torque (1/s², 1/s)
_GAIN = {"Kp": ("stiffness", "1/s²"), "Kd": ("damping_gain", "1/s")}


def _joint_unit(quantity: str, joint_units: Sequence[str] | None, joint: int | None = None) -> str:
    rad, m = _JOINT_QUANTITY[quantity]
    if joint is not None and joint_units is not None and 0 <= joint < len(joint_units):
        kinds = {joint_units[joint]}
    else:
        kinds = set(joint_units or ())
    if kinds == {"rad"}:
        return rad
    if kinds == {"m"}:
        return m
    return f"{rad} or {m}"


_JOINT_TYPES: dict[tuple, dict[str, str]] = {}  # model key -> {joint name: type}


def joint_types_of(model: Mapping | None) -> dict[str, str]:
    """Joint name -> ``"revolute"`` or ``"prismatic"`` for the moving joints of a (resolved)
    model spec section, locked ones included; {} when it cannot be told.

    For a URDF model these are all the file's revolute/continuous/prismatic joints (only
    their ``type`` attributes are read; cached per file, refreshed when it changes); a
    built-in one is built from its parameters (cached).
    """
    if not isinstance(model, Mapping):
        return {}
    try:
        if "urdf" in model:
            path = os.path.abspath(os.fspath(model["urdf"]))
            st = os.stat(path)
            key: tuple = ("urdf", path, st.st_mtime_ns, st.st_size)
        elif "builtin" in model:
            key = ("builtin", model["builtin"], repr(sorted((model.get("params") or {}).items())))
        else:
            return {}
    except (OSError, TypeError, ValueError):
        return {}
    types = _JOINT_TYPES.get(key)
    if types is None:
        try:
            if key[0] == "urdf":
                from models.urdf import _parse_safely, _read_source

                root = _parse_safely(*_read_source(key[1]))
                kinds = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}
                types = {
                    j.get("name"): kinds[j.get("type")]
                    for j in root.iter("joint")
                    if j.get("type") in kinds
                }
            else:
                from models.catalogue import CATALOGUE

                robot = CATALOGUE[model["builtin"]](**dict(model.get("params") or {}))
                types = {j.name: j.type for j in robot.joints}
        except Exception:  # a model that does not build or parse (an error case): unknown
            types = {}
        _JOINT_TYPES[key] = types
    return types


def _typed_unit(quantity: str, joint_type: str | None) -> str:
    rad, m = _JOINT_QUANTITY[quantity]
    return {"revolute": rad, "prismatic": m}.get(joint_type, f"{rad} or {m}")


def parameter_unit(
    dotted: str,
    *,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> str | None:
    """SI unit of the spec field ``dotted`` (e.g. ``"task.feedforward.v_max"`` -> ``"rad/s"``),
    or None for counts, names, flags and objective weights.

    Entries of a field have its unit: ``"task.solve.qT.1"`` (joint 1 of qT),
    ``"model.viscous.joint1"``, ``"model.params.masses.0"``. ``joint_units`` ('rad'/'m'
    per joint, :func:`ocp.trajectory.joint_units_of`) resolves per-joint fields to one unit
    (that of joint i for an entry i; else "rad/s or m/s"); ``spec`` (a resolved spec dict)
    tells which controller law a gain belongs to. Entries named by joint
    (``"model.locked.elbow_joint"``, ``"model.viscous.joint1"``) take the joint's type from
    ``joint_types`` (joint name -> "revolute"/"prismatic"), else from ``spec``'s model
    (:func:`joint_types_of`): locked joints are not in the reduced robot's ``joint_units``.
    """
    parts = dotted.split(".")

    def type_of(name: str) -> str | None:
        types = (
            joint_types if joint_types is not None else joint_types_of((spec or {}).get("model"))
        )
        return types.get(name)

    if parts[:2] == ["model", "locked"]:  # locked joints: their type is not in the chain
        return _typed_unit("position", type_of(".".join(parts[2:])) if len(parts) > 2 else None)
    if parts[:2] == ["model", "params"]:  # constructor arguments (and their list entries)
        return SPEC_UNITS.get(parts[2]) if len(parts) > 2 else None
    if parts[0] == "model" and len(parts) > 1 and parts[1] in ("viscous", "coulomb", "armature"):
        quantity = _JOINT_FIELDS[parts[1]]
        if len(parts) > 2:  # an entry: a joint name
            t = type_of(".".join(parts[2:]))
            if t is not None:
                return _typed_unit(quantity, t)
        return _joint_unit(quantity, joint_units)
    if "objective" in parts:
        return None  # an objective name or weights
    n_idx = 0  # trailing list indices: entries of the leaf
    while n_idx < len(parts) - 1 and parts[-1 - n_idx].isdigit():
        n_idx += 1
    leaf_at = len(parts) - 1 - n_idx
    leaf, idx = parts[leaf_at], [int(i) for i in parts[leaf_at + 1 :]]
    # the joint an entry names: waypoints.<k>.<joint>, otherwise <field>.<joint>
    joint = (idx[1] if len(idx) == 2 else None) if leaf == "waypoints" else (idx or [None])[0]
    if leaf in _GAIN:
        stiff, ct = _GAIN[leaf]
        law = None
        if "track" in parts:
            law = "computed_torque"  # the feedforward tracking check uses computed torque
        elif spec is not None:
            node: Any = spec
            for k in parts[:leaf_at]:
                node = node.get(k, {}) if isinstance(node, Mapping) else {}
            law = node.get("type") if isinstance(node, Mapping) else None
        if law == "computed_torque":
            return ct
        if law in ("pd", "gravity_pd"):
            return _joint_unit(stiff, joint_units, joint)
        return f"{_joint_unit(stiff, joint_units, joint)} (PD) or {ct} (computed torque)"
    if leaf in _JOINT_FIELDS:
        return _joint_unit(_JOINT_FIELDS[leaf], joint_units, joint)
    return SPEC_UNITS.get(leaf)


def parameter_label(
    dotted: str,
    *,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> str:
    """Axis label of a swept spec field: ``"task.solve.T"`` -> ``"task.solve.T [s]"``."""
    unit = parameter_unit(dotted, joint_units=joint_units, spec=spec, joint_types=joint_types)
    return f"{dotted} [{unit}]" if unit else dotted


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def format_value(v, unit: str | None = None) -> str:
    """Short text of a spec value: numbers to 4 significant digits, lists as [a, b],
    tables as {k: v}, booleans as true/false, None as "(not set)"; ``unit`` follows numbers."""

    def fmt(x) -> str:
        if isinstance(x, bool):
            return "true" if x else "false"
        if _is_number(x):
            x = float(x) + 0.0 if isinstance(x, (float, np.floating)) else int(x)  # no -0.0
            if isinstance(x, float):
                return f"{x:.1f}" if x.is_integer() and abs(x) < 1e6 else f"{x:.4g}"
            return str(x)
        if isinstance(x, (list, tuple, np.ndarray)):
            return "[" + ", ".join(fmt(y) for y in x) + "]"
        if isinstance(x, Mapping):
            return "{" + ", ".join(f"{k}: {fmt(y)}" for k, y in x.items()) + "}"
        if x is None:
            return "(not set)"
        return str(x)

    def numeric(x) -> bool:
        if isinstance(x, (list, tuple, np.ndarray)):
            return len(x) > 0 and all(numeric(y) for y in x)
        return _is_number(x)

    s = fmt(v)
    return f"{s} {unit}" if unit and numeric(v) else s


def case_title(
    parameters: Mapping,
    *,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> str:
    """One line naming a sweep case, e.g. ``"task.solve.T = 1.5 s, model.payload_mass = 2.0 kg"``
    (for the ``subtitle=`` of the per-case plots); units as :func:`parameter_unit`."""
    kw = dict(joint_units=joint_units, spec=spec, joint_types=joint_types)
    return ", ".join(
        f"{k} = {format_value(v, parameter_unit(k, **kw))}" for k, v in parameters.items()
    )
