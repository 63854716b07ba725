"""Collision avoidance (ocp.AvoidCollisions) on the UR5 and the 2R arm.

The UR5's clearances are measured with Pinocchio's frame placements of the link frames
(same URDF, pinocchio.buildModelFromUrdf + framesForwardKinematics) on the solution's
1 kHz samples: the oracle is independent of the model's own kinematics and of the traced
distances.
"""

from __future__ import annotations

import numpy as np
import pytest

import models
import ocp
from ocp.collocation.obstacles import obstacle_distances
from tests import robots

pin = pytest.importorskip("pinocchio")

PI = np.pi
SPHERES = robots.UR5_SPHERES
#: A move of the base joint whose straight joint-space path sweeps the wrist through BALL.
UR5_Q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
UR5_QT = np.array([2.0, -1.2, 1.5, -1.9, -1.57, 0.0])
BALL = ocp.Sphere([0.25, 0.50, 0.22], 0.15)
#: The elbow folded (q3 = 2.8): turning wrist 1 from -1 to 2.8 rad straight in joint space
#: swings wrist 3 through the upper arm.
FOLD_Q0 = np.array([0.0, -1.57, 2.8, -1.0, 1.57, 0.0])
FOLD_QT = np.array([0.0, -1.57, 2.8, 2.8, 1.57, 0.0])


@pytest.fixture(scope="module")
def ur5_dyn(ur5):
    return models.derive(ur5)


@pytest.fixture(scope="module")
def pin_ur5():
    model = pin.buildModelFromUrdf(str(robots.urdf_path("ur5")))
    return model, model.createData()


def pinocchio_spheres(pin_ur5, q: np.ndarray) -> dict:
    """{link: (M, k, 3) world centres} of the UR5 link spheres at the (M, 6) samples q."""
    model, data = pin_ur5
    ids = {link: model.getFrameId(link) for link in SPHERES}
    out = {link: np.zeros((len(q), len(s), 3)) for link, s in SPHERES.items()}
    for m, qm in enumerate(q):
        pin.framesForwardKinematics(model, data, qm)
        for link, spheres in SPHERES.items():
            M = data.oMf[ids[link]]
            for k, (c, _) in enumerate(spheres):
                out[link][m, k] = M.act(np.asarray(c, dtype=float))
    return out


def radii(link: str) -> np.ndarray:
    return np.array([r for _, r in SPHERES[link]])


def ball_clearance(pin_ur5, q: np.ndarray) -> float:
    """Least signed distance [m] of any link sphere to BALL over the samples (Pinocchio)."""
    centres = pinocchio_spheres(pin_ur5, q)
    d = [
        np.linalg.norm(c - BALL.center, axis=2) - BALL.radius - radii(link)
        for link, c in centres.items()
    ]
    return float(min(v.min() for v in d))


def test_ur5_clears_a_sphere_on_the_1khz_samples(ur5_dyn, pin_ur5):
    """Acceptance 2: the straight joint-space path runs through the 0.15 m ball; the
    solution's 1 kHz samples keep every link sphere ``margin`` clear of it, by Pinocchio's
    FK. The first mesh breaks the clearance between its nodes; refinement mends it."""
    margin = 0.01
    s = np.linspace(0.0, 1.0, 200)[:, None]
    assert ball_clearance(pin_ur5, UR5_Q0 + s * (UR5_QT - UR5_Q0)) < -0.05
    avoid = ocp.AvoidCollisions(BALL, self_collision=False, margin=margin, geometry=SPHERES)
    problem = ocp.Problem(
        ur5_dyn, T=2.0, q0=UR5_Q0, qT=UR5_QT, constraints=avoid, objective="acceleration"
    )
    sol = ocp.solve(problem, ocp.HermiteSimpson(N=20), max_refinements=4)
    assert sol.verdict.ok, sol.verdict
    assert sol.mesh_history[0].violations > 0  # the nodes alone were not enough
    dense = sol.trajectory.resample(1000.0)
    assert ball_clearance(pin_ur5, dense.q) >= margin - 1e-6
    traced = problem.path_terms[0]
    values = traced.evaluate(dense.t, dense.q, dense.qd, dense.qdd, dense.tau)
    assert values.min() >= margin - 1e-6
    centres = pinocchio_spheres(pin_ur5, dense.q[::50])
    oracle = np.hstack(
        [
            np.linalg.norm(centres[link] - BALL.center, axis=2) - BALL.radius - radii(link)
            for link in SPHERES
        ]
    )
    np.testing.assert_allclose(values[::50], oracle, atol=2e-6)  # the rows, in chain order


