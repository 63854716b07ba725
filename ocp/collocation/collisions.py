"""Collision avoidance as a path constraint: link spheres and capsules against obstacles
and against each other.

    ball = ocp.Sphere([0.45, 0.1, 0.3], 0.15)
    table = ocp.HalfSpace([0, 0, 1], 0.0)  # the solid is z <= 0
    avoid = ocp.AvoidCollisions([ball, table], margin=0.02, geometry={"forearm_link": [...]})
    problem = ocp.Problem(dyn, T=2.0, q0=q0, qT=qT, constraints=[avoid])

One row per (body, obstacle) pair and per (body, body) pair of the checked link pairs,
each a signed distance d(q) [m] bounded below by ``margin``. The rows are a
:class:`~ocp.PathConstraint` in all but name: they hold at every collocation point, are
checked on the dense (1 kHz) samples with the limits (the verdict's ``limits`` check names
the row, e.g. ``collisions: forearm_link[1] – Sphere 0``), and where a sample breaks one,
the mesh is split and the row is imposed at that sample. A check on the nodes alone is not
enough: the arm can pass through an obstacle between two nodes.

The distances, for bodies of radius r (world points from ``dyn.frame_pose(link, q)``):

* sphere c – sphere (c_o, r_o): ‖c − c_o‖ − r − r_o;
* capsule a–b – sphere: the same from the closest point of the segment,
  a + clamp((c − a)·(b − a)/‖b − a‖², 0, 1)(b − a);
* sphere – box (centre, half extents h, rotation R): the exact box distance of
  p = Rᵀ(c − centre), ‖max(|p| − h, 0)‖ + min(max_i(|p_i| − h_i), 0), minus r;
* sphere – half-space {x: n·x <= offset}: n·c − offset − r; a capsule gives two rows, one
  per end (min(d_a, d_b) >= margin exactly);
* capsule – box and capsule – capsule: one capsule as spheres on its axis, spacing δ <= r,
  radius √(r² + (δ/2)²) (they cover the capsule: conservative by at most 12 % of r).

These are exact distances (to :data:`NORM_EPS`, and never larger than the true one: the
norm is √(‖v‖² + ε²) − ε), so the dense check in the verdict is honest. They are not C²:
the clamp and the box's max/min switch branches. They are C¹ wherever the bodies do not
touch (the distance to a convex set is continuously differentiable outside it), which is
where a solution lies; IPOPT copes with the jumps of their second derivatives.

Every obstacle's numbers (centre, radius, half extents, rotation, normal, offset) are NLP
parameters (:func:`ocp.collocation.obstacles.obstacle_parameters`): a new position or size re-solves the built NLP
(``solution.resolve(constraints=...)``, a sweep), only a new kind or count of obstacles,
new link geometry or pairs build a new one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as cs
import numpy as np

from models.dynamics import Dynamics
from models.errors import InputError
from models.geometry import CollisionGeometry, LinkCapsule, LinkSphere, collision_geometry
from models.validation import positive
from ocp.collocation.custom_terms import Traced, function_digest, term_function
from ocp.collocation.obstacles import OBSTACLES, Box, Sphere, obstacle_parameters

#: The smoothing of every norm √(‖v‖² + ε²) − ε [m]: distances are at most this much
#: smaller than the exact ones (and differentiable where two centres coincide).
NORM_EPS = 1e-6


def _symbolic(o: Any, th) -> Any:
    """A stand-in of obstacle ``o`` whose numbers are the symbols ``th`` (see
    :func:`obstacle_parameters`)."""
    if isinstance(o, Sphere):
        return _Sym("sphere", center=th[0:3], radius=th[3])
    if isinstance(o, Box):
        return _Sym(
            "box", center=th[0:3], half_extents=th[3:6], rotation=cs.reshape(th[6:15], 3, 3)
        )
    return _Sym("half_space", normal=th[0:3], offset=th[3])


class _Sym:
    """An obstacle of symbolic numbers."""

    def __init__(self, kind: str, **fields):
        self.kind = kind
        self.__dict__.update(fields)


@dataclass(frozen=True, eq=False)
class AvoidCollisions:
    """Keep the link bodies ``margin`` away from obstacles and from each other.

    Parameters
    ----------
    obstacles : sequence of Sphere, Box or HalfSpace
        World-fixed obstacles (one may be given without a list; may be empty).
    self_collision : bool
        Also keep the bodies of the checked link pairs apart (default True).
    margin : float
        Least signed distance [m], >= 0.
    pairs : sequence of (str, str) or None
        The link pairs checked for self-collision; None: every pair of links that are not
        adjacent on the chain (the SRDF convention: parent and child links touch at their
        joint), less those ``srdf`` disables.
    geometry : dict, models.geometry.CollisionGeometry or None
        The bodies: a CollisionGeometry (``models.collision_geometry``), or
        ``{link: [(center_in_link, radius), ...]}`` (``(a, b, radius)`` for a capsule;
        [m]) that replaces the URDF's bodies of those links. None or a dict: the
        ``<collision>`` primitives of the URDF the robot was read from (its
        ``robot.source``, when that is a file), see :mod:`models.geometry`. For a robot
        read with ``locked=`` joints, give ``models.collision_geometry(robot, urdf,
        locked=...)``: the links beyond them are merged only then.
    srdf : str, bytes, os.PathLike or None
        An SRDF whose ``<disable_collisions>`` pairs are not checked.
    name : str
        Names the rows in messages and violations (default ``"collisions"``).

    Examples
    --------
    >>> ocp.AvoidCollisions(ocp.Sphere([0.4, 0.0, 0.3], 0.15), margin=0.01,
    ...                     geometry={"wrist_3_link": [([0, 0.05, 0], 0.05)]})
    """

    obstacles: Any = ()
    self_collision: bool = True
    margin: float = 0.0
    pairs: Any = None
    geometry: Any = None
    srdf: Any = None
    name: str = "collisions"

    def __post_init__(self):
        cls = "AvoidCollisions"
        obs = self.obstacles
        obs = (obs,) if isinstance(obs, OBSTACLES) else obs
        if not isinstance(obs, Sequence) or isinstance(obs, str):
            raise InputError.wrong_type(
                f"{cls}: obstacles", obs, "a list of ocp.Sphere, ocp.Box or ocp.HalfSpace"
            )
        for i, o in enumerate(obs):
            if not isinstance(o, OBSTACLES):
                raise InputError.broken(
                    f"{cls}: obstacles[{i}]",
                    o,
                    "must be an ocp.Sphere, ocp.Box or ocp.HalfSpace",
                    got=type(o).__name__,
                )
        object.__setattr__(self, "obstacles", tuple(obs))
        if not isinstance(self.self_collision, (bool, np.bool_)):
            raise InputError.wrong_type(f"{cls}: self_collision", self.self_collision, "a bool")
        object.__setattr__(self, "self_collision", bool(self.self_collision))
        object.__setattr__(self, "margin", positive(f"{cls}: margin", self.margin, allow_zero=True))
        if self.pairs is not None:
            pairs = []
            for i, p in enumerate(self.pairs):
                if (
                    not isinstance(p, (tuple, list))
                    or len(p) != 2
                    or not all(isinstance(s, str) for s in p)
                    or p[0] == p[1]
                ):
                    raise InputError.broken(
                        f"{cls}: pairs[{i}]", p, "must be two different link names"
                    )
                pairs.append((str(p[0]), str(p[1])))
            object.__setattr__(self, "pairs", tuple(pairs))
        if self.geometry is not None and not isinstance(
            self.geometry, (Mapping, CollisionGeometry)
        ):
            raise InputError.wrong_type(
                f"{cls}: geometry",
                self.geometry,
                "a dict {link: [(center, radius), ...]} or a models CollisionGeometry",
            )
        if not isinstance(self.name, str) or not self.name:
            raise InputError.broken(f"{cls}: name", self.name, "must be a non-empty string")
        if not self.obstacles and not self.self_collision:
            raise InputError.broken(
                f"{cls}: obstacles",
                [],
                "must not be empty when self_collision is False (nothing to avoid)",
            )

    # ------------------------------------------------------------------ resolution
    def bodies(self, dyn: Dynamics, where: str = "AvoidCollisions") -> CollisionGeometry:
        """The CollisionGeometry used for ``dyn``'s robot (see ``geometry``)."""
        robot = dyn.robot
        if isinstance(self.geometry, CollisionGeometry):
            geo = self.geometry
            names = [lk.name for lk in robot.links]
            for b in geo.bodies:
                if b.link not in names:
                    raise InputError.unknown(
                        f"{where}: geometry", "link", b.link, names, field=f"{where}: geometry"
                    )
        else:
            src = robot.source
            urdf = src if src and src.lower().endswith(".urdf") and _is_file(src) else None
            try:
                geo = collision_geometry(robot, urdf, geometry=self.geometry)
            except InputError as e:
                field = e.field.replace("collision_geometry", where, 1)
                raise InputError(
                    str(e).replace("collision_geometry", where, 1),
                    field=field,
                    value=e.value,
                    rule=e.rule,
                ) from None
        if not geo.bodies:
            raise InputError(
                f"{where}: robot '{robot.name}' has no collision bodies (links with none: "
                f"{list(geo.without)}; URDF meshes are not read), give geometry="
                "{link: [(center, radius), ...]}",
                field=f"{where}: geometry",
                value=None,
                rule="must give at least one body",
            )
        if geo.without:  # those links cannot collide as far as the NLP knows: say so
            import warnings

            warnings.warn(
                f"{where}: links without collision bodies are not kept clear: "
                f"{list(geo.without)} (URDF meshes are not read); give them geometry="
                "{link: [(center, radius), ...]}",
                stacklevel=3,
            )
        return geo

    def link_pairs(self, dyn: Dynamics, geo: CollisionGeometry, where: str) -> list[tuple]:
        """The (link, link) pairs checked for self-collision, chain order within a pair."""
        if not self.self_collision:
            return []
        names = [lk.name for lk in dyn.robot.links]
        if self.pairs is not None:
            out = []
            for i, (a, b) in enumerate(self.pairs):
                for s in (a, b):
                    if s not in names:
                        raise InputError.unknown(
                            f"{where}: pairs[{i}]",
                            "link",
                            s,
                            names,
                            field=f"{where}: pairs[{i}]",
                            listed=f"links of '{dyn.robot.name}'",
                        )
                out.append(tuple(sorted((a, b), key=names.index)))
            return out
        disabled: frozenset = frozenset()
        if self.srdf is not None:
            from models.geometry import disabled_pairs

            disabled = disabled_pairs(self.srdf)
        have = set(geo.links)
        return [
            (a, b)
            for i, a in enumerate(names)
            for b in names[i + 2 :]
            if a in have and b in have and frozenset((a, b)) not in disabled
        ]

    def traced(self, label: str, dyn: Dynamics) -> Traced:
        """The rows as a traced path constraint (distance >= margin), named per row."""
        geo = self.bodies(dyn, label)
        pairs = self.link_pairs(dyn, geo, label)
        names: list[str] = []
        counts: dict[str, int] = {}
        body_names = []  # "link[k]", parallel to geo.bodies
        for b in geo.bodies:
            body_names.append(f"{b.link}[{counts.get(b.link, 0)}]")
            counts[b.link] = counts.get(b.link, 0) + 1
        of_link = {
            link: [i for i, b in enumerate(geo.bodies) if b.link == link] for link in geo.links
        }
        obstacle_names = [f"{type(o).__name__} {i}" for i, o in enumerate(self.obstacles)]
        extra = [dyn.parameter_defaults] if dyn.n_p else []  # poses do not depend on p

        sizes = [obstacle_parameters(o).size for o in self.obstacles]
        params = (
            np.concatenate([obstacle_parameters(o) for o in self.obstacles])
            if self.obstacles
            else np.zeros(0)
        )
        n = dyn.n_dof
        q, qd, qdd, tau = (cs.SX.sym(s, n) for s in ("q", "qd", "qdd", "tau"))
        t, theta = cs.SX.sym("t"), cs.SX.sym("theta", params.size)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        obstacles = [
            _symbolic(o, theta[offsets[i] : offsets[i + 1]]) for i, o in enumerate(self.obstacles)
        ]
        poses = {link: dyn.frame_function(link)(q, *extra) for link in geo.links}
        world = [_world(b, poses[b.link]) for b in geo.bodies]
        out = []
        for i, wb in enumerate(world):
            for o, on in zip(obstacles, obstacle_names):
                for d in _to_obstacle(wb, o):
                    out.append(d)
                    names.append(f"{body_names[i]} – {on}")
        for la, lb in pairs:
            for i in of_link[la]:
                for j in of_link[lb]:
                    for d in _between(world[i], world[j]):
                        out.append(d)
                        names.append(f"{body_names[i]} – {body_names[j]}")
        if not out:
            raise InputError(
                f"{label}: nothing to check (no obstacle and no link pair with bodies)",
                field=f"{label}: obstacles",
                value=[],
                rule="must give an obstacle or a pair of links with bodies",
            )
        f = term_function([q, qd, qdd, tau, t, theta], cs.vertcat(*out))
        k = len(out)
        lower = np.full(k, self.margin)
        upper = np.full(k, np.inf)
        for v in (lower, upper, params):
            v.setflags(write=False)
        return Traced(
            label,
            f,
            k,
            lower,
            upper,
            function_digest(f),
            self.name,
            tuple(f"{self.name}: {s}" for s in names),
            params,
        )


