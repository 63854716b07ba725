"""Collision geometry of a robot's links: spheres and capsules in the link frames.

    geometry = models.collision_geometry(robot, "panda.urdf")  # URDF <collision> primitives
    geometry = models.collision_geometry(robot, geometry={"wrist_1_link": [([0, 0, 0], 0.06)]})

What a URDF ``<collision>`` becomes (its ``<origin>`` applied, fixed children merged into
their chain link as :func:`models.from_urdf` merges their inertia):

* ``<sphere radius="r"/>``: a :class:`LinkSphere` (exact);
* ``<cylinder radius="r" length="l"/>``: a :class:`LinkCapsule` along the cylinder's z axis
  from −l/2 to l/2 with radius r (it holds the cylinder; the caps overshoot by up to r);
* ``<box size="x y z"/>``: its bounding capsule, along the box's longest axis from −h to h
  (h that half-extent) with radius the half-diagonal of the other two faces (it holds the
  box; the corners of the cross-section touch it);
* ``<mesh/>`` is not read (no file access, no mesh processing): such links need geometry of
  your own, and :attr:`CollisionGeometry.without` lists every link that has none.

The links before the first moving joint (the fixed base) and links that are not on the
chain are left out. Geometry of your own, ``geometry={link: [(center, radius), ...]}``
(spheres; ``(a, b, radius)`` for a capsule), points [m] in the link's frame, replaces what
the URDF gives for those links. Distances between these bodies and obstacles are made in
:mod:`ocp.collocation.collisions`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from models.description import Robot
from models.errors import InputError
from models.spatial import transform
from models.validation import finite_vector, positive

#: The URDF <geometry> kinds that become bodies; a <mesh> does not.
PRIMITIVES = ("sphere", "cylinder", "box")


@dataclass(frozen=True)
class LinkSphere:
    """A sphere fixed to a link.

    Attributes
    ----------
    link : str
        The link (one of ``robot.links``), whose frame holds ``center``.
    center : ndarray, shape (3,)
        Centre in the link frame [m].
    radius : float
        Radius [m], > 0.
    """

    link: str
    center: np.ndarray
    radius: float


@dataclass(frozen=True)
class LinkCapsule:
    """A capsule (the points within ``radius`` of the segment a–b) fixed to a link.

    Attributes
    ----------
    link : str
        The link whose frame holds ``a`` and ``b``.
    a, b : ndarray, shape (3,)
        Ends of the axis segment in the link frame [m].
    radius : float
        Radius [m], > 0.
    """

    link: str
    a: np.ndarray
    b: np.ndarray
    radius: float


@dataclass(frozen=True)
class CollisionGeometry:
    """The bodies of a robot's links, in chain order.

    Attributes
    ----------
    bodies : tuple of LinkSphere or LinkCapsule
        Every body, links base to tip, in the order given.
    without : tuple of str
        Links with no body (a mesh only, or no <collision>): they are not checked.
    notes : tuple of str
        What was approximated or left out (meshes, boxes as capsules, base geometry).
    """

    bodies: tuple = ()
    without: tuple = ()
    notes: tuple = ()

    @property
    def links(self) -> tuple[str, ...]:
        """Links that have bodies, in chain order."""
        out: list[str] = []
        for b in self.bodies:
            if b.link not in out:
                out.append(b.link)
        return tuple(out)

    def of(self, link: str) -> tuple:
        """The bodies of one link."""
        return tuple(b for b in self.bodies if b.link == link)


def _body(field: str, link: str, item: Any) -> LinkSphere | LinkCapsule:
    """One checked body of ``geometry[link]``: (center, radius) or (a, b, radius)."""
    if isinstance(item, (LinkSphere, LinkCapsule)):
        item = (
            (item.center, item.radius)
            if isinstance(item, LinkSphere)
            else (item.a, item.b, item.radius)
        )
    if not isinstance(item, (tuple, list)) or len(item) not in (2, 3):
        raise InputError.broken(
            field, item, "must be (center, radius) for a sphere or (a, b, radius) for a capsule"
        )
    radius = positive(f"{field}: radius", item[-1])
    if len(item) == 2:
        return LinkSphere(link, finite_vector(f"{field}: center", item[0], 3), radius)
    a = finite_vector(f"{field}: a", item[0], 3)
    b = finite_vector(f"{field}: b", item[1], 3)
    return LinkCapsule(link, a, b, radius)


def _user_geometry(where: str, robot: Robot, geometry: Any) -> dict[str, list]:
    """{link: [bodies]} of a checked ``geometry={link: [(center, radius), ...]}``."""
    if not isinstance(geometry, Mapping):
        raise InputError.wrong_type(
            f"{where}: geometry", geometry, "a dict {link: [(center, radius), ...]}"
        )
    names = [lk.name for lk in robot.links]
    out: dict[str, list] = {}
    for link, items in geometry.items():
        if link not in names:
            raise InputError.unknown(
                f"{where}: geometry",
                "link",
                link,
                names,
                field=f"{where}: geometry",
                listed=f"links of '{robot.name}'",
            )
        field = f"{where}: geometry['{link}']"
        if isinstance(items, tuple) and len(items) == 2 and np.ndim(items[1]) == 0:
            items = [items]  # one sphere given without a list
        if not isinstance(items, (list, tuple)):
            raise InputError.wrong_type(field, items, "a list of (center, radius)")
        out[link] = [_body(f"{field}[{i}]", link, it) for i, it in enumerate(items)]
    return out


def _urdf_collisions(urdf: Any, robot: Robot, locked: Any) -> tuple[dict, list, list]:
    """({chain link: [bodies]}, links with meshes, notes) from a URDF's <collision>."""
    from models import urdf as U

    text, source = U._read_source(urdf)
    root = U._parse_safely(text, source)
    model = U._read_urdf(root, source)
    tree = U._Tree(model, source)
    raw_joints = {el.get("name"): el for el in root.findall("joint")}
    tree.lock_T = U._locked_motions(tree, locked, raw_joints)
    elements = {el.get("name"): el for el in root.findall("link")}
    bodies: dict[str, list] = {}
    meshes: list[str] = []
    notes: list[str] = []
    chain = set(robot.joint_names)
    skipped: list[str] = []  # moving joints off the chain (locked when robot was made)
    for lk in robot.links:
        if lk.name not in tree.links:
            raise InputError.unknown(
                "collision_geometry: urdf",
                "link",
                lk.name,
                sorted(tree.links),
                field="collision_geometry: urdf",
                listed=f"links of {source}",
                rule=f"must be the URDF robot '{robot.name}' was made from",
            )
        out: list = []
        has_mesh = False
        stack = [(lk.name, np.eye(4))]
        while stack:  # the link and everything fixed to it
            name, T = stack.pop()
            for col in elements[name].findall("collision"):
                body = _primitive(name, lk.name, T, col, notes)
                if body is None:
                    has_mesh = True
                else:
                    out.append(body)
            for j in tree.children[name]:
                if tree.is_fixed(j):
                    stack.append((j.child, T @ tree.T_fixed(j)))
                elif j.name not in chain:
                    skipped.append(j.name)
        if out:
            bodies[lk.name] = out
        if has_mesh:
            meshes.append(lk.name)
    if skipped:
        notes.append(
            f"links beyond the joints {sorted(set(skipped))} (not on the chain) are left out: "
            "give locked= as from_urdf had it to merge them"
        )
    return bodies, meshes, notes


