"""The one unit table: SI units of joint quantities and of model and spec parameters.

Units are SI and radians everywhere. A joint's quantities take their unit from the joint's
unit of position: ``"rad"`` for a revolute joint, ``"m"`` for a prismatic one. The ASCII
forms (``"N*m"``, ``"rad/s^2"``) go into CSV headers and file metadata;
:func:`display_unit` gives the form figures and terminals show (``"N·m"``, ``"rad/s²"``).

Examples
--------
>>> from models.units import joint_unit, display_unit
>>> joint_unit("tau", "rad"), display_unit(joint_unit("qdd", "m"))
('N*m', 'm/s²')
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "GAIN_UNITS",
    "DESCRIPTION_UNITS",
    "JOINT_UNITS",
    "OBJECTIVE_UNITS",
    "PARAMETER_UNITS",
    "POSITION_UNIT",
    "display_unit",
    "joint_unit",
    "joint_units_of_types",
    "objective_unit",
    "quantity_unit",
]

#: Joint type -> unit of its position.
POSITION_UNIT = {"revolute": "rad", "prismatic": "m"}

#: Unit of position ("rad" or "m") -> quantity -> ASCII unit. The trajectory fields are
#: q, qd, qdd, jerk and tau; the rest are joint parameters and gains.
JOINT_UNITS = {
    "rad": {
        "q": "rad",
        "qd": "rad/s",
        "qdd": "rad/s^2",
        "jerk": "rad/s^3",
        "tau": "N*m",
        "viscous": "N*m*s/rad",
        "coulomb": "N*m",
        "armature": "kg*m^2",
        "stiffness": "N*m/rad",
        "damping_gain": "N*m*s/rad",
        "power": "W",
    },
    "m": {
        "q": "m",
        "qd": "m/s",
        "qdd": "m/s^2",
        "jerk": "m/s^3",
        "tau": "N",
        "viscous": "N*s/m",
        "coulomb": "N",
        "armature": "kg",
        "stiffness": "N/m",
        "damping_gain": "N*s/m",
        "power": "W",
    },
}

#: Limit, boundary and reference names -> the joint quantity whose unit they carry.
QUANTITY_OF = {
    "position": "q",
    "velocity": "qd",
    "acceleration": "qdd",
    "jerk": "jerk",
    "effort": "tau",
    "q_lower": "q",
    "q_upper": "q",
    "q0": "q",
    "qT": "q",
    "waypoints": "q",
    "qd0": "qd",
    "qdT": "qd",
    "v_max": "qd",
    "a_max": "qdd",
    "j_max": "jerk",
    "torque": "tau",
}

#: Controller gains -> (the joint quantity of a PD-type law's gain, the ASCII unit of the
#: computed-torque law's gain, which does not depend on the joint type).
GAIN_UNITS = {"Kp": ("stiffness", "1/s^2"), "Kd": ("damping_gain", "1/s")}

#: Units of model and spec parameters that do not depend on a joint type (by name).
PARAMETER_UNITS = {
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
    "g": "m/s^2",
    "gravity": "m/s^2",
    "damping": "N*m*s/rad",
}

#: Units of the description's fields (links, joints, gravity) and of energies.
DESCRIPTION_UNITS = {
    "mass": "kg",
    "com": "m",
    "origin_xyz": "m",
    "inertia": "kg*m^2",
    "gravity": "m/s^2",
    "energy": "J",
}

#: Objective term (of ``ocp.Problem``) -> unit of position -> ASCII unit of the term with
#: weight 1: ∫ τᵀτ dt, T, ∫ (τᵀq̇)² dt, ∫ Σ|τᵢq̇ᵢ| dt, ∫ q̈ᵀq̈ dt and ∫ |d q̈/dt|² dt.
OBJECTIVE_UNITS = {
    "torque": {"rad": "N^2*m^2*s", "m": "N^2*s"},
    "time": {"rad": "s", "m": "s"},
    "power": {"rad": "W^2*s", "m": "W^2*s"},
    "abs_power": {"rad": "J", "m": "J"},
    "electrical_energy": {"rad": "J", "m": "J"},
    "acceleration": {"rad": "rad^2/s^3", "m": "m^2/s^3"},
    "jerk": {"rad": "rad^2/s^5", "m": "m^2/s^5"},
}

_DISPLAY = (("*", "·"), ("^2", "²"), ("^3", "³"), ("^5", "⁵"))


def display_unit(unit: str) -> str:
    """``unit`` as figures and terminals show it: ``"N*m"`` -> ``"N·m"``, ``"rad/s^2"`` ->
    ``"rad/s²"`` (the ASCII forms stay in CSV headers)."""
    for ascii_, shown in _DISPLAY:
        unit = unit.replace(ascii_, shown)
    return unit


def joint_unit(quantity: str, position_unit: str) -> str:
    """ASCII unit of ``quantity`` (a key of :data:`JOINT_UNITS` or :data:`QUANTITY_OF`) on
    a joint whose position is in ``position_unit`` (``"rad"`` or ``"m"``)."""
    return JOINT_UNITS[position_unit][QUANTITY_OF.get(quantity, quantity)]


def quantity_unit(quantity: str, position_units: Sequence[str]) -> str:
    """ASCII unit of ``quantity`` over several joints: one unit when they agree, else
    ``"<rad unit> or <m unit>"`` (e.g. ``"N*m or N"``)."""
    kinds = sorted(set(position_units), reverse=True)  # "rad" before "m"
    return " or ".join(joint_unit(quantity, k) for k in kinds)


def objective_unit(term: str, position_units: Sequence[str]) -> str | None:
    """ASCII unit of objective ``term`` (a key of :data:`OBJECTIVE_UNITS`) summed over
    joints with these units of position, or None when the sum has no single unit (torque,
    acceleration or jerk over revolute and prismatic joints together)."""
    units = {OBJECTIVE_UNITS[term][k] for k in set(position_units)}
    if term in ("time", "power", "abs_power", "electrical_energy"):  # the same for every joint type
        units = {OBJECTIVE_UNITS[term]["rad"]}
    return units.pop() if len(units) == 1 else None


def joint_units_of_types(types: Sequence[str]) -> list[str]:
    """Units of position (``"rad"``/``"m"``) of joints of the given types."""
    return [POSITION_UNIT[t] for t in types]