def test_ur5_self_collision_keeps_the_wrist_off_the_upper_arm(ur5_dyn, pin_ur5):
    """Acceptance 4: folded at the elbow, turning wrist 1 straight in joint space drives
    wrist 3 into the upper arm (free, the solution does); with self-collision avoidance
    every checked pair is ``margin`` apart on the 1 kHz samples (Pinocchio's FK)."""
    margin = 0.005
    kw = dict(T=2.0, q0=FOLD_Q0, qT=FOLD_QT, objective="acceleration")
    avoid = ocp.AvoidCollisions([], margin=margin, geometry=SPHERES)
    pairs = avoid.link_pairs(ur5_dyn, avoid.bodies(ur5_dyn), "test")
    assert ("upper_arm_link", "wrist_3_link") in pairs
    assert ("upper_arm_link", "forearm_link") not in pairs  # adjacent
    assert len(pairs) == 10  # the non-adjacent pairs of 6 links

    def closest(q):
        c = pinocchio_spheres(pin_ur5, q)
        return min(
            float(
                (
                    np.linalg.norm(c[a][:, :, None] - c[b][:, None, :], axis=3)
                    - radii(a)[:, None]
                    - radii(b)[None, :]
                ).min()
            )
            for a, b in pairs
        )

    free = ocp.solve(ocp.Problem(ur5_dyn, **kw), ocp.HermiteSimpson(N=20), max_refinements=0)
    assert closest(free.trajectory.resample(1000.0).q[::10]) < -0.03
    sol = ocp.solve(
        ocp.Problem(ur5_dyn, constraints=avoid, **kw), ocp.HermiteSimpson(N=20), max_refinements=4
    )
    assert sol.verdict.ok, sol.verdict
    assert closest(sol.trajectory.resample(1000.0).q) >= margin - 1e-6


