"""Which physical parameters of a robot the closed-form equations keep as symbols.

A ``symbols`` mapping (see :mod:`models.closed_form`) names each symbol and the description
field(s) it stands for: ``"<link>.mass"``, ``"<link>.com[i]"``, ``"<link>.inertia[i,j]"``,
``"<joint>.origin_xyz[i]"``, ``"gravity"`` (its magnitude) or ``"gravity[i]"``, optionally
as ``(field, factor)`` pairs or lists of fields tied to one symbol.

* :func:`default_symbols` proposes the mapping (m1, L1, ..., g for the lecture arm);
* :func:`normalise_symbols` checks a mapping against the robot;
* :func:`symbolic_chain` builds the Robot-like description whose chosen fields are CasADi
  SX symbols, which :func:`models.lagrange.energies` accepts like a :class:`models.Robot`;
* :func:`joint_symbols` gives the SymPy joint variables θk / dk and their derivatives.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as cs
import numpy as np
import sympy as sp

from models.description import Robot
from models.errors import InputError
from models.units import DESCRIPTION_UNITS, display_unit
from models.validation import as_float


# ---------------------------------------------------------------------- symbol mapping
@dataclass(frozen=True)
class _Ref:
    kind: str  # "link", "joint" or "gravity"
    index: int | None  # link/joint index
    field: str  # mass, com, inertia, origin_xyz, gravity
    entry: tuple[int, ...]  # () for scalars / gravity magnitude

    def key(self):
        if self.field == "inertia":
            return (self.kind, self.index, self.field, tuple(sorted(self.entry)))
        return (self.kind, self.index, self.field, self.entry)


_REF = re.compile(
    r"^(?:(?P<grav>gravity)|(?P<name>[^.\[\]]+)\.(?P<field>mass|com|inertia|origin_xyz))"
    r"(?P<idx>(?:\[\s*\d\s*\])*|\[\s*\d\s*,\s*\d\s*\])$"
)


def _parse_ref(robot: Robot, sym: str, text) -> _Ref:
    where = f"equations: symbols['{sym}']"
    if not isinstance(text, str):
        raise InputError.at(
            where,
            f"a field must be a string like 'link1.mass', got {text!r}",
            text,
            "must be a string like 'link1.mass'",
        )
    m = _REF.match(text.strip())
    if m is None:
        raise InputError(
            f"{where}: cannot read field {text!r} (expected '<link>.mass', '<link>.com[i]', "
            "'<link>.inertia[i,j]', '<joint>.origin_xyz[i]', 'gravity' or 'gravity[i]')",
            field=where,
            value=text,
            rule="must be '<link>.mass', '<link>.com[i]', '<link>.inertia[i,j]', '<joint>.origin_xyz[i]', 'gravity' or 'gravity[i]'",
        )
    idx = tuple(int(v) for v in re.findall(r"\d", m.group("idx")))
    if any(i > 2 for i in idx):
        raise InputError.at(
            where,
            f"index out of range in {text!r} (indices are 0, 1, 2)",
            text,
            "indices must be 0, 1 or 2",
        )
    if m.group("grav"):
        if len(idx) > 1:
            raise InputError.at(
                where,
                f"'gravity' takes at most one index, got {text!r}",
                text,
                "'gravity' takes at most one index",
            )
        if not idx and not np.any(robot.gravity):
            raise InputError(
                f"{where}: gravity is zero, so its magnitude cannot be a symbol"
                " (use 'gravity[i]' for a component)",
                field=where,
                value=text,
                rule="gravity must be nonzero for its magnitude to be a symbol",
            )
        return _Ref("gravity", None, "gravity", idx)
    name, fld = m.group("name"), m.group("field")
    need = {"mass": 0, "com": 1, "origin_xyz": 1, "inertia": 2}[fld]
    if len(idx) != need:
        raise InputError.at(
            where,
            f"field {fld} needs {need} index(es), got {text!r}",
            text,
            f"field {fld} needs {need} index(es)",
        )
    if fld == "origin_xyz":
        return _Ref("joint", _index(where, text, "joint", name, robot.joint_names), fld, idx)
    links = [lk.name for lk in robot.links]
    return _Ref("link", _index(where, text, "link", name, links), fld, idx)


def _index(where: str, text: str, kind: str, name: str, names: list[str]) -> int:
    """The index of the joint or link (``kind``) ``name`` in ``names``, named in ``text``."""
    if name not in names:
        raise InputError.at(
            where,
            f"unknown {kind} '{name}' in {text!r} ({kind}s: {names})",
            name,
            f"must name a {kind} in {names}",
        )
    return names.index(name)


def _field_value(robot: Robot, ref: _Ref) -> float:
    if ref.kind == "gravity":
        return (
            float(np.linalg.norm(robot.gravity)) if not ref.entry else robot.gravity[ref.entry[0]]
        )
    if ref.kind == "joint":
        return float(robot.joints[ref.index].origin_xyz[ref.entry[0]])
    link = robot.links[ref.index]
    if ref.field == "mass":
        return float(link.mass)
    return float(getattr(link, ref.field)[ref.entry])


def default_symbols(robot: Robot) -> dict[str, list[tuple[str, float]]]:
    """The default symbolic parameters of ``robot``.

    * ``m{k}``: the mass of link k (if nonzero);
    * ``L{k}``: the length of link k, when the offset to the next joint (or to the tool,
      for the last link) lies along one axis; the joint origin and any centre-of-mass
      component at ±L or ±L/2 along that axis are tied to it;
    * ``Ixx{k}``, ``Iyy{k}``, ``Izz{k}``, ``Ixy{k}``, ...: nonzero inertia entries;
    * ``g``: the magnitude of gravity (if nonzero).

    For ``planar_2r`` that is m1, m2, L1, L2 and g, the lecture's symbols.
    """
    if not isinstance(robot, Robot):
        raise InputError.broken(
            "default_symbols: robot", robot, "must be a models.Robot", got=type(robot).__name__
        )
    spec: dict[str, list[tuple[str, float]]] = {}
    n = robot.n_dof
    for k, link in enumerate(robot.links, 1):
        if link.mass > 0:
            spec[f"m{k}"] = [(f"{link.name}.mass", 1.0)]
    for k, link in enumerate(robot.links, 1):
        offset = robot.joints[k].origin_xyz if k < n else robot.tool_xyz
        nz = np.flatnonzero(offset)
        if len(nz) != 1:
            continue
        a = int(nz[0])
        length = abs(float(offset[a]))
        refs = []
        if k < n:
            refs.append((f"{robot.joints[k].name}.origin_xyz[{a}]", float(np.sign(offset[a]))))
        c = float(link.com[a])
        for ratio in (1.0, -1.0, 0.5, -0.5):
            if c != 0.0 and abs(c - ratio * length) <= 1e-12 * length:
                refs.append((f"{link.name}.com[{a}]", ratio))
                break
        if refs:
            spec[f"L{k}"] = refs
    axes = "xyz"
    for k, link in enumerate(robot.links, 1):
        for i in range(3):
            for j in range(i, 3):
                if link.inertia[i, j] != 0.0:
                    spec[f"I{axes[i]}{axes[j]}{k}"] = [(f"{link.name}.inertia[{i},{j}]", 1.0)]
    if np.any(robot.gravity):
        spec["g"] = [("gravity", 1.0)]
    return spec


def normalise_symbols(
    robot: Robot, symbols: Mapping | None
) -> list[tuple[str, list[tuple[_Ref, float]]]]:
    """Check a ``symbols`` mapping (default :func:`default_symbols`) against ``robot``.

    Returns
    -------
    list of (name, [(field reference, factor), ...])
        In the mapping's order; each field is given to at most one symbol.

    Raises
    ------
    InputError
        For a bad name, field, index or factor, or a field given to two symbols.
    """
    if symbols is None:
        symbols = default_symbols(robot)
    if not isinstance(symbols, Mapping):
        raise InputError.broken("equations: symbols", symbols, "must be a dict name -> field(s)")
    out = []
    reserved = {str(s) for syms in joint_symbols(robot) for s in syms}
    for name, spec in symbols.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise InputError(
                f"equations: symbol name {name!r} must be a Python identifier",
                field="equations: symbol name",
                value=name,
                rule="must be a Python identifier",
            )
        if name in reserved:
            raise InputError(
                f"equations: symbol name {name!r} is taken by a joint variable",
                field="equations: symbol name",
                value=name,
                rule="must not be a joint variable",
            )
        items = spec if isinstance(spec, list) else [spec]
        if not items:
            raise InputError(
                f"equations: symbols['{name}'] lists no field",
                field=f"equations: symbols['{name}']",
                value=spec,
                rule="must list at least one field",
            )
        refs = []
        for it in items:
            if isinstance(it, tuple):
                if len(it) != 2:
                    raise InputError.at(
                        f"equations: symbols['{name}']",
                        f"expected (field, factor), got {it!r}",
                        it,
                        "must be (field, factor)",
                    )
                text, factor = it
                factor = as_float(f"equations: symbols['{name}']: factor", factor)
                if not (math.isfinite(factor) and factor != 0):
                    raise InputError.broken(
                        f"equations: symbols['{name}']: factor",
                        factor,
                        "must be finite and nonzero",
                        got=factor,
                    )
            else:
                text, factor = it, 1.0
            refs.append((_parse_ref(robot, name, text), factor))
        out.append((name, refs))
    seen: dict = {}
    for name, refs in out:
        for ref, _ in refs:
            check = mark = [ref.key()]
            if ref.kind == "gravity":  # the magnitude overlaps every component
                every = [("gravity", None, "gravity", e) for e in ((), (0,), (1,), (2,))]
                check, mark = (every, every) if not ref.entry else ([ref.key(), every[0]], mark)
            for key in check:
                if key in seen and seen[key] != name:
                    raise InputError(
                        f"equations: field {ref.field}{list(ref.entry) or ''} is given to "
                        f"both '{seen[key]}' and '{name}'",
                        field=f"equations: field {ref.field}{list(ref.entry) or ''}",
                        value=name,
                        rule="must be given to one symbol only",
                    )
            for key in mark:
                seen[key] = name
    return out


# ---------------------------------------------------------------------- symbolic chain
@dataclass
class _SymJoint:
    name: str
    type: str
    axis: np.ndarray
    origin_xyz: np.ndarray
    origin_rpy: np.ndarray
    armature: float  # the joint's total armature (its own plus the drive's r²·J_m)

    @property
    def total_armature(self) -> float:
        return self.armature


@dataclass
class _SymLink:
    name: str
    mass: object
    com: np.ndarray
    inertia: np.ndarray


@dataclass
class _SymChain:
    """A Robot-like description whose chosen physical fields are SX symbols."""

    joints: list
    links: list
    gravity: np.ndarray
    tool_xyz: np.ndarray


def symbolic_chain(
    robot: Robot, mapping: list, p: cs.SX
) -> tuple[_SymChain, dict[str, float], dict[str, str]]:
    """A copy of ``robot`` whose mapped fields are ``p[i]`` (times the factor).

    Parameters
    ----------
    robot : Robot
    mapping : list
        As returned by :func:`normalise_symbols` (symbol i is ``p[i]``).
    p : casadi.SX, (len(mapping),)

    Returns
    -------
    (chain, values, units)
        The Robot-like chain for :func:`models.lagrange.energies`; each symbol's value in
        ``robot`` (SI) and its unit (``"kg"``, ``"m"``, ``"kg·m²"``, ``"m/s²"``).

    Raises
    ------
    InputError
        When fields tied to one symbol have different values in ``robot``.
    """
    joints = [
        _SymJoint(
            j.name,
            j.type,
            j.axis,
            np.array(j.origin_xyz, dtype=object),
            j.origin_rpy,
            j.total_armature,
        )
        for j in robot.joints
    ]
    links = [
        _SymLink(
            lk.name,
            float(lk.mass),
            np.array(lk.com, dtype=object),
            np.array(lk.inertia, dtype=object),
        )
        for lk in robot.links
    ]
    gravity = np.array(robot.gravity, dtype=object)
    values, units = {}, {}
    for i, (name, refs) in enumerate(mapping):
        sym = p[i]
        vals = [_field_value(robot, ref) / factor for ref, factor in refs]
        v = vals[0]
        for (ref, _), w in zip(refs, vals):
            if abs(w - v) > 1e-9 * max(1.0, abs(v)):
                raise InputError(
                    f"equations: symbols['{name}'] ties fields whose values disagree "
                    f"({v:.12g} from the first, {w:.12g} from {ref.field}{list(ref.entry) or ''})",
                    field=f"equations: symbols['{name}']",
                    value=w,
                    rule="tied fields must have equal values",
                )
        values[name] = v
        units[name] = display_unit(DESCRIPTION_UNITS[refs[0][0].field])
        for ref, factor in refs:
            expr = sym if factor == 1.0 else factor * sym
            if ref.kind == "gravity":
                if ref.entry:
                    gravity[ref.entry[0]] = expr
                else:
                    unit = np.asarray(robot.gravity) / np.linalg.norm(robot.gravity)
                    for c in range(3):
                        if unit[c] != 0.0:
                            gravity[c] = expr if unit[c] == 1.0 else unit[c] * expr
            elif ref.kind == "joint":
                joints[ref.index].origin_xyz[ref.entry[0]] = expr
            elif ref.field == "mass":
                links[ref.index].mass = expr
            elif ref.field == "com":
                links[ref.index].com[ref.entry[0]] = expr
            else:
                i0, j0 = ref.entry
                links[ref.index].inertia[i0, j0] = expr
                links[ref.index].inertia[j0, i0] = expr
    # untouched fields back to plain float arrays (the derivation's fast paths)
    for j in joints:
        if not any(isinstance(v, cs.SX) for v in j.origin_xyz):
            j.origin_xyz = np.asarray(j.origin_xyz, dtype=float)
    for lk in links:
        for attr in ("com", "inertia"):
            a = getattr(lk, attr)
            if not any(isinstance(v, cs.SX) for v in a.flat):
                setattr(lk, attr, np.asarray(a, dtype=float))
    if not any(isinstance(v, cs.SX) for v in gravity):
        gravity = np.asarray(gravity, dtype=float)
    chain = _SymChain(joints, links, gravity, np.asarray(robot.tool_xyz))
    return chain, values, units


def joint_symbols(robot: Robot) -> tuple[tuple, tuple, tuple]:
    """SymPy joint variables (q, q̇, q̈), each an (n,) tuple: θk, θ̇k, θ̈k for revolute and
    dk, ḋk, d̈k for prismatic joints (k from 1)."""
    q, qd, qdd = [], [], []
    for j, joint in enumerate(robot.joints, 1):
        b = "d" if joint.type == "prismatic" else "θ"
        q.append(sp.Symbol(f"{b}{j}", real=True))
        qd.append(sp.Symbol(f"{b}\u0307{j}", real=True))
        qdd.append(sp.Symbol(f"{b}\u0308{j}", real=True))
    return tuple(q), tuple(qd), tuple(qdd)


__all__ = ["default_symbols", "joint_symbols", "normalise_symbols", "symbolic_chain"]
