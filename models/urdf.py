"""Robots from URDF: select a serial chain, merge fixed joints, lock joints.

The XML is parsed with :mod:`defusedxml` (no entity declarations, no external entities, so
an XML bomb fails at its first declaration) and handed as an element tree to the maintained
``urdf_parser_py`` reader. :func:`from_urdf` then turns the kinematic tree into a
:class:`~models.Robot`:

* the chain runs from ``base`` (default: the tree root) to ``tip`` (default: the child link of
  the last moving joint when the moving joints form a single path);
* every link attached to a chain link through fixed (or locked) joints is merged into it,
  exactly: masses add, the centre of mass is the mass-weighted mean, and inertias are rotated
  into the chain link frame and moved to the common centre of mass by the parallel-axis
  theorem. This includes everything rigidly attached beyond the tip (a hand, locked fingers);
* fixed joints between two moving joints fold into the next joint's origin; the links before
  the first moving joint are the fixed base (their mass does not matter);
* continuous joints become revolute joints without position limits; ``<limit>`` fills
  :class:`~models.JointLimits` and ``<dynamics damping friction>`` fills ``viscous``/``coulomb``
  (``friction=False`` reads them as zero: the rigid-body model alone);
* the tool frame is the ``tip`` link frame (it may be a fixed child such as ``tool0``);
* with ``transmissions=True``, simple ``<transmission>`` elements (ROS 1 and ros2_control)
  give their joints a :class:`~models.Drive` with the mechanical reduction as gear ratio.
"""

from __future__ import annotations

import os
import stat
import threading
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from models.description import Joint, JointLimits, Link, Robot
from models.drives import Drive
from models.errors import InputError
from models.spatial import axis_angle, homogeneous, matrix_to_rpy, rpy_to_matrix, transform
from models.validation import finite_number

_MOVING = ("revolute", "continuous", "prismatic")
_MAX_BYTES = 64 * 1024 * 1024
#: Most XML elements a URDF may have: real robots have a few thousand; a cap keeps the
#: parse time and memory bounded (a 64 MiB file of small elements is refused quickly).
_MAX_ELEMENTS = 100_000
#: What of a <link> the chain needs; visuals, collisions and materials are dropped before
#: urdf_parser_py reads the tree (they cost time and warnings, and mean nothing here).
_KEPT_IN_LINK = ("inertial",)
#: urdf_parser_py's reporting hook is module state; one reader at a time patches it.
_PARSER_HOOK = threading.Lock()


# ---------------------------------------------------------------------------- parsing
def _read_source(path_or_string: Any) -> tuple[str | bytes, str]:
    """Return (xml text, source label)."""
    if isinstance(path_or_string, bytes):
        return path_or_string, "<string>"
    if isinstance(path_or_string, os.PathLike):
        path_or_string = os.fspath(path_or_string)
    if not isinstance(path_or_string, str):
        raise InputError.wrong_type(
            "from_urdf: path_or_string", path_or_string, "a path or URDF text"
        )
    if path_or_string.lstrip().startswith("<"):
        return path_or_string, "<string>"
    if not path_or_string.strip():
        raise InputError(
            "from_urdf: path_or_string is empty (give a URDF file path or its XML text)",
            field="from_urdf: path_or_string",
            value=path_or_string,
            rule="must not be empty",
        )
    path = Path(path_or_string).expanduser()
    try:
        st = path.stat()
    except FileNotFoundError:
        raise FileNotFoundError(f"from_urdf: URDF file not found: '{path}'") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(
            f"from_urdf: '{path}' is a directory, not a URDF file",
            field="from_urdf: path_or_string",
            value=str(path),
            rule="must be a URDF file",
        )
    if not stat.S_ISREG(st.st_mode):
        raise InputError(
            f"from_urdf: '{path}' is not a regular file (a device, FIFO or socket)",
            field="from_urdf: path_or_string",
            value=str(path),
            rule="must be a regular file",
        )
    with open(path, "rb") as fh:
        data = fh.read(_MAX_BYTES + 1)  # the file may have grown since stat()
    if max(st.st_size, len(data)) > _MAX_BYTES:
        size = max(st.st_size, len(data))
        raise InputError(
            f"from_urdf: '{path}' is {size} bytes, larger than the {_MAX_BYTES} limit",
            field=f"from_urdf: '{path}'",
            value=size,
            rule=f"must be at most {_MAX_BYTES} bytes",
        )
    return data, str(path.resolve())