def _primitive(name: str, link: str, T: np.ndarray, col, notes: list):
    """The body of one <collision> of URDF link ``name`` (T: its pose in chain link
    ``link``), None for a mesh."""
    where = f"collision_geometry: link '{name}': <collision>"
    o = col.find("origin")
    xyz = np.fromstring(o.get("xyz", "0 0 0"), sep=" ") if o is not None else np.zeros(3)
    rpy = np.fromstring(o.get("rpy", "0 0 0"), sep=" ") if o is not None else np.zeros(3)
    Tc = T @ transform(
        finite_vector(f"{where}: origin xyz", xyz, 3), finite_vector(f"{where}: origin rpy", rpy, 3)
    )
    geo = col.find("geometry")
    shape = None if geo is None else next((g for g in geo if g.tag in PRIMITIVES), None)
    if shape is None:
        return None

    def num(key: str, count: int = 1):
        raw = shape.get(key, "")
        v = np.fromstring(raw, sep=" ") if raw else np.zeros(0)
        if v.size != count:
            raise InputError.broken(f"{where}: {shape.tag} {key}", raw, f"must be {count} numbers")
        return v

    def point(p: np.ndarray) -> np.ndarray:
        return Tc[:3, :3] @ p + Tc[:3, 3]

    if shape.tag == "sphere":
        r = positive(f"{where}: sphere radius", num("radius")[0])
        return LinkSphere(link, point(np.zeros(3)), r)
    if shape.tag == "cylinder":
        r = positive(f"{where}: cylinder radius", num("radius")[0])
        half = 0.5 * positive(f"{where}: cylinder length", num("length")[0], allow_zero=True)
        ez = np.array([0.0, 0.0, half])
        return LinkCapsule(link, point(-ez), point(ez), r)
    size = num("size", 3)
    for i, s in enumerate(size):
        positive(f"{where}: box size[{i}]", s)
    h = 0.5 * size
    k = int(np.argmax(h))
    others = np.delete(h, k)
    e = np.zeros(3)
    e[k] = h[k]
    notes.append(f"link '{name}': box {size.tolist()} as its bounding capsule")
    return LinkCapsule(link, point(-e), point(e), float(np.hypot(*others)))