def test_a_clearance_broken_between_nodes_fails_the_verdict_by_row(dyn_2r):
    """On the 2R arm (a capsule on link 2), one coarse solve breaks the clearance between
    its nodes: the verdict's limits check names the row; refinement mends it."""
    ball = ocp.Sphere([0.0, -2.15, 0.0], 0.3)
    avoid = ocp.AvoidCollisions(
        ball, margin=0.01, geometry={"link2": [([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.05)]}
    )
    problem = ocp.Problem(
        dyn_2r,
        T=1.0,
        q0=[-PI / 2 - 0.8, 0.0],
        qT=[-PI / 2 + 0.8, 0.0],
        constraints=avoid,
        objective="acceleration",
    )
    assert problem.path_terms[0].rows == ("collisions: link2[0] – Sphere 0",)
    once = ocp.solve(problem, ocp.Trapezoidal(N=6), max_refinements=0)
    assert once.success
    assert not once.verdict["limits"].passed
    assert "collisions: link2[0] – Sphere 0" in once.verdict["limits"].message
    refined = ocp.solve(problem, ocp.Trapezoidal(N=6), max_refinements=6)
    assert refined.verdict.ok, refined.verdict
    q = refined.trajectory.resample(1000.0).q
    a = dyn_2r.frame_pose("link2", q)[:, :3, 3]
    b = dyn_2r.frame_pose("tool", q)[:, :3, 3]
    s = np.linspace(0.0, 1.0, 101)[None, :, None]
    points = (a[:, None, :] + s * (b - a)[:, None, :]).reshape(-1, 3)
    clearance = obstacle_distances(ball, points, np.full(len(points), 0.05))
    assert clearance.min() >= 0.01 - 1e-6


# ---------------------------------------------------------------- distances
def test_distances_match_brute_force(dyn_2r):
    """Capsule-sphere, capsule-box (covering spheres: conservative), sphere-box and the
    half-space rows against closest points found by brute force."""
    import casadi as cs

    from ocp.collocation import collisions as C

    rng = np.random.default_rng(0)
    box = ocp.Box([0.3, -0.2, 0.1], [0.2, 0.1, 0.3], rotation=_rot_z(0.4))
    ball = ocp.Sphere([0.1, 0.2, -0.1], 0.2)
    floor = ocp.HalfSpace([0.0, 0.0, 2.0], -0.5)  # normalised: z >= -0.5 is free
    sym = {o: C._symbolic(o, cs.DM(C.obstacle_parameters(o))) for o in (box, ball, floor)}
    for _ in range(20):
        a, e = rng.uniform(-1.5, 1.5, (2, 3))
        r = 0.05
        cap = ("capsule", cs.DM(a), cs.DM(e), r, float(np.linalg.norm(e - a)))
        seg = a + np.linspace(0, 1, 20001)[:, None] * (e - a)
        got = float(C._to_obstacle(cap, sym[ball])[0])
        want = obstacle_distances(ball, seg, np.full(len(seg), r)).min()
        assert want - 2e-6 <= got <= want  # never above the true distance
        got = [float(v) for v in C._to_obstacle(cap, sym[floor])]
        assert min(got) == pytest.approx(min(a[2], e[2]) + 0.5 - r, abs=1e-12)
        covered = min(float(v) for v in C._to_obstacle(cap, sym[box]))
        exact = _box_brute(box, seg) - r
        assert exact - 0.12 * r - 1e-9 <= covered <= exact + 1e-6
        c = rng.uniform(-1.0, 1.0, 3)
        got = float(C._to_obstacle(("sphere", cs.DM(c), r), sym[box])[0])
        want = _box_brute(box, c[None]) - r
        assert want - 2e-6 <= got <= want + 1e-12


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _box_brute(box, points: np.ndarray) -> float:
    """Least signed distance of points to a box: the clip to the box for outside points,
    minus the depth to the nearest face inside."""
    p = (points - box.center) @ box.rotation
    h = box.half_extents
    outside = np.linalg.norm(p - np.clip(p, -h, h), axis=1)
    depth = np.min(h - np.abs(p), axis=1)
    return float(np.where(outside > 0, outside, -depth).min())


# ---------------------------------------------------------------- URDF geometry, SRDF
TWO_LINKS = """<robot name="two">
  <link name="base"><collision><geometry><box size="1 1 1"/></geometry></collision></link>
  <link name="a">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.1" length="0.6"/></geometry></collision>
    <collision><geometry><mesh filename="a.stl"/></geometry></collision>
  </link>
  <link name="b">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="b.stl"/></geometry></collision>
  </link>
  <link name="hand">
    <inertial><mass value="0.5"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/><geometry><box size="0.2 0.4 0.1"/></geometry></collision>
    <collision><origin xyz="0 0 0.2"/><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="fix" type="fixed"><parent link="b"/><child link="hand"/><origin xyz="0 0 0.5"/></joint>
</robot>"""


def test_urdf_primitives_become_link_bodies():
    """Cylinder -> capsule along its z, box -> its bounding capsule along its longest axis,
    sphere -> sphere, fixed children merged into their chain link; meshes are noted."""
    robot = models.from_urdf(TWO_LINKS, tip="hand")
    geo = models.collision_geometry(robot, TWO_LINKS)
    assert geo.links == ("a", "b") and geo.without == ()
    (cyl,) = geo.of("a")
    np.testing.assert_allclose([cyl.a, cyl.b], [[0, 0, 0.2], [0, 0, 0.8]], atol=1e-12)
    assert cyl.radius == 0.1
    box, ball = sorted(geo.of("b"), key=lambda b: type(b).__name__)
    assert isinstance(box, models.LinkCapsule) and isinstance(ball, models.LinkSphere)
    # the box's longest axis (y, 0.2) turned by 90° about z lies along x of the link
    np.testing.assert_allclose(sorted([box.a[0], box.b[0]]), [-0.1, 0.3], atol=1e-12)
    np.testing.assert_allclose(box.a[1:], [0.0, 0.5], atol=1e-12)
    assert box.radius == pytest.approx(np.hypot(0.1, 0.05))
    np.testing.assert_allclose(ball.center, [0, 0, 0.7], atol=1e-12)
    assert any("meshes are not read" in n and "'a'" in n for n in geo.notes), geo.notes
    assert any("bounding capsule" in n for n in geo.notes)
    mine = models.collision_geometry(robot, TWO_LINKS, geometry={"b": [([0, 0, 0.5], 0.2)]})
    assert len(mine.of("b")) == 1 and mine.of("b")[0].radius == 0.2


def test_links_beyond_locked_joints_need_locked():
    """The Panda's finger boxes merge into panda_link7 only when the fingers' lock is
    given; without it a note names the joints whose links were left out."""
    robot, path = robots.panda()
    without = models.collision_geometry(robot, path)
    assert without.bodies == ()
    assert any("panda_finger_joint1" in n and "locked=" in n for n in without.notes)
    geo = models.collision_geometry(robot, path, locked=robots.PANDA_LOCKED)
    assert geo.links == ("panda_link7",) and len(geo.bodies) == 8


def test_mesh_only_links_are_named():
    robot, path = robots.ur5()
    geo = models.collision_geometry(robot, path)
    assert "upper_arm_link" in geo.without
    assert any("meshes only" in n and "upper_arm_link" in n for n in geo.notes)
    dyn = models.derive(models.planar_2r())
    with pytest.raises(models.InputError, match="no collision bodies") as e:
        ocp.Problem(
            dyn,
            T=1.0,
            q0=[0, 0],
            qT=[1, 0],
            constraints=ocp.AvoidCollisions(ocp.Sphere([2, 2, 0], 0.1)),
        )
    assert e.value.field == "Problem: constraints[0] (AvoidCollisions): geometry"


def test_srdf_disabled_pairs_are_not_checked(dyn_2r):
    srdf = (
        '<robot name="x"><disable_collisions link1="link1" link2="link3" reason="Never"/></robot>'
    )
    assert models.disabled_pairs(srdf) == {frozenset(("link1", "link3"))}
    dyn = models.derive(models.planar_nr(3))
    geo = {f"link{i}": [([0.5, 0.0, 0.0], 0.1)] for i in (1, 2, 3)}
    avoid = ocp.AvoidCollisions([], geometry=geo)
    assert avoid.link_pairs(dyn, avoid.bodies(dyn), "t") == [("link1", "link3")]
    off = ocp.AvoidCollisions([], geometry=geo, srdf=srdf)
    assert off.link_pairs(dyn, off.bodies(dyn), "t") == []


# ---------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    "make, field, words",
    [
        (lambda: ocp.Sphere([0, 0, 0], -0.1), "Sphere: radius", "> 0"),
        (lambda: ocp.Sphere([0, 0], 0.1), "Sphere: center", "shape"),
        (lambda: ocp.Box([0, 0, 0], [0.1, 0.0, 0.1]), "Box: half_extents[1]", "> 0"),
        (
            lambda: ocp.Box([0, 0, 0], [0.1] * 3, rotation=np.ones((3, 3))),
            "Box: rotation",
            "rotation",
        ),
        (lambda: ocp.HalfSpace([0, 0, 0], 0.0), "HalfSpace: normal", "zero vector"),
        (lambda: ocp.HalfSpace([0, 0, 1], float("nan")), "HalfSpace: offset", "finite"),
        (
            lambda: ocp.AvoidCollisions(ocp.Sphere([0, 0, 0], 1), margin=-0.1),
            "AvoidCollisions: margin",
            ">= 0",
        ),
        (lambda: ocp.AvoidCollisions(["ball"]), "AvoidCollisions: obstacles[0]", "ocp.Sphere"),
        (
            lambda: ocp.AvoidCollisions([], self_collision=False),
            "AvoidCollisions: obstacles",
            "nothing",
        ),
        (
            lambda: ocp.AvoidCollisions([], pairs=[("a", "a")]),
            "AvoidCollisions: pairs[0]",
            "two different",
        ),
        (lambda: ocp.AvoidCollisions([], geometry=[1]), "AvoidCollisions: geometry", "dict"),
    ],
)
def test_bad_obstacles_name_the_field(make, field, words):
    with pytest.raises(models.InputError, match=words) as e:
        make()
    assert e.value.field == field and e.value.rule


