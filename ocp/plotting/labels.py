"""Units and texts of spec fields in figures: :func:`parameter_unit`, :func:`parameter_label`,
:func:`format_value` and :func:`case_title` (a sweep case's subtitle)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from models.units import (
    GAIN_UNITS,
    PARAMETER_UNITS,
    POSITION_UNIT,
    QUANTITY_OF,
    display_unit,
    quantity_unit,
)

#: Last parts of dotted spec paths that hold one value per joint (their unit is that of
#: :data:`models.units.QUANTITY_OF` on the joint).
_PER_JOINT = frozenset(
    (
        *("q0", "qT", "q_lower", "q_upper", "waypoints", "qd0", "qdT", "velocity"),
        *("v_max", "a_max", "j_max", "effort", "torque", "coulomb", "viscous", "armature"),
    )
)
#: Per-joint tables of the model section, keyed by joint name.
_JOINT_TABLES = ("viscous", "coulomb", "armature")


def _spec_unit(name: str) -> str | None:
    """Display unit of a joint-type independent parameter ``name`` (None when unknown)."""
    unit = PARAMETER_UNITS.get(name)
    return display_unit(unit) if unit else None


def _joint_unit(quantity: str, joint_units: Sequence[str] | None, joint: int | None = None) -> str:
    """Display unit of ``quantity`` on joint ``joint`` (or on all joints when None or out of
    range) of a robot with ``joint_units`` ('rad'/'m' per joint); both units ("rad/s or m/s")
    when they are unknown or differ."""
    if joint is not None and joint_units is not None and 0 <= joint < len(joint_units):
        kinds = {joint_units[joint]}
    else:
        kinds = set(joint_units or ())
    if kinds not in ({"rad"}, {"m"}):
        kinds = {"rad", "m"}
    return display_unit(quantity_unit(QUANTITY_OF.get(quantity, quantity), sorted(kinds)))


def _typed_unit(quantity: str, joint_type: str | None) -> str:
    """Display unit of ``quantity`` on a joint of type ``joint_type`` (both when unknown)."""
    kind = POSITION_UNIT.get(joint_type) if joint_type is not None else None
    return _joint_unit(quantity, None if kind is None else [kind])


def _gain_unit(
    leaf: str, parts: list[str], leaf_at: int, spec, joint_units, joint: int | None
) -> str:
    """Unit of the controller gain ``leaf`` ("Kp"/"Kd") at ``parts[:leaf_at]``: that of the
    controller law ``spec`` names there, both laws' when it cannot be told."""
    stiff, ct = GAIN_UNITS[leaf]
    ct = display_unit(ct)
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


#: Units of the ``[model.drives]`` fields (None: dimensionless ratios).
_DRIVE_UNITS = {
    "gear_ratio": None,
    "efficiency": None,
    "back_efficiency": None,
    "rotor_inertia": "kg·m²",
    "torque_constant": "N·m/A",
    "resistance": "Ω",
    "peak_torque": "N·m",
    "continuous_torque": "N·m",
    "stall_torque": "N·m",
    "max_speed": "rad/s",
    "no_load_speed": "rad/s",
}


