"""Built-in robots. All SI units; angles in radians."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from models.description import Joint, JointLimits, Link, Robot
from models.dh import DHRow, from_dh
from models.errors import InputError
from models.spatial import matrix_to_rpy
from models.validation import joint_vector, positive


def _check_positive(fn: str, **values: float) -> None:
    for k, v in values.items():
        positive(f"{fn}: {k}", v)


def _check_nonnegative(fn: str, **values: float) -> None:
    for k, v in values.items():
        positive(f"{fn}: {k}", v, allow_zero=True)


def _per_joint(fn: str, field: str, value, n: int) -> np.ndarray:
    return joint_vector(f"{fn}: {field}", value, n)


def planar_nr(
    n: int,
    *,
    masses: float | Sequence[float] = 1.0,
    lengths: float | Sequence[float] = 1.0,
    g: float = 9.81,
    inertia: str = "point",
    name: str | None = None,
) -> Robot:
    """Planar n-link revolute arm in the x-y plane, gravity along -y.

    Angles are measured from +x, each one relative to the previous link; axes are +z.
    ``inertia='point'`` puts each mass at its link's end (the lecture's model);
    ``inertia='rod'`` makes each link a uniform slender rod (mass centre at mid-length,
    I = m l²/12 about z).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError.broken("planar_nr: n", n, "must be a positive integer")
    masses = _per_joint("planar_nr", "masses", masses, n)
    lengths = _per_joint("planar_nr", "lengths", lengths, n)
    for i in range(n):
        _check_positive("planar_nr", **{f"masses[{i}]": masses[i], f"lengths[{i}]": lengths[i]})
    _check_nonnegative("planar_nr", g=g)
    if inertia not in ("point", "rod"):
        raise InputError.broken("planar_nr: inertia", inertia, "must be 'point' or 'rod'")
    joints, links = [], []
    for i in range(n):
        xyz = (lengths[i - 1], 0.0, 0.0) if i > 0 else (0.0, 0.0, 0.0)
        joints.append(Joint(f"joint{i + 1}", "revolute", (0, 0, 1), xyz))
        if inertia == "point":
            links.append(Link(f"link{i + 1}", masses[i], (lengths[i], 0.0, 0.0)))
        else:
            Iz = masses[i] * lengths[i] ** 2 / 12.0
            links.append(
                Link(f"link{i + 1}", masses[i], (lengths[i] / 2, 0.0, 0.0), np.diag([0.0, Iz, Iz]))
            )
    return Robot(
        name or (f"planar_{n}r" if inertia == "point" else f"planar_{n}r_rod"),
        tuple(joints),
        tuple(links),
        gravity=(0.0, -g, 0.0),
        tool_xyz=(lengths[-1], 0.0, 0.0),
    )


def planar_2r(
    m1: float = 1.0, m2: float = 1.0, l1: float = 1.0, l2: float = 1.0, g: float = 9.81
) -> Robot:
    """The lecture's planar 2R arm: point masses m1, m2 [kg] at the ends of links of length
    l1, l2 [m]; gravity g [m/s²] along -y; θ1 from +x, θ2 relative to link 1."""
    _check_positive("planar_2r", m1=m1, m2=m2, l1=l1, l2=l2)
    _check_nonnegative("planar_2r", g=g)
    return planar_nr(2, masses=(m1, m2), lengths=(l1, l2), g=g, name="planar_2r")


def pendulum(m: float = 1.0, l: float = 1.0, g: float = 9.81, damping: float = 0.0) -> Robot:
    """Point-mass pendulum: mass m [kg] on a massless rod of length l [m], pivot about +z,
    gravity along -y. q = 0 hangs straight down; ``damping`` is viscous [N·m·s/rad]."""
    _check_positive("pendulum", m=m, l=l)
    _check_nonnegative("pendulum", g=g, damping=damping)
    joint = Joint("pivot", "revolute", (0, 0, 1), viscous=damping)
    return Robot(
        "pendulum",
        (joint,),
        (Link("bob", m, (0.0, -l, 0.0)),),
        gravity=(0.0, -g, 0.0),
        tool_xyz=(0.0, -l, 0.0),
    )


def cart_pole(m_cart: float = 1.0, m_pole: float = 0.3, l: float = 0.5, g: float = 9.81) -> Robot:
    """Cart-pole: a cart of mass m_cart [kg] on a horizontal rail (x, prismatic, actuated) and
    a passive pole with point mass m_pole [kg] at distance l [m] from the pivot. q = (x, θ);
    θ = 0 hangs straight down, θ = π is upright. Gravity along -y."""
    _check_positive("cart_pole", m_cart=m_cart, m_pole=m_pole, l=l)
    _check_nonnegative("cart_pole", g=g)
    joints = (
        Joint("cart", "prismatic", (1, 0, 0)),
        Joint("pole", "revolute", (0, 0, 1), actuated=False),
    )
    links = (Link("cart", m_cart), Link("pole", m_pole, (0.0, -l, 0.0)))
    return Robot("cart_pole", joints, links, gravity=(0.0, -g, 0.0), tool_xyz=(0.0, -l, 0.0))