def _parse_safely(text: str | bytes, source: str):
    """defusedxml element tree of ``text``; a clear ValueError for unsafe or malformed XML."""
    import xml.etree.ElementTree as ET

    import defusedxml
    import defusedxml.ElementTree as DET

    if len(text) > _MAX_BYTES:
        raise InputError(
            f"from_urdf: URDF text is larger than the {_MAX_BYTES} byte limit",
            field="from_urdf: URDF text",
            value=len(text),
            rule=f"must be at most {_MAX_BYTES} bytes",
        )

    class _Counted(ET.TreeBuilder):
        """A tree builder that refuses the element after the first _MAX_ELEMENTS."""

        count = 0

        def start(self, tag, attrs):
            self.count += 1
            if self.count > _MAX_ELEMENTS:
                raise InputError(
                    f"from_urdf: {source}: more than {_MAX_ELEMENTS} XML elements"
                    " (a URDF of a serial robot has a few thousand)",
                    field=f"from_urdf: {source}: elements",
                    value=self.count,
                    rule=f"at most {_MAX_ELEMENTS} elements",
                )
            return super().start(tag, attrs)

    try:
        parser = DET.DefusedXMLParser(
            target=_Counted(), forbid_dtd=False, forbid_entities=True, forbid_external=True
        )
        parser.feed(text)
        root = parser.close()
    except defusedxml.EntitiesForbidden as e:
        raise InputError.at(
            f"from_urdf: {source}",
            f"entity declarations are not allowed in URDF (entity {e.name!r}; this is how XML bombs work)",
            e.name,
            "must not declare entities",
        ) from None
    except (defusedxml.ExternalReferenceForbidden, defusedxml.DTDForbidden) as e:
        raise InputError.at(
            f"from_urdf: {source}",
            f"external references are not allowed in URDF ({e})",
            str(e),
            "must not use external references",
        ) from None
    except ET.ParseError as e:
        raise InputError.at(
            f"from_urdf: {source}", f"malformed XML: {e}", str(e), "must be well-formed XML"
        ) from None
    if root.tag != "robot":
        raise InputError(
            f"from_urdf: {source}: the root element must be <robot>, got <{root.tag}>"
            " (xacro files must be expanded first)",
            field=f"from_urdf: {source}: root element",
            value=root.tag,
            rule="must be <robot>",
        )
    return root


def _kinematic_tree(root):
    """A copy of the <robot> element with only its links (their <inertial>) and joints:
    what urdf_parser_py reads then grows with the chain, not with visuals or materials."""
    import xml.etree.ElementTree as ET

    kept = ET.Element(root.tag, root.attrib)
    for el in root:
        if el.tag == "joint":
            kept.append(el)
        elif el.tag == "link":
            link = ET.SubElement(kept, "link", el.attrib)
            link.extend(child for child in el if child.tag in _KEPT_IN_LINK)
    return kept


def _read_urdf(root, source: str):
    """urdf_parser_py model of the links and joints of an element tree; the parser's
    chatter (unknown tags, materials) is swallowed."""
    import xml.etree.ElementTree as ET

    import urdf_parser_py.xml_reflection as xmlr
    from urdf_parser_py import urdf as U
    from urdf_parser_py.xml_reflection import core

    tree = _kinematic_tree(root)
    notes: list[str] = []
    with _PARSER_HOOK:  # core reports through its own on_error, urdf.py through xmlr's copy
        saved = core.on_error, xmlr.on_error
        core.on_error = xmlr.on_error = notes.append
        try:
            model = U.URDF.from_xml(tree, core.Path("robot", tree=ET.ElementTree(tree)))
        except Exception as e:  # urdf_parser_py raises bare Exception/AssertionError/ParseError
            raise InputError.at(
                f"from_urdf: {source}", f"invalid URDF: {e}", str(e), "must be a valid URDF"
            ) from None
        finally:
            core.on_error, xmlr.on_error = saved
    return model