@pytest.mark.parametrize(
    "kw, field, words",
    [
        ({"geometry": {"hand": [([0, 0, 0], 0.1)]}}, "geometry", "unknown link 'hand'"),
        ({"geometry": {"link2": [([0, 0, 0], -0.1)]}}, "geometry['link2'][0]: radius", "> 0"),
        ({"geometry": {"link2": [([0, 0], 0.1)]}}, "geometry['link2'][0]: center", "shape"),
        (
            {"geometry": {"link2": [([0, 0, 0], [1, 0, 0], 0)]}},
            "geometry['link2'][0]: radius",
            "> 0",
        ),
        (
            {"geometry": {"link2": [([0, 0, 0], 0.1)]}, "pairs": [("link1", "elbow")]},
            "pairs[0]",
            "unknown link 'elbow'",
        ),
    ],
)
def test_bad_geometry_names_the_field(dyn_2r, kw, field, words):
    avoid = ocp.AvoidCollisions(ocp.Sphere([2.0, 2.0, 0.0], 0.1), **kw)
    with pytest.raises(models.InputError, match=words) as e:
        ocp.Problem(dyn_2r, T=1.0, q0=[0, 0], qT=[1, 0], constraints=avoid)
    assert e.value.field == f"Problem: constraints[0] (AvoidCollisions): {field}", e.value.field