def slider(m: float = 1.0) -> Robot:
    """A mass m [kg] on a horizontal prismatic joint (a double integrator, m·ẍ = u)."""
    _check_positive("slider", m=m)
    return Robot(
        "slider", (Joint("x", "prismatic", (1, 0, 0)),), (Link("block", m),), gravity=(0, 0, -9.81)
    )


def puma560() -> Robot:
    """PUMA 560, standard DH, with the inertial parameters of

    B. Armstrong, O. Khatib, J. Burdick, "The explicit dynamic model and inertial
    parameters of the PUMA 560 arm", Proc. IEEE ICRA 1986, pp. 510-518,

    and P. Corke, B. Armstrong-Hélouvry, "A search for consensus among model parameters
    reported for the PUMA 560 robot", Proc. IEEE ICRA 1994, pp. 1608-1613,

    as tabulated in P. Corke's Robotics Toolbox (``mdl_puma560``, base offset d1 = 0):
    masses, centres of mass and principal inertias in the DH link frames, motor inertias Jm
    and gear ratios G (armature = Jm·G²), joint limits and viscous/Coulomb friction (B, mean
    Tc reflected through G). Link 1 is listed with Iyy = 0.35 only; its Ixx and Izz never
    affect the dynamics (link 1 only turns about its y axis), so they are set to 0.35 to
    satisfy the triangle inequality. Link 3's published principal moments (0.066, 0.086, 0.0125)
    violate the triangle inequality, which no rigid body can (a known inconsistency of
    that data set); its Izz is raised to 0.020, the smallest value that satisfies it.
    """
    return from_dh(_puma560_rows(), convention="standard", name="puma560")