# ---------------------------------------------------------------------------- geometry
def _origin(obj) -> tuple[np.ndarray, np.ndarray]:
    o = getattr(obj, "origin", None)
    xyz = np.zeros(3) if o is None or o.xyz is None else np.asarray(o.xyz, dtype=float)
    rpy = np.zeros(3) if o is None or o.rpy is None else np.asarray(o.rpy, dtype=float)
    return xyz, rpy


def _finite(what: str, v: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(v)):
        raise InputError.broken(
            f"from_urdf: {what}",
            np.asarray(v).tolist(),
            "must be finite",
            got=np.asarray(v).tolist(),
        )
    return v


def _in_context(prefix: str, e: ValueError, field: str, value: Any) -> InputError:
    """``e`` (from models.Link or JointLimits) as an InputError whose message is ``prefix`` +
    its own; its field, value and rule when it carries them, else ``field`` and ``value``."""
    rule = "must be valid"
    if getattr(e, "field", None) is not None:
        field = e.field if e.field.startswith("from_urdf:") else f"from_urdf: {e.field}"
        value, rule = e.value, e.rule
    return InputError(f"{prefix}{e}", field=field, value=value, rule=rule)


class _Body:
    """Mass properties of one URDF link in its own frame (validated by models.Link)."""

    def __init__(self, link):
        name = link.name
        inertial = link.inertial
        if inertial is None:
            self.mass, self.com, self.inertia = 0.0, np.zeros(3), np.zeros((3, 3))
            return
        if inertial.mass is None:
            raise InputError(
                f"from_urdf: link '{name}': invalid <inertial>: missing <mass>",
                field=f"from_urdf: link '{name}': <inertial>",
                value=None,
                rule="must have <mass>",
            )
        if inertial.inertia is None:
            raise InputError(
                f"from_urdf: link '{name}': invalid <inertial>: missing <inertia>",
                field=f"from_urdf: link '{name}': <inertial>",
                value=None,
                rule="must have <inertia>",
            )
        xyz, rpy = _origin(inertial)
        _finite(f"link '{name}' inertial origin", np.concatenate([xyz, rpy]))
        R = rpy_to_matrix(rpy)
        I = _finite(f"link '{name}': inertia", np.asarray(inertial.inertia.to_matrix(), float))
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow: Link says not finite
            I = R @ I @ R.T
        try:
            checked = Link(name, mass=inertial.mass, com=xyz, inertia=I)
        except ValueError as e:
            raise _in_context(
                "from_urdf: invalid <inertial>: ", e, f"from_urdf: link '{name}': <inertial>", None
            ) from None
        self.mass, self.com, self.inertia = checked.mass, checked.com, np.array(checked.inertia)