def parameter_unit(
    dotted: str,
    *,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> str | None:
    """SI unit of the spec field ``dotted``, as figures show it.

    Parameters
    ----------
    dotted : str
        Dotted path of a spec field, e.g. ``"task.feedforward.v_max"``. Entries of a field
        have its unit: ``"task.solve.qT.1"`` (joint 1 of qT), ``"model.viscous.joint1"``,
        ``"model.params.masses.0"``.
    joint_units : sequence of str, optional
        'rad'/'m' per joint of the robot (:func:`ocp.trajectory.joint_units_of`): resolves
        per-joint fields to one unit (that of joint i for an entry i). None: unknown, both
        units ("rad/s or m/s").
    spec : mapping, optional
        A resolved spec dict: tells which controller law a gain (Kp, Kd) belongs to.
    joint_types : mapping of str to str, optional
        Joint name -> "revolute"/"prismatic", locked joints included (they are not in the
        reduced robot's ``joint_units``): the unit of entries named by joint
        (``"model.locked.elbow_joint"``, ``"model.viscous.joint1"``). None: unknown, both
        units ("rad or m").

    Returns
    -------
    str or None
        The unit (e.g. ``"rad/s"``, ``"N·m"``), or None for counts, names, flags and
        objective weights.
    """
    parts = dotted.split(".")
    types = joint_types or {}
    if parts[:2] == ["model", "drives"]:  # motor-side quantities: a motor turns
        return _DRIVE_UNITS.get(parts[2]) if len(parts) > 2 else None
    if parts[:3] == ["task", "solve", "collisions"] and parts[3:4] == ["margin"]:
        return "m"
    if parts[-1] == "dwell" or parts[:3] == ["task", "identify", "window"]:
        return "s"
    if parts[:2] == ["model", "locked"]:  # locked joints: their type is not in the chain
        return _typed_unit("position", types.get(".".join(parts[2:])) if len(parts) > 2 else None)
    if parts[:2] == ["model", "params"]:  # constructor arguments (and their list entries)
        return _spec_unit(parts[2]) if len(parts) > 2 else None
    if parts[0] == "model" and len(parts) > 1 and parts[1] in _JOINT_TABLES:
        t = types.get(".".join(parts[2:])) if len(parts) > 2 else None  # an entry: a joint
        if t is not None:
            return _typed_unit(parts[1], t)
        return _joint_unit(parts[1], joint_units)
    if "objective" in parts:
        return None  # an objective name or weights
    n_idx = 0  # trailing list indices: entries of the leaf
    while n_idx < len(parts) - 1 and parts[-1 - n_idx].isdigit():
        n_idx += 1
    leaf_at = len(parts) - 1 - n_idx
    leaf, idx = parts[leaf_at], [int(i) for i in parts[leaf_at + 1 :]]
    # the joint an entry names: waypoints.<k>.<joint>, otherwise <field>.<joint>
    joint = (idx[1] if len(idx) == 2 else None) if leaf == "waypoints" else (idx or [None])[0]
    if leaf in GAIN_UNITS:
        return _gain_unit(leaf, parts, leaf_at, spec, joint_units, joint)
    if leaf in _PER_JOINT:
        return _joint_unit(leaf, joint_units, joint)
    return _spec_unit(leaf)


def parameter_label(
    dotted: str,
    *,
    joint_units: Sequence[str] | None = None,
    spec: Mapping | None = None,
    joint_types: Mapping[str, str] | None = None,
) -> str:
    """Axis label of a swept spec field: ``"task.solve.T"`` -> ``"task.solve.T [s]"``.

    Parameters
    ----------
    dotted : str
        Dotted path of a spec field.
    joint_units, spec, joint_types
        As for :func:`parameter_unit`.

    Returns
    -------
    str
        ``dotted`` followed by its unit in brackets, or ``dotted`` alone when it has none.
    """
    unit = parameter_unit(dotted, joint_units=joint_units, spec=spec, joint_types=joint_types)
    return f"{dotted} [{unit}]" if unit else dotted


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def format_value(v: Any, unit: str | None = None) -> str:
    """Short text of a spec value.

    Parameters
    ----------
    v : number, str, bool, list, dict or None
        The value.
    unit : str, optional
        Follows a number or a list of numbers (e.g. ``"[0.0, 0.5] rad"``).

    Returns
    -------
    str
        Numbers to 4 significant digits (``-0.0`` as ``0.0``), lists as ``[a, b]``, tables
        as ``{k: v}``, booleans as true/false, None as "(not set)".
    """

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
    """One line naming a sweep case (for the ``subtitle=`` of the per-case plots).

    Parameters
    ----------
    parameters : mapping
        Dotted spec path -> the case's value.
    joint_units, spec, joint_types
        As for :func:`parameter_unit` (``joint_types`` None: fields named by joint get
        both units).

    Returns
    -------
    str
        E.g. ``"task.solve.T = 1.5 s, model.payload_mass = 2.0 kg"``.
    """
    kw = dict(joint_units=joint_units, spec=spec, joint_types=joint_types)
    return ", ".join(
        f"{k} = {format_value(v, parameter_unit(k, **kw))}" for k, v in parameters.items()
    )


_READABLE = {
    "T": "the horizon T",
    "q0": "the start position",
    "qT": "the goal position",
    "qd0": "the start velocity",
    "qdT": "the goal velocity",
    "duration": "the duration",
    "rate": "the rate",
    "v_max": "the velocity limit",
    "a_max": "the acceleration limit",
    "j_max": "the jerk limit",
    "N": "the mesh intervals N",
    "payload_mass": "the payload mass",
    "objective": "the objective",
    "method": "the method",
}


def readable_name(dotted: str) -> str:
    """A swept field in words, for titles: ``"task.solve.T"`` -> ``"the horizon T"``,
    ``"model.params.m2"`` -> ``"model parameter m2"``, ``"task.solve.qT.1"`` -> ``"the goal
    position of joint 2"``, ``"model.locked.elbow_joint"`` -> ``"the locked position of
    elbow_joint"``; else the dotted path itself."""
    parts = dotted.split(".")
    index = None
    if len(parts) > 1 and parts[-1].isdigit():
        index, parts = int(parts[-1]), parts[:-1]
    if parts[:2] == ["model", "params"] and len(parts) == 3:
        text = f"model parameter {parts[2]}"
    elif parts[:2] == ["model", "locked"] and len(parts) == 3:
        text = f"the locked position of {parts[2]}"
    elif parts[0] == "model" and len(parts) == 3 and parts[1] in ("viscous", "coulomb", "armature"):
        text = (
            f"the {parts[1]} friction of {parts[2]}"
            if parts[1] != "armature"
            else (f"the armature of {parts[2]}")
        )
    elif parts[-1] in _READABLE:
        text = _READABLE[parts[-1]]
    else:
        return dotted
    return text + (f" of joint {index + 1}" if index is not None else "")