def _puma560_rows() -> list[DHRow]:
    """The standard-DH rows of :func:`puma560` (inertial data in the DH link frames)."""
    pi = np.pi
    deg = pi / 180
    Jm = np.array([200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6])
    G = np.array([-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
    B = np.array([1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6])
    Tc = np.array(
        [
            (0.395 + 0.435) / 2,
            (0.126 + 0.071) / 2,
            (0.132 + 0.105) / 2,
            (11.2e-3 + 16.9e-3) / 2,
            (9.26e-3 + 14.5e-3) / 2,
            (3.96e-3 + 10.5e-3) / 2,
        ]
    )
    qlim = (
        np.array([[-160, 160], [-45, 225], [-225, 45], [-110, 170], [-100, 100], [-266, 266]]) * deg
    )
    rows = [
        dict(alpha=pi / 2, mass=0.0, inertia=np.diag([0.35, 0.35, 0.35])),
        dict(
            a=0.4318, mass=17.4, com=(-0.3638, 0.006, 0.2275), inertia=np.diag([0.13, 0.524, 0.539])
        ),
        dict(
            a=0.0203,
            d=0.15005,
            alpha=-pi / 2,
            mass=4.8,
            com=(-0.0203, -0.0141, 0.070),
            inertia=np.diag([0.066, 0.086, 0.020]),
        ),
        dict(
            d=0.4318,
            alpha=pi / 2,
            mass=0.82,
            com=(0.0, 0.019, 0.0),
            inertia=np.diag([1.8e-3, 1.3e-3, 1.8e-3]),
        ),
        dict(alpha=-pi / 2, mass=0.34, inertia=np.diag([0.3e-3, 0.4e-3, 0.3e-3])),
        dict(mass=0.09, com=(0.0, 0.0, 0.032), inertia=np.diag([0.15e-3, 0.15e-3, 0.04e-3])),
    ]
    dh = []
    for i, r in enumerate(rows):
        dh.append(
            DHRow(
                **r,
                limits=JointLimits(qlim[i, 0], qlim[i, 1]),
                armature=float(Jm[i] * G[i] ** 2),
                viscous=float(B[i] * G[i] ** 2),
                coulomb=float(abs(Tc[i] * G[i])),
            )
        )
    return dh


def random_chain(
    n: int,
    *,
    seed: int = 0,
    prismatic_fraction: float = 0.0,
    gravity: Sequence[float] = (0.0, 0.0, -9.81),
    friction: bool = False,
    armature: bool = False,
) -> Robot:
    """A random spatial chain for tests and benchmarks: random origins, axes, masses,
    centres of mass and physically valid inertias. ``prismatic_fraction`` of the joints
    (rounded, at least one if > 0) are prismatic."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError.broken("random_chain: n", n, "must be a positive integer")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError.broken("random_chain: seed", seed, "must be a non-negative integer")
    _check_nonnegative("random_chain", prismatic_fraction=prismatic_fraction)
    if prismatic_fraction > 1:
        raise InputError.broken(
            "random_chain: prismatic_fraction",
            prismatic_fraction,
            "must lie in [0, 1]",
            got=prismatic_fraction,
        )
    seeds = np.random.SeedSequence(seed)
    rng = np.random.default_rng(seeds)  # the same stream as default_rng(seed)
    # Friction and armature come from their own stream, so that turning them on changes
    # nothing else: the same seed gives the same links and joints with or without them.
    extra = np.random.default_rng(seeds.spawn(1)[0])
    n_pris = int(round(prismatic_fraction * n))
    if prismatic_fraction > 0:
        n_pris = max(1, n_pris)
    pris = set(rng.choice(n, size=min(n_pris, n), replace=False).tolist()) if n_pris else set()
    joints, links = [], []
    for i in range(n):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rpy = rng.uniform(-np.pi, np.pi, size=3)
        xyz = rng.uniform(-0.3, 0.3, size=3)
        jt = "prismatic" if i in pris else "revolute"
        joints.append(
            Joint(
                f"j{i}",
                jt,
                axis,
                xyz,
                rpy,
                limits=JointLimits(-np.pi, np.pi, 3.0, 100.0),
                viscous=float(extra.uniform(0.0, 0.5)) if friction else 0.0,
                coulomb=float(extra.uniform(0.0, 0.3)) if friction else 0.0,
                armature=float(extra.uniform(0.0, 0.2)) if armature else 0.0,
            )
        )
        # principal moments satisfying the triangle inequality, then a random rotation
        a, b = rng.uniform(0.01, 0.1, size=2)
        c = rng.uniform(abs(a - b) + 1e-3, a + b)
        Rm = _random_rotation(rng)
        I = Rm @ np.diag([a, b, c]) @ Rm.T
        links.append(Link(f"l{i}", float(rng.uniform(0.5, 3.0)), rng.uniform(-0.2, 0.2, size=3), I))
    return Robot(
        f"random_{n}",
        tuple(joints),
        tuple(links),
        gravity=gravity,
        tool_xyz=rng.uniform(-0.1, 0.1, size=3),
        tool_rpy=matrix_to_rpy(_random_rotation(rng)),
    )


def scaled(robot: Robot, *, length: float = 1.0, mass: float = 1.0, time: float = 1.0) -> Robot:
    """The dynamically similar robot: every length times λ = ``length``, every mass times
    μ = ``mass``, and time stretched by s = ``time`` (so gravity becomes g·λ/s²).

    Trajectories map as t' = s·t; revolute q' = q, q̇' = q̇/s, q̈' = q̈/s²; prismatic q' = λq,
    q̇' = λq̇/s, q̈' = λq̈/s². Then every revolute torque scales by μλ²/s² and every
    prismatic force by μλ/s². Inertias scale by μλ², armatures by μλ² (revolute) or μ
    (prismatic), viscous coefficients by μλ²/s or μ/s, Coulomb levels like the torques or
    forces, and limits like the quantities they bound.

    The smooth Coulomb model tanh(q̇/ε) is only similar if ``derive``'s ``coulomb_smoothing``
    ε is scaled too: by 1/s for revolute joints and by λ/s for prismatic ones.
    """
    if not isinstance(robot, Robot):
        raise InputError.broken(
            "scaled: robot", robot, "must be a models.Robot", got=type(robot).__name__
        )
    _check_positive("scaled", length=length, mass=mass, time=time)
    lam, mu, s = float(length), float(mass), float(time)

    def lim(v, k):
        return None if v is None else v * k

    joints = []
    for j in robot.joints:
        if j.type == "revolute":
            kq, kv, kf, kb, ka = 1.0, 1 / s, mu * lam**2 / s**2, mu * lam**2 / s, mu * lam**2
        else:
            kq, kv, kf, kb, ka = lam, lam / s, mu * lam / s**2, mu / s, mu
        L = j.limits
        joints.append(
            replace(
                j,
                origin_xyz=j.origin_xyz * lam,
                limits=JointLimits(
                    lim(L.lower, kq), lim(L.upper, kq), lim(L.velocity, kv), lim(L.effort, kf)
                ),
                viscous=j.viscous * kb,
                coulomb=j.coulomb * kf,
                armature=j.armature * ka,
            )
        )
    links = [
        replace(lk, mass=lk.mass * mu, com=lk.com * lam, inertia=lk.inertia * (mu * lam**2))
        for lk in robot.links
    ]
    return replace(
        robot,
        joints=tuple(joints),
        links=tuple(links),
        gravity=robot.gravity * (lam / s**2),
        tool_xyz=robot.tool_xyz * lam,
        source=f"scaled(length={lam:g}, mass={mu:g}, time={s:g}) of {robot.name}",
    )


def _random_rotation(rng) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1
    return Q


CATALOGUE = {
    "planar_2r": planar_2r,
    "pendulum": pendulum,
    "cart_pole": cart_pole,
    "slider": slider,
    "planar_nr": planar_nr,
    "puma560": puma560,
    "random_chain": random_chain,
}

__all__ = [
    "CATALOGUE",
    "cart_pole",
    "pendulum",
    "planar_2r",
    "planar_nr",
    "puma560",
    "random_chain",
    "scaled",
    "slider",
]