def collision_geometry(
    robot: Robot,
    urdf: str | os.PathLike | bytes | None = None,
    *,
    geometry: Mapping | None = None,
    locked: Mapping[str, float] | None = None,
) -> CollisionGeometry:
    """The collision bodies of ``robot``'s links, from URDF primitives and your own.

    Parameters
    ----------
    robot : models.Robot
        The chain (its ``links`` name the link frames).
    urdf : str, bytes, os.PathLike or None
        The URDF ``robot`` was made from (path or text), whose ``<collision>`` primitives
        are read (see the module docstring); None: only ``geometry``.
    geometry : dict or None
        ``{link: [(center, radius), ...]}`` spheres (or ``(a, b, radius)`` capsules) in
        the link frame [m], radius > 0; replaces the URDF's bodies of those links.
    locked : dict or None
        The joints locked when ``robot`` was made (``from_urdf(locked=...)``).

    Returns
    -------
    CollisionGeometry
        Bodies in chain order; ``without`` lists the links that have none (a note says
        which of them have meshes only).

    Raises
    ------
    models.errors.InputError
        Naming the field: an unknown link, a radius <= 0, a centre that is not 3 finite
        numbers, a URDF that is not ``robot``'s.
    """
    if not isinstance(robot, Robot):
        raise InputError.wrong_type("collision_geometry: robot", robot, "a models.Robot")
    found: dict[str, list] = {}
    meshes: list[str] = []
    notes: list[str] = []
    if urdf is not None:
        found, meshes, notes = _urdf_collisions(urdf, robot, locked)
    if geometry is not None:
        found.update(_user_geometry("collision_geometry", robot, geometry))
    names = [lk.name for lk in robot.links]
    bodies = tuple(b for name in names for b in found.get(name, ()))
    without = tuple(name for name in names if name not in found)
    mesh_only = [m for m in meshes if m in without]
    if mesh_only:
        notes.append(
            f"links with collision meshes only (not read; give geometry for them): {mesh_only}"
        )
    partial = [m for m in meshes if m in found and m not in (geometry or {})]
    if partial:
        notes.append(f"links whose collision meshes are not read (primitives only): {partial}")
    return CollisionGeometry(bodies, without, tuple(notes))


def disabled_pairs(srdf: str | os.PathLike | bytes) -> frozenset:
    """The link pairs of an SRDF's ``<disable_collisions link1= link2=/>`` entries.

    Parameters
    ----------
    srdf : str, bytes or os.PathLike
        An SRDF file path or its XML text.

    Returns
    -------
    frozenset of frozenset
        Each a pair {link1, link2} of link names that are never checked against each other.
    """
    if isinstance(srdf, (str, os.PathLike)) and not str(srdf).lstrip().startswith("<"):
        path = os.fspath(srdf)
        if not os.path.isfile(path):
            raise InputError.broken("disabled_pairs: srdf", str(srdf), "must be an SRDF file")
        with open(path, "rb") as fh:
            srdf = fh.read()
    import defusedxml.ElementTree as DET

    try:
        root = DET.fromstring(srdf, forbid_dtd=True)
    except Exception as e:  # defusedxml raises its own and ParseError
        raise InputError.at(
            "disabled_pairs: srdf",
            f"not a readable SRDF: {e}",
            str(e),
            "must be well-formed SRDF XML",
        ) from None
    out = set()
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if not a or not b:
            raise InputError.broken(
                "disabled_pairs: srdf: disable_collisions", dict(el.attrib), "needs link1 and link2"
            )
        out.add(frozenset((a, b)))
    return frozenset(out)


__all__ = [
    "CollisionGeometry",
    "LinkCapsule",
    "LinkSphere",
    "PRIMITIVES",
    "collision_geometry",
    "disabled_pairs",
]