def test_a_moved_obstacle_re_solves_the_built_nlp(dyn_2r):
    """Obstacle numbers are NLP parameters: the same kinds and geometry with the ball
    moved (and grown) keep the structure, the re-solve reuses the NLP, and its 1 kHz
    samples clear the new ball."""
    geometry = {"link2": [([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.05)]}
    kw = dict(T=1.0, q0=[-PI / 2 - 0.8, 0.0], qT=[-PI / 2 + 0.8, 0.0], objective="acceleration")

    def avoid(center, radius):
        return ocp.AvoidCollisions(ocp.Sphere(center, radius), margin=0.01, geometry=geometry)

    first = ocp.Problem(dyn_2r, constraints=avoid([0.0, -2.15, 0.0], 0.3), **kw)
    moved = first.replace(constraints=avoid([0.3, -2.1, 0.0], 0.35))
    assert moved.structure() == first.structure()
    assert ocp.Problem(dyn_2r, **kw).structure() != first.structure()
    sol = ocp.solve(first, ocp.Trapezoidal(N=6), max_refinements=6)
    assert sol.verdict.ok, sol.verdict
    sol.resolve(mesh="final")  # builds the final mesh's NLP for a cold start
    again = sol.resolve(constraints=moved.constraints, mesh="final")
    assert again.mesh_history[0].cached  # the moved ball re-solved the built NLP
    assert again.verdict.ok, again.verdict
    ball = moved.constraints[0].obstacles[0]
    q = again.trajectory.resample(1000.0).q
    a = dyn_2r.frame_pose("link2", q)[:, :3, 3]
    b = dyn_2r.frame_pose("tool", q)[:, :3, 3]
    s = np.linspace(0.0, 1.0, 101)[None, :, None]
    points = (a[:, None, :] + s * (b - a)[:, None, :]).reshape(-1, 3)
    assert obstacle_distances(ball, points, np.full(len(points), 0.05)).min() >= 0.01 - 1e-6


def test_bad_urdf_geometry_names_the_link():
    robot = models.from_urdf(TWO_LINKS, tip="hand")
    bad = TWO_LINKS.replace('<sphere radius="0.03"/>', '<sphere radius="-0.03"/>')
    with pytest.raises(models.InputError, match="> 0") as e:
        models.collision_geometry(robot, bad)
    assert e.value.field == "collision_geometry: link 'hand': <collision>: sphere radius"
    with pytest.raises(models.InputError, match="unknown link 'shoulder_link'") as e:
        models.collision_geometry(robots.ur5()[0], TWO_LINKS)
    assert e.value.field == "collision_geometry: urdf"
    with pytest.raises(models.InputError, match="must be a models.Robot"):
        models.collision_geometry("robot", TWO_LINKS)


def test_body_pair_distances_match_brute_force():
    """Sphere-sphere and capsule-sphere exact; capsule-capsule through covering spheres
    of one of them: never above the true distance, at most 12 % of its radius below."""
    import casadi as cs

    from ocp.collocation import collisions as C

    rng = np.random.default_rng(1)
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    for _ in range(20):
        a1, b1, a2, b2 = rng.uniform(-1.0, 1.0, (4, 3))
        r1, r2 = 0.05, 0.08
        cap1 = ("capsule", cs.DM(a1), cs.DM(b1), r1, float(np.linalg.norm(b1 - a1)))
        cap2 = ("capsule", cs.DM(a2), cs.DM(b2), r2, float(np.linalg.norm(b2 - a2)))
        seg1, seg2 = a1 + s * (b1 - a1), a2 + s * (b2 - a2)
        exact = float(
            np.min(np.linalg.norm(seg1[:, None, :] - seg2[None, ::10, :], axis=2)) - r1 - r2
        )
        got = min(float(v) for v in C._between(cap1, cap2))
        assert exact - 0.12 * r2 - 2e-3 <= got <= exact + 1e-6
        c = rng.uniform(-1.0, 1.0, 3)
        want = float(np.min(np.linalg.norm(seg1 - c, axis=1))) - r1 - 0.1
        got = float(C._between(("sphere", cs.DM(c), 0.1), cap1)[0])
        assert want - 2e-6 <= got <= want + 1e-6


def test_a_clearance_active_along_an_arc_is_held_in_few_rounds():
    """A capsule swinging past a ball touches it along an arc: every run of samples that
    breaks the clearance gets limit points spread over it (not its worst sample alone),
    so the refinement holds it on the 1 kHz samples within the default rounds (chasing
    the worst sample alone left it 0.2 mm short after 8)."""
    dyn = models.derive(models.planar_2r(), parameters={"payload_mass": 0.5})
    geometry = {"link2": [([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.05)]}
    problem = ocp.Problem(
        dyn,
        T=1.0,
        q0=[-PI / 2 - 0.8, 0.0],
        qT=[-PI / 2 + 0.8, 0.0],
        objective="acceleration",
        p={"payload_mass": 1.0},
        constraints=ocp.AvoidCollisions(
            ocp.Sphere([0.0, -2.15, 0.0], 0.3), margin=0.01, geometry=geometry
        ),
    )
    sol = ocp.solve(problem, ocp.HermiteSimpson(N=10))
    assert sol.verdict.ok, sol.verdict
    d = sol.trajectory.resample(1000.0)
    assert problem.path_terms[0].evaluate(d.t, d.q, d.qd, d.qdd, d.tau).min() >= 0.01


def test_links_without_bodies_are_named_in_a_warning(ur5_dyn):
    """A newcomer's trial: on the UR5 (meshes only) AvoidCollisions without geometry kept
    only wrist_3 clear, silently; the forearm passed through the ball with the verdict ok."""
    q0 = np.array([0.0, -1.57, 1.57, 0.0, 0.0, 0.0])
    ball = ocp.Sphere(ur5_dyn.frame_pose("forearm_link", q0)[:3, 3], 0.1)
    with pytest.warns(UserWarning, match=r"links without collision bodies .*forearm_link"):
        ocp.Problem(ur5_dyn, T=1.0, q0=q0, qT=q0, constraints=[ocp.AvoidCollisions([ball])])
