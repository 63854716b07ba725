"""Every invalid description raises ValueError whose message names the offending link or
joint and the field (and, where there is one, the value)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import models
from models import Joint, JointLimits, Link, Robot
from models.dh import DHRow

NAN, INF = float("nan"), float("inf")
GOOD_I = np.diag([0.1, 0.2, 0.25])


def robot(joints=None, links=None, **kw):
    joints = joints if joints is not None else (Joint("j1"), Joint("j2", "prismatic", (1, 0, 0)))
    links = links if links is not None else (Link("l1", 1.0), Link("l2", 1.0))
    return Robot("bot", joints, links, **kw)


CASES = {
    # ---- links: mass, centre of mass, inertia
    "negative mass": (lambda: Link("arm", -1.0), ["link 'arm'", "mass", "-1"]),
    "nan mass": (lambda: Link("arm", NAN), ["link 'arm'", "mass", "finite"]),
    "inf mass": (lambda: Link("arm", INF), ["link 'arm'", "mass", "finite"]),
    "text mass": (lambda: Link("arm", "heavy"), ["link 'arm'", "mass", "heavy"]),
    "nan com": (lambda: Link("arm", 1.0, (0, NAN, 0)), ["link 'arm'", "com", "finite"]),
    "inf com": (lambda: Link("arm", 1.0, (0, 0, -INF)), ["link 'arm'", "com", "finite"]),
    "com shape": (lambda: Link("arm", 1.0, (0, 0)), ["link 'arm'", "com", r"\(3,\)", r"\(2,\)"]),
    "inertia shape": (
        lambda: Link("arm", 1.0, inertia=(1, 1, 1)),
        ["link 'arm'", "inertia", r"\(3, 3\)", r"\(3,\)"],
    ),
    "inertia not symmetric": (
        lambda: Link("arm", 1.0, inertia=[[0.1, 0.01, 0], [0, 0.1, 0], [0, 0, 0.1]]),
        ["link 'arm'", "inertia", "not symmetric"],
    ),
    "inertia not psd": (
        lambda: Link("arm", 1.0, inertia=np.diag([0.1, 0.1, -0.01])),
        ["link 'arm'", "inertia", "positive semi-definite", "-0.01"],
    ),
    "inertia not psd (off-diagonal)": (
        lambda: Link("arm", 1.0, inertia=[[0.1, 0.2, 0], [0.2, 0.1, 0], [0, 0, 0.1]]),
        ["link 'arm'", "inertia", "positive semi-definite"],
    ),
    "inertia triangle inequality": (
        lambda: Link("arm", 1.0, inertia=np.diag([0.1, 0.1, 0.3])),
        ["link 'arm'", "inertia", "triangle inequality", "0.3"],
    ),
    "inertia nan": (
        lambda: Link("arm", 1.0, inertia=np.diag([0.1, NAN, 0.1])),
        ["link 'arm'", "inertia", "finite"],
    ),
    "inertia inf": (
        lambda: Link("arm", 1.0, inertia=np.diag([0.1, 0.1, INF])),
        ["link 'arm'", "inertia", "finite"],
    ),
    "link name": (lambda: Link("", 1.0), ["link name"]),
    # ---- joints: type, axis, origin, limits, friction
    "unknown joint type": (
        lambda: Joint("elbow", "spherical"),
        ["joint 'elbow'", "type", "spherical"],
    ),
    "joint type not text": (lambda: Joint("elbow", None), ["joint 'elbow'", "type", "None"]),
    "zero axis": (lambda: Joint("elbow", axis=(0, 0, 0)), ["joint 'elbow'", "axis", "non-zero"]),
    "nan axis": (lambda: Joint("elbow", axis=(NAN, 0, 1)), ["joint 'elbow'", "axis", "finite"]),
    "inf axis": (lambda: Joint("elbow", axis=(0, INF, 0)), ["joint 'elbow'", "axis", "finite"]),
    "non-unit axis": (
        lambda: Joint("elbow", axis=(0, 0, 2)),
        ["joint 'elbow'", "axis", "unit", "2"],
    ),
    "axis shape": (lambda: Joint("elbow", axis=(0, 1)), ["joint 'elbow'", "axis", r"\(3,\)"]),
    "nan origin_xyz": (
        lambda: Joint("elbow", origin_xyz=(0, NAN, 0)),
        ["joint 'elbow'", "origin_xyz", "finite"],
    ),
    "inf origin_rpy": (
        lambda: Joint("elbow", origin_rpy=(INF, 0, 0)),
        ["joint 'elbow'", "origin_rpy", "finite"],
    ),
    "origin shape": (
        lambda: Joint("elbow", origin_xyz=np.zeros((3, 1))),
        ["joint 'elbow'", "origin_xyz", r"\(3, 1\)"],
    ),
    "limits lower > upper": (
        lambda: Joint("elbow", limits=JointLimits(1.0, -1.0)),
        ["joint 'elbow'", "lower > upper", "1.0", "-1.0"],
    ),
    "nan limit": (
        lambda: Joint("elbow", limits=JointLimits(upper=NAN)),
        ["joint 'elbow'", "upper", "NaN"],
    ),
    "+inf lower limit": (
        lambda: Joint("elbow", limits=JointLimits(lower=INF)),
        ["joint 'elbow'", "lower", "inf"],
    ),
    "-inf upper limit": (
        lambda: Joint("elbow", limits=JointLimits(upper=-INF)),
        ["joint 'elbow'", "upper", "-inf"],
    ),
    "-inf velocity limit": (
        lambda: Joint("elbow", limits=JointLimits(velocity=-INF)),
        ["joint 'elbow'", "velocity", "-inf"],
    ),
    "zero velocity limit": (
        lambda: Joint("elbow", limits=JointLimits(velocity=0.0)),
        ["joint 'elbow'", "velocity", "> 0"],
    ),
    "negative effort limit": (
        lambda: Joint("elbow", limits=JointLimits(effort=-5.0)),
        ["joint 'elbow'", "effort", "-5"],
    ),
    "text limit": (
        lambda: Joint("elbow", limits=JointLimits(lower="low")),
        ["joint 'elbow'", "lower", "low"],
    ),
    "limits not JointLimits": (
        lambda: Joint("elbow", limits=(0, 1)),
        ["joint 'elbow'", "limits", "JointLimits"],
    ),
    "negative viscous": (
        lambda: Joint("elbow", viscous=-0.1),
        ["joint 'elbow'", "viscous", "-0.1"],
    ),
    "nan coulomb": (lambda: Joint("elbow", coulomb=NAN), ["joint 'elbow'", "coulomb", "finite"]),
    "inf armature": (lambda: Joint("elbow", armature=INF), ["joint 'elbow'", "armature", "finite"]),
    "actuated not bool": (
        lambda: Joint("elbow", actuated="no"),
        ["joint 'elbow'", "actuated", "no"],
    ),
    "joint name": (lambda: Joint(3), ["joint name", "3"]),
    # ---- robot: counts, names, types, gravity, tool
    "joints/links count": (
        lambda: robot(links=(Link("l1", 1.0),)),
        ["robot 'bot'", "2 joints", "1 links"],
    ),
    "no joints": (lambda: robot(joints=(), links=()), ["robot 'bot'", "joints", "empty"]),
    "duplicate joint name": (
        lambda: robot(joints=(Joint("same"), Joint("same"))),
        ["robot 'bot'", "duplicate joint name 'same'"],
    ),
    "duplicate link name": (
        lambda: robot(links=(Link("twin", 1.0), Link("twin", 2.0))),
        ["robot 'bot'", "duplicate link name 'twin'"],
    ),
    "joint is not a Joint": (
        lambda: robot(joints=(Joint("j1"), "j2")),
        ["robot 'bot'", "joints", "str"],
    ),
    "link is not a Link": (
        lambda: robot(links=(Link("l1"), 2.0)),
        ["robot 'bot'", "links", "float"],
    ),
    "joints not a sequence": (
        lambda: Robot("bot", Joint("j1"), (Link("l1"),)),
        ["robot 'bot'", "joints", "sequence"],
    ),
    "nan gravity": (lambda: robot(gravity=(0, 0, NAN)), ["robot 'bot'", "gravity", "finite"]),
    "inf gravity": (lambda: robot(gravity=(INF, 0, 0)), ["robot 'bot'", "gravity", "finite"]),
    "gravity shape": (lambda: robot(gravity=9.81), ["robot 'bot'", "gravity", r"\(3,\)"]),
    "nan tool_xyz": (lambda: robot(tool_xyz=(NAN, 0, 0)), ["robot 'bot'", "tool_xyz", "finite"]),
    "tool_rpy shape": (lambda: robot(tool_rpy=(0, 0)), ["robot 'bot'", "tool_rpy", r"\(3,\)"]),
    "robot name": (lambda: Robot("", (Joint("j"),), (Link("l"),)), ["robot name"]),
    # ---- edits
    "replace unknown joint": (
        lambda: models.planar_2r().replace_joint("knee", armature=0.1),
        ["unknown joint 'knee'"],
    ),
    "replace unknown field": (
        lambda: models.planar_2r().replace_joint("joint1", stiffness=1.0),
        ["joint 'joint1'", "unknown field 'stiffness'"],
    ),
    "replace link bad mass": (
        lambda: models.planar_2r().replace_link("link2", mass=-2.0),
        ["link 'link2'", "mass", "-2"],
    ),
    "replace unknown link": (
        lambda: models.planar_2r().replace_link("hand", mass=1.0),
        ["unknown link 'hand'"],
    ),
    "with_joint_values bad": (
        lambda: models.planar_2r().with_joint_values(viscous=-1.0),
        ["joint 'joint1'", "viscous"],
    ),
    # ---- catalogue constructors
    "planar_2r m1": (lambda: models.planar_2r(m1=-1), ["planar_2r", "m1", "-1"]),
    "planar_2r l2": (lambda: models.planar_2r(l2=0.0), ["planar_2r", "l2", "0"]),
    "planar_2r g": (lambda: models.planar_2r(g=NAN), ["planar_2r", r"\bg\b", "nan"]),
    "planar_2r m2 text": (lambda: models.planar_2r(m2="x"), ["planar_2r", "m2", "'x'"]),
    "planar_nr 0": (lambda: models.planar_nr(0), ["planar_nr", r"\bn\b", "0"]),
    "planar_nr float n": (lambda: models.planar_nr(2.5), ["planar_nr", r"\bn\b", "2.5"]),
    "planar_nr masses": (
        lambda: models.planar_nr(3, masses=(1, 2)),
        ["planar_nr", "masses", r"\(3,\)"],
    ),
    "planar_nr lengths": (
        lambda: models.planar_nr(2, lengths=(1.0, -1.0)),
        ["planar_nr", r"lengths\[1\]", "-1"],
    ),
    "planar_nr inertia": (
        lambda: models.planar_nr(2, inertia="disc"),
        ["planar_nr", "inertia", "disc"],
    ),
    "planar_nr g": (lambda: models.planar_nr(2, g=-9.81), ["planar_nr", r"\bg\b", "-9.81"]),
    "pendulum l": (lambda: models.pendulum(l=-0.5), ["pendulum", r"\bl\b", "-0.5"]),
    "pendulum damping": (lambda: models.pendulum(damping=-0.1), ["pendulum", "damping", "-0.1"]),
    "cart_pole m_pole": (lambda: models.cart_pole(m_pole=0.0), ["cart_pole", "m_pole"]),
    "cart_pole g": (lambda: models.cart_pole(g=INF), ["cart_pole", r"\bg\b", "inf"]),
    "slider m": (lambda: models.slider(m=NAN), ["slider", r"\bm\b", "nan"]),
    "random_chain n": (lambda: models.random_chain(0), ["random_chain", r"\bn\b"]),
    "random_chain fraction": (
        lambda: models.random_chain(3, prismatic_fraction=1.5),
        ["random_chain", "prismatic_fraction", "1.5"],
    ),
    "random_chain seed": (lambda: models.random_chain(3, seed=-1), ["random_chain", "seed", "-1"]),
    # ---- DH
    "dh convention": (
        lambda: models.from_dh([DHRow(a=1.0)], convention="craig"),
        ["from_dh", "convention", "craig"],
    ),
    "dh empty": (lambda: models.from_dh([]), ["from_dh", "rows", "empty"]),
    "dh rows not a sequence": (
        lambda: models.from_dh(DHRow(a=1.0)),
        ["from_dh", "rows", "sequence"],
    ),
    "dh unknown field": (
        lambda: models.from_dh([dict(a=1.0), dict(length=1.0)]),
        ["from_dh", "row 2", "length"],
    ),
    "dh bad row": (lambda: models.from_dh([(1.0, 0.0, 0.0, 0.0)]), ["from_dh", "row 1", "tuple"]),
    "dh nan a": (lambda: models.from_dh([dict(a=NAN)]), ["from_dh", "row 1", r"\ba\b", "finite"]),
    "dh inf alpha": (
        lambda: models.from_dh([dict(), dict(alpha=INF)], convention="modified"),
        ["from_dh", "row 2", "alpha", "finite"],
    ),
    "dh text d": (lambda: models.from_dh([dict(d="up")]), ["from_dh", "row 1", r"\bd\b", "up"]),
    "dh joint type": (
        lambda: models.from_dh([dict(type="helical")]),
        ["from_dh", "row 1", "helical"],
    ),
    "dh com shape": (
        lambda: models.from_dh([dict(com=(0, 0))]),
        ["from_dh", "row 1", "com", r"\(3,\)"],
    ),
    "dh nan inertia": (
        lambda: models.from_dh([dict(inertia=np.diag([1, 1, NAN]))]),
        ["from_dh", "row 1", "inertia", "finite"],
    ),
    "dh negative mass": (lambda: models.from_dh([dict(mass=-3.0)]), ["link 'link1'", "mass", "-3"]),
    "dh bad limits": (
        lambda: models.from_dh([dict(), dict(limits=JointLimits(2.0, 1.0))]),
        ["joint 'joint2'", "lower > upper"],
    ),
    "dh nan gravity": (
        lambda: models.from_dh([dict(a=1.0)], gravity=(0, NAN, 0)),
        ["gravity", "finite"],
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_invalid_description_raises_value_error_naming_field(case):
    make, patterns = CASES[case]
    with pytest.raises(ValueError) as info:
        make()
    msg = str(info.value)
    for pat in patterns:
        assert re.search(pat, msg), f"{case}: {pat!r} not in message {msg!r}"


def test_valid_edge_cases_are_accepted():
    """The rules are not stricter than physics: these are all valid."""
    Link("point", 1.0)  # point mass, zero inertia
    Link("rod", 1.0, inertia=np.diag([0.0, 0.5, 0.5]))  # slender rod: a + b = c exactly
    Link("massless", 0.0)
    Link("tiny", 1e-3, inertia=np.diag([1e-9, 1e-9, 2e-9]))  # small but valid
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    Link("rotated", 1.0, inertia=R @ GOOD_I @ R.T)
    j = Joint("rounded", axis=(0.0, 0.7071, 0.7071))  # rounded URDF axis, normalised
    np.testing.assert_allclose(np.linalg.norm(j.axis), 1.0, rtol=1e-15)
    # infinite bounds mean "unlimited" and are stored as None
    j = Joint("free", limits=JointLimits(-INF, INF, INF, INF))
    assert j.limits == JointLimits()
    assert Joint("a", limits=JointLimits(-INF)).limits.lower is None
    r = models.planar_2r()
    assert np.all(np.isinf(r.limits.q_lower)) and np.all(np.isinf(r.limits.velocity))


def test_descriptions_are_immutable():
    r = models.planar_2r()
    with pytest.raises(AttributeError):
        r.name = "other"  # type: ignore[misc]
    with pytest.raises(ValueError):
        r.gravity[1] = 0.0
    with pytest.raises(ValueError):
        r.links[0].com[0] = 5.0