def _is_file(path: str) -> bool:
    import os

    return os.path.isfile(path)


# ---------------------------------------------------------------------- distances
def _norm(v):
    """√(‖v‖² + ε²) − ε: ‖v‖ to within NORM_EPS (never above), smooth at v = 0."""
    return cs.sqrt(cs.sumsqr(v) + NORM_EPS**2) - NORM_EPS


def _world(b: LinkSphere | LinkCapsule, T) -> tuple:
    """("sphere", c, r) or ("capsule", a, b, r) in world coordinates (SX), T the link pose."""
    R, p = T[:3, :3], T[:3, 3]
    if isinstance(b, LinkSphere):
        return ("sphere", cs.mtimes(R, cs.DM(b.center)) + p, b.radius)
    a = cs.mtimes(R, cs.DM(b.a)) + p
    e = cs.mtimes(R, cs.DM(b.b)) + p
    length = float(np.linalg.norm(b.b - b.a))
    if length < 1e-12:
        return ("sphere", a, b.radius)
    return ("capsule", a, e, b.radius, length)


def _covering(cap: tuple) -> list[tuple]:
    """Spheres on a capsule's axis that cover it: k points, spacing δ <= r, radius
    √(r² + (δ/2)²)."""
    _, a, e, r, length = cap
    k = max(2, math.ceil(length / r) + 1)
    delta = length / (k - 1)
    rr = math.sqrt(r * r + 0.25 * delta * delta)
    return [("sphere", a + (e - a) * (i / (k - 1)), rr) for i in range(k)]