def _merge(parts: list[tuple[np.ndarray, _Body]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Combine bodies given as (T_frame_body, body) into one (mass, com, inertia about com)."""
    m = sum(b.mass for _, b in parts)
    coms = [T[:3, :3] @ b.com + T[:3, 3] for T, b in parts]
    c = sum(b.mass * ci for (_, b), ci in zip(parts, coms)) / m if m > 0 else np.zeros(3)
    I = np.zeros((3, 3))
    for (T, b), ci in zip(parts, coms):
        R = T[:3, :3]
        d = ci - c
        I += R @ b.inertia @ R.T + b.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return float(m), c, 0.5 * (I + I.T)


# ---------------------------------------------------------------------------- the chain
def _joint_motion(j, value: float) -> np.ndarray:
    """T_origin · motion(value) of a URDF joint locked at ``value``."""
    xyz, rpy = _origin(j)
    T = transform(xyz, rpy)
    if j.type == "fixed" or value == 0.0:
        return T
    axis = _axis(j)
    if j.type == "prismatic":
        return T @ homogeneous(p=axis * value)
    return T @ homogeneous(R=axis_angle(axis, value))


def _axis(j) -> np.ndarray:
    a = np.array([1.0, 0.0, 0.0] if j.axis is None else j.axis, dtype=float)
    _finite(f"joint '{j.name}' axis", a)
    norm = np.linalg.norm(a)
    if norm < 1e-12:
        raise InputError.broken(
            f"from_urdf: joint '{j.name}': axis", a.tolist(), "must be non-zero", got=a.tolist()
        )
    return a / norm


def _limits(j, raw_joint) -> JointLimits:
    lim = j.limit
    if lim is None:
        return JointLimits()
    lower = upper = None
    if j.type != "continuous":
        attrs = raw_joint.find("limit").attrib if raw_joint is not None else {}
        if "lower" in attrs or "upper" in attrs:
            lower, upper = float(lim.lower or 0.0), float(lim.upper or 0.0)

    def rate(key):
        v = getattr(lim, key)
        if v is None:
            return None
        v = float(v)
        if np.isnan(v):
            raise InputError.broken(
                f"from_urdf: joint '{j.name}': limit {key}", v, "must not be NaN", got=v
            )
        if v < 0:
            raise InputError.broken(
                f"from_urdf: joint '{j.name}': limit {key}", v, "must be >= 0", got=v
            )
        return v if v > 0 else None  # 0 means "not given" in many hand-written URDFs

    velocity, effort = rate("velocity"), rate("effort")
    limits = None
    try:
        limits = JointLimits(lower, upper, velocity, effort)
        return limits.validated(f"joint '{j.name}'")
    except ValueError as e:
        raise _in_context(
            "from_urdf: ", e, f"from_urdf: joint '{j.name}': limits", limits
        ) from None


def _friction(j) -> tuple[float, float]:
    d = j.dynamics
    if d is None:
        return 0.0, 0.0
    vals = []
    for key in ("damping", "friction"):
        v = float(getattr(d, key) or 0.0)
        if not (np.isfinite(v) and v >= 0):
            raise InputError(
                f"from_urdf: joint '{j.name}': dynamics {key} must be >= 0, got {v}",
                field=f"from_urdf: joint '{j.name}': dynamics {key}",
                value=v,
                rule="must be finite and >= 0",
            )
        vals.append(v)
    return vals[0], vals[1]


class _Tree:
    """The kinematic tree of a URDF model: links, joints, who is whose parent and child, and
    the joints locked at a value (they then count as fixed)."""

    def __init__(self, model, source: str):
        self.links = {lk.name: lk for lk in model.links}
        self.joints: dict[str, Any] = {}
        for j in model.joints:
            if j.name in self.joints:
                raise InputError(
                    f"from_urdf: {source}: duplicate joint name '{j.name}'",
                    field=f"from_urdf: {source}: joint name",
                    value=j.name,
                    rule="must be unique",
                )
            for role, lk in (("parent", j.parent), ("child", j.child)):
                if lk not in self.links:
                    raise InputError(
                        f"from_urdf: joint '{j.name}': {role} link '{lk}' is not defined",
                        field=f"from_urdf: joint '{j.name}': {role} link",
                        value=lk,
                        rule="must be a defined link",
                    )
            self.joints[j.name] = j
        self.parent_joint: dict[str, Any] = {}
        self.children: dict[str, list] = {name: [] for name in self.links}
        for j in self.joints.values():
            if j.child in self.parent_joint:
                raise InputError(
                    f"from_urdf: link '{j.child}' has two parent joints "
                    f"('{self.parent_joint[j.child].name}' and '{j.name}')",
                    field=f"from_urdf: link '{j.child}': parent joints",
                    value=j.name,
                    rule="at most one parent joint",
                )
            self.parent_joint[j.child] = j
            self.children[j.parent].append(j)
        self.lock_T: dict[str, np.ndarray] = {}

    def is_fixed(self, j) -> bool:
        return j.type == "fixed" or j.name in self.lock_T

    def T_fixed(self, j) -> np.ndarray:
        return self.lock_T[j.name] if j.name in self.lock_T else _joint_motion(j, 0.0)

    def subtree(self, link: str) -> list[str]:
        out, stack = [], [link]
        while stack:
            lk = stack.pop()
            out.append(lk)
            stack.extend(j.child for j in self.children[lk])
        return out

    def path(self, base: str, tip: str) -> list:
        """Joints from ``base`` down to ``tip`` (base first)."""
        out, link = [], tip
        while link != base:
            if link not in self.parent_joint:
                raise InputError(
                    f"from_urdf: tip link '{tip}' is not below base link '{base}'",
                    field="from_urdf: tip",
                    value=tip,
                    rule=f"must be a link below base link '{base}'",
                )
            j = self.parent_joint[link]
            out.append(j)
            link = j.parent
        return out[::-1]

    def rigid_group(self, link: str, on_chain: set[str]) -> list[tuple[str, np.ndarray]]:
        """Links rigidly attached to ``link`` (itself included) with their transforms."""
        out, stack, off = [], [(link, np.eye(4))], []
        while stack:
            lk, T = stack.pop()
            out.append((lk, T))
            for j in self.children[lk]:
                if self.is_fixed(j):
                    stack.append((j.child, T @ self.T_fixed(j)))
                elif j.name not in on_chain:
                    off.append((j.name, lk))
        if off:  # all of them in one message, not one lock per try
            off.sort()
            (first, at), rest = off[0], off[1:]
            also = "".join(f", and so does '{n}' (at link '{lk}')" for n, lk in rest)
            names = [n for n, _ in off]
            lock = ", ".join(f"'{n}': value" for n in names)
            raise InputError(
                f"from_urdf: moving joint '{first}' branches off the chain at link '{at}'"
                f"{also}; lock {'it' if not rest else 'them'} with locked={{{lock}}} (a joint "
                "that mimics a locked one locks with it) or choose another tip",
                field=f"from_urdf: joint '{first}'",
                value=names if rest else first,
                rule="a moving joint must be on the chain or locked",
            )
        return out


def _locked_motions(tree: _Tree, locked, raw_joints: dict) -> dict[str, np.ndarray]:
    """T_origin · motion(value) of every locked joint, after checking name, type and value."""
    if locked is not None and not isinstance(locked, Mapping):
        raise InputError.broken(
            "from_urdf: locked",
            locked,
            "must be a dict {joint name: value}",
            got=type(locked).__name__,
        )
    lock_T: dict[str, np.ndarray] = {}
    values: dict[str, float] = {}
    movable = sorted(n for n, j in tree.joints.items() if j.type in _MOVING)
    for name, value in dict(locked or {}).items():
        if name not in tree.joints:
            raise InputError.no_such(
                "from_urdf",
                "locked joint",
                name,
                movable,
                field="from_urdf: locked",
                listed="movable joints",
                rule="must name a movable joint",
            )
        j = tree.joints[name]
        if j.type not in _MOVING:
            raise InputError(
                f"from_urdf: locked joint '{name}' is of type '{j.type}'; only revolute, "
                "continuous and prismatic joints can be locked",
                field=f"from_urdf: locked joint '{name}'",
                value=j.type,
                rule="must be revolute, continuous or prismatic",
            )
        value = finite_number(f"from_urdf: locked['{name}']", value)
        lim = _limits(j, raw_joints.get(name))
        lo = -np.inf if lim.lower is None else lim.lower
        up = np.inf if lim.upper is None else lim.upper
        if not lo - 1e-9 <= value <= up + 1e-9:
            raise InputError(
                f"from_urdf: locked['{name}'] = {value:.6g} is outside the joint limits [{lo:.6g}, {up:.6g}]",
                field=f"from_urdf: locked['{name}']",
                value=value,
                rule=f"must lie within the joint limits [{lo:.6g}, {up:.6g}]",
            )
        lock_T[name] = _joint_motion(j, value)
        values[name] = value
    # A joint that mimics a locked joint (a gripper's second finger) locks with it, at
    # multiplier·value + offset, unless it is locked itself; mimics of mimics follow.
    changed = True
    while changed:
        changed = False
        for name in movable:
            j = tree.joints[name]
            if name in lock_T or j.mimic is None or j.mimic.joint not in values:
                continue
            mult = 1.0 if j.mimic.multiplier is None else float(j.mimic.multiplier)
            offset = 0.0 if j.mimic.offset is None else float(j.mimic.offset)
            values[name] = mult * values[j.mimic.joint] + offset
            lock_T[name] = _joint_motion(j, values[name])
            changed = True
    return lock_T


def _existing_link(tree: _Tree, role: str, name: str) -> str:
    """``name``, checked to be a link of the tree (``role`` is "base" or "tip")."""
    if name not in tree.links:
        raise InputError.no_such(
            "from_urdf",
            f"{role} link",
            name,
            sorted(tree.links),
            field=f"from_urdf: {role}",
            listed="links",
            rule="must be an existing link",
        )
    return name


def _base_link(tree: _Tree, base: str | None, source: str) -> str:
    """``base``, checked, or the single root link of the tree."""
    roots = [name for name in tree.links if name not in tree.parent_joint]
    if base is None:
        if len(roots) != 1:
            raise InputError(
                f"from_urdf: {source}: the URDF must have one root link, found {roots}",
                field=f"from_urdf: {source}: root link",
                value=roots,
                rule="must be exactly one",
            )
        return roots[0]
    return _existing_link(tree, "base", base)


def _tip_link(tree: _Tree, base: str, tip: str | None, source: str) -> str:
    """``tip``, checked, or the child link of the last moving joint when the moving joints
    below ``base`` form one path."""
    if tip is not None:
        return _existing_link(tree, "tip", tip)
    below = tree.subtree(base)
    pj = tree.parent_joint
    moving = [pj[lk] for lk in below if lk != base and not tree.is_fixed(pj[lk])]
    if not moving:
        raise InputError(
            f"from_urdf: {source}: no moving joint below link '{base}'",
            field=f"from_urdf: {source}: base",
            value=base,
            rule="must have a moving joint below it",
        )
    # The moving joints form one path iff one of them has all of them above it (itself
    # included): count them on the way down, once per link.
    above = {base: 0}
    for lk in below:  # parents come before children in subtree order
        if lk != base:
            above[lk] = above[pj[lk].parent] + (not tree.is_fixed(pj[lk]))
    for j in moving:
        if above[j.child] == len(moving):
            return j.child
    leaves = sorted(lk for lk in below if not tree.children[lk])
    raise InputError(
        f"from_urdf: {source}: the kinematic tree below '{base}' branches into several "
        f"chains; pass tip= one of the leaf links {leaves} (and lock joints off the chain)",
        field="from_urdf: tip",
        value=None,
        rule="must be given when the tree below base branches",
    )


def _moving_joints_of_chain(tree: _Tree, path: list, base: str, tip: str) -> list:
    """The joints of ``path`` that move, each checked to be supported in a chain."""
    chain = [j for j in path if not tree.is_fixed(j)]
    if not chain:
        raise InputError(
            f"from_urdf: no moving joint between base '{base}' and tip '{tip}'",
            field="from_urdf: base, tip",
            value=(base, tip),
            rule="must have a moving joint between them",
        )
    for j in chain:
        if j.type in ("floating", "planar"):
            raise InputError(
                f"from_urdf: joint '{j.name}' is {j.type}; only revolute, continuous, prismatic "
                "and fixed joints are supported in the chain (choose base= below it)",
                field=f"from_urdf: joint '{j.name}': type",
                value=j.type,
                rule="must be revolute, continuous, prismatic or fixed",
            )
        if j.type not in _MOVING:
            raise InputError(
                f"from_urdf: joint '{j.name}' has unsupported type '{j.type}'",
                field=f"from_urdf: joint '{j.name}': type",
                value=j.type,
                rule="must be revolute, continuous, prismatic or fixed",
            )
        if j.mimic is not None:
            raise InputError(
                f"from_urdf: joint '{j.name}' mimics joint '{j.mimic.joint}'; mimic joints are "
                "not supported in the chain (lock it with locked=)",
                field=f"from_urdf: joint '{j.name}': mimic",
                value=j.mimic.joint,
                rule="must not mimic another joint",
            )
    return chain


def _chain_joint(j, raw_joint, prefix: np.ndarray | None, friction: bool) -> Joint:
    """The models.Joint of URDF joint ``j``; ``prefix`` (fixed joints folded in since the
    previous chain link frame) is prepended to its origin; ``friction=False`` leaves out its
    ``<dynamics>`` (still checked)."""
    xyz, rpy = _origin(j)
    _finite(f"joint '{j.name}' origin", np.concatenate([xyz, rpy]))
    if prefix is not None:
        T = prefix @ transform(xyz, rpy)
        xyz, rpy = T[:3, 3].copy(), matrix_to_rpy(T[:3, :3])
    viscous, coulomb = _friction(j)
    if not friction:
        viscous, coulomb = 0.0, 0.0
    return Joint(
        j.name,
        type="prismatic" if j.type == "prismatic" else "revolute",
        axis=_axis(j),
        origin_xyz=xyz,
        origin_rpy=rpy,
        limits=_limits(j, raw_joint),
        viscous=viscous,
        coulomb=coulomb,
    )


def _reduction_text(el) -> tuple[str, str] | None:
    """(tag, text) of the first mechanical reduction inside ``el`` (ROS 1:
    ``mechanicalReduction``, in the actuator or, in old files, the transmission itself;
    ros2_control: ``mechanical_reduction`` in the joint or actuator), or None."""
    for tag in ("mechanicalReduction", "mechanical_reduction"):
        found = el.find(tag)
        if found is None:
            for child in el:
                if child.tag in ("actuator", "joint") and child.find(tag) is not None:
                    found = child.find(tag)
                    break
        if found is not None:
            return tag, (found.text or "").strip()
    return None


def _transmissions(root, source: str) -> dict[str, float]:
    """Joint name -> |mechanical reduction| of the simple (one joint, one actuator)
    ``<transmission>`` elements of a URDF, top-level (ROS 1) or inside ``<ros2_control>``.

    Transmissions of several joints or actuators (differentials) are not read. A joint in
    two transmissions, or a reduction that is not a finite non-zero number, is an error.
    """
    out: dict[str, float] = {}
    for tr in root.iter("transmission"):
        name = tr.get("name", "?")
        joints = [j.get("name") for j in tr.findall("joint")]
        if len(joints) != 1 or len(tr.findall("actuator")) > 1:
            continue
        found = _reduction_text(tr)
        if found is None:
            continue
        tag, text = found
        where = f"from_urdf: {source}: transmission '{name}': {tag}"
        try:
            r = float(text)
        except ValueError:
            raise InputError.broken(where, text, "must be a number") from None
        if not np.isfinite(r) or r == 0.0:
            raise InputError.broken(where, r, "must be finite and non-zero")
        if joints[0] in out:
            raise InputError(
                f"from_urdf: {source}: joint '{joints[0]}' is in two transmissions",
                field=f"from_urdf: {source}: transmission '{name}'",
                value=joints[0],
                rule="one transmission per joint",
            )
        out[joints[0]] = abs(r)
    return out


def _lumped_link(tree: _Tree, link: str, on_chain: set[str]) -> Link:
    """The chain link ``link`` with everything rigidly attached to it merged in."""
    group = tree.rigid_group(link, on_chain)
    mass, com, inertia = _merge([(T, _Body(tree.links[lk])) for lk, T in group])
    try:
        return Link(link, mass=mass, com=com, inertia=inertia)
    except ValueError as e:
        raise _in_context(
            f"from_urdf: merged link '{link}': ", e, f"from_urdf: merged link '{link}'", None
        ) from None


def from_urdf(
    path_or_string: str | os.PathLike,
    *,
    base: str | None = None,
    tip: str | None = None,
    locked: Mapping[str, float] | None = None,
    friction: bool = True,
    transmissions: bool = False,
) -> Robot:
    """Load the serial chain ``base`` → ``tip`` of a URDF (file path or XML text) as a Robot.

    Parameters
    ----------
    path_or_string : str, bytes or os.PathLike
        A URDF file path, or the URDF XML text itself (text starting with ``<``).
    base, tip : str, optional
        Link names; default the tree root and the child link of the last moving joint when
        the moving joints form a single path.
    locked : mapping, optional
        Joint name -> value [rad or m] at which it is frozen (it then acts as a fixed
        joint), e.g. ``{"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}``.
    friction : bool, default True
        Whether a joint's ``<dynamics damping="b" friction="f_c"/>`` becomes its friction
        torque b·q̇ + f_c·tanh(q̇/ε) (``Joint.viscous``/``coulomb``; ε is ``derive``'s
        ``coulomb_smoothing``). ``False`` gives the frictionless rigid-body model (every
        ``viscous`` and ``coulomb`` zero, everything else unchanged), e.g. to compare with a
        rigid-body library such as Pinocchio.
    transmissions : bool, default False
        Whether the URDF's simple ``<transmission>`` elements give the chain joints a
        :class:`models.Drive` with ``gear_ratio`` = |mechanical reduction| (ROS 1
        ``<actuator><mechanicalReduction>`` and ros2_control ``<ros2_control><transmission>
        <joint><mechanical_reduction>``; the other drive fields at their defaults, to be
        completed with ``robot.replace_joint(name, drive=...)``). Off by default: many
        published URDFs carry placeholder reductions of 1 (the UR5's), which are not drive
        data, and reading them would change those robots' identity (digest).

    Returns
    -------
    Robot
        One joint per moving chain joint, links with everything rigidly attached merged in;
        the tool frame is the ``tip`` link frame.

    Raises
    ------
    ValueError
        (:class:`models.InputError`) naming the offending link or joint;
        FileNotFoundError for a missing file.

    Examples
    --------
    >>> fingers = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    >>> robot = models.from_urdf("panda.urdf", locked=fingers)
    >>> robot.n_dof, robot.joint_names[0]
    (7, 'panda_joint1')
    """
    if not isinstance(friction, (bool, np.bool_)):
        raise InputError.wrong_type("from_urdf: friction", friction, "True or False")
    if not isinstance(transmissions, (bool, np.bool_)):
        raise InputError.wrong_type("from_urdf: transmissions", transmissions, "True or False")
    text, source = _read_source(path_or_string)
    root_el = _parse_safely(text, source)
    model = _read_urdf(root_el, source)
    raw_joints = {el.get("name"): el for el in root_el.findall("joint")}
    tree = _Tree(model, source)
    tree.lock_T = _locked_motions(tree, locked, raw_joints)
    base = _base_link(tree, base, source)
    tip = _tip_link(tree, base, tip, source)
    path = tree.path(base, tip)
    on_chain = {j.name for j in _moving_joints_of_chain(tree, path, base, tip)}

    rjoints, rlinks = [], []
    prefix = None  # fixed joints from the previous chain link frame to the current joint
    for j in path:
        if tree.is_fixed(j):
            prefix = (np.eye(4) if prefix is None else prefix) @ tree.T_fixed(j)
            continue
        rjoints.append(_chain_joint(j, raw_joints.get(j.name), prefix, bool(friction)))
        rlinks.append(_lumped_link(tree, j.child, on_chain))
        prefix = None
    tool = np.eye(4) if prefix is None else prefix  # fixed joints from the last moving link
    if transmissions:
        ratios = _transmissions(root_el, source)
        rjoints = [
            replace(j, drive=Drive(gear_ratio=ratios[j.name], joint=j.name))
            if j.name in ratios
            else j
            for j in rjoints
        ]
    return Robot(
        model.name or "urdf_robot",
        joints=tuple(rjoints),
        links=tuple(rlinks),
        tool_xyz=tool[:3, 3].copy(),
        tool_rpy=matrix_to_rpy(tool[:3, :3]),
        source=source,
    )


__all__ = ["from_urdf"]