def _segment_point(cap: tuple, c):
    """Closest point of a capsule's axis segment to the point c."""
    _, a, e, _, length = cap
    s = cs.dot(c - a, e - a) / (length * length)
    return a + cs.fmin(cs.fmax(s, 0.0), 1.0) * (e - a)


def _sphere_sphere(c1, r1, c2, r2):
    return _norm(c1 - c2) - r1 - r2


def _to_obstacle(wb: tuple, o: _Sym) -> list:
    """Signed distances [m] of a world body to an obstacle (one or more rows)."""
    if wb[0] == "capsule":
        if o.kind == "sphere":
            return [_sphere_sphere(_segment_point(wb, o.center), wb[3], o.center, o.radius)]
        if o.kind == "half_space":
            return [cs.dot(o.normal, wb[i]) - o.offset - wb[3] for i in (1, 2)]
        return [d for s in _covering(wb) for d in _to_obstacle(s, o)]
    _, c, r = wb
    if o.kind == "sphere":
        return [_sphere_sphere(c, r, o.center, o.radius)]
    if o.kind == "half_space":
        return [cs.dot(o.normal, c) - o.offset - r]
    p = cs.mtimes(o.rotation.T, c - o.center)
    gap = cs.fabs(p) - o.half_extents
    outside = _norm(cs.fmax(gap, 0.0))
    inside = cs.fmin(cs.fmax(cs.fmax(gap[0], gap[1]), gap[2]), 0.0)
    return [outside + inside - r]


def _between(wa: tuple, wb: tuple) -> list:
    """Signed distances [m] between two world bodies (one or more rows)."""
    if wa[0] == "sphere" and wb[0] == "sphere":
        return [_sphere_sphere(wa[1], wa[2], wb[1], wb[2])]
    if wa[0] == "sphere":
        wa, wb = wb, wa
    if wb[0] == "sphere":  # capsule – sphere
        return [_sphere_sphere(_segment_point(wa, wb[1]), wa[3], wb[1], wb[2])]
    return [d for s in _covering(wb) for d in _between(wa, s)]


__all__ = [
    "NORM_EPS",
    "AvoidCollisions",
]
