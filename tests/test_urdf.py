"""URDF import: safe parsing, chain selection, fixed-joint merging and clear errors."""

from __future__ import annotations

import numpy as np
import pytest

import models
from models.spatial import rpy_to_matrix
from tests import robots

INERTIAL = (
    '<inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="{m}"/>'
    '<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
)


def _link(name, m=1.0, ixx=0.01, inertial=True):
    body = INERTIAL.format(m=m, ixx=ixx) if inertial else ""
    return f'<link name="{name}">{body}</link>'


def _joint(name, parent, child, type="revolute", extra=""):
    limit = '<limit lower="-1" upper="1" velocity="2" effort="10"/>' if type != "fixed" else ""
    return (
        f'<joint name="{name}" type="{type}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 1 0"/>{limit}{extra}</joint>'
    )


def _urdf(*parts, name="test"):
    return f'<?xml version="1.0"?><robot name="{name}">{"".join(parts)}</robot>'


def _two_link(j2_type="revolute", j2_extra="", m2=1.0, ixx2=0.01):
    return _urdf(
        _link("base"),
        _link("l1"),
        _link("l2", m=m2, ixx=ixx2),
        _joint("j1", "base", "l1"),
        _joint("j2", "l1", "l2", j2_type, j2_extra),
    )


# ---------------------------------------------------------------------------- happy paths
def test_string_and_file_give_the_same_robot(tmp_path):
    text = _two_link()
    f = tmp_path / "r.urdf"
    f.write_text(text)
    a, b = models.from_urdf(text), models.from_urdf(f)
    assert a.digest() == b.digest()
    assert a.joint_names == ["j1", "j2"]
    assert a.limits.q_lower.tolist() == [-1, -1] and a.limits.velocity.tolist() == [2, 2]
    assert b.source == str(f.resolve())


def test_continuous_is_revolute_without_position_limits_and_dynamics_read():
    r = models.from_urdf(
        _two_link("continuous", '<dynamics damping="0.5" friction="0.25"/>'),
    )
    j = r.joints[1]
    assert j.type == "revolute"
    assert j.limits.lower is None and j.limits.upper is None
    assert j.limits.velocity == 2 and j.limits.effort == 10
    assert (j.viscous, j.coulomb) == (0.5, 0.25)


def test_link_without_inertial_is_massless():
    text = _urdf(
        _link("base"),
        _link("l1", inertial=False),
        _link("l2"),
        _joint("j1", "base", "l1"),
        _joint("j2", "l1", "l2"),
    )
    r = models.from_urdf(text)
    assert r.links[0].mass == 0.0 and not np.any(r.links[0].inertia)


def test_fixed_children_merge_exactly_two_point_masses():
    """Two 1 kg point masses 0.2 m apart merge into 2 kg at the midpoint, I = 2·m·0.1²."""
    pm = '<inertial><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>'
    text = _urdf(
        _link("base"),
        f'<link name="l1">{pm}</link>',
        f'<link name="l1b">{pm}</link>',
        _joint("j1", "base", "l1"),
        '<joint name="f" type="fixed"><parent link="l1"/><child link="l1b"/>'
        '<origin xyz="0.2 0 0" rpy="0.3 0.2 0.1"/></joint>',
    )
    lk = models.from_urdf(text).links[0]
    assert lk.mass == 2.0
    np.testing.assert_allclose(lk.com, [0.1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(lk.inertia, np.diag([0, 0.02, 0.02]), atol=1e-15)


def test_inertial_origin_rotation_is_applied():
    text = _urdf(
        _link("base"),
        '<link name="l1"><inertial><origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>'
        '<mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.25"/>'
        "</inertial></link>",
        _joint("j1", "base", "l1"),
    )
    np.testing.assert_allclose(
        models.from_urdf(text).links[0].inertia, np.diag([0.2, 0.1, 0.25]), atol=1e-15
    )


def test_fixed_joints_fold_into_origins_and_tool_frame():
    text = _urdf(
        _link("world", inertial=False),
        _link("base"),
        _link("l1"),
        _link("mid", m=0.5),
        _link("l2"),
        _link("tool", inertial=False),
        '<joint name="w" type="fixed"><parent link="world"/><child link="base"/>'
        '<origin xyz="0 0 1" rpy="0 0 0.5"/></joint>',
        _joint("j1", "base", "l1"),
        '<joint name="m" type="fixed"><parent link="l1"/><child link="mid"/>'
        '<origin xyz="0.3 0 0" rpy="0.1 0 0"/></joint>',
        _joint("j2", "mid", "l2"),
        '<joint name="t" type="fixed"><parent link="l2"/><child link="tool"/>'
        '<origin xyz="0 0 0.1" rpy="0 0.2 0"/></joint>',
    )
    r = models.from_urdf(text, tip="tool")
    j1, j2 = r.joints
    np.testing.assert_allclose(j1.origin_xyz, [0, 0, 1.5], atol=1e-15)
    np.testing.assert_allclose(rpy_to_matrix(j1.origin_rpy), rpy_to_matrix([0, 0, 0.5]), atol=1e-15)
    np.testing.assert_allclose(
        j2.origin_xyz, [0.3, 0, 0] + rpy_to_matrix([0.1, 0, 0]) @ [0, 0, 0.5]
    )
    np.testing.assert_allclose(r.tool_xyz, [0, 0, 0.1])
    np.testing.assert_allclose(r.tool_rpy, [0, 0.2, 0], atol=1e-15)
    assert r.links[0].mass == 1.5  # 'mid' merged into l1; 'base' is the fixed world
    assert r.total_mass == 2.5
    assert models.from_urdf(text).tool_xyz.tolist() == [0, 0, 0]  # default tool = last link


def test_panda_keeps_hand_and_finger_masses_and_reads_limits():
    r, path = robots.panda()
    assert r.n_dof == 7
    text = path.read_text()
    import xml.etree.ElementTree as ET

    masses = {
        lk.get("name"): float(lk.find("inertial/mass").get("value"))
        for lk in ET.fromstring(text).findall("link")
        if lk.find("inertial") is not None
    }
    assert r.total_mass == pytest.approx(sum(masses.values()) - masses["panda_link0"], abs=1e-12)
    assert r.links[-1].mass == pytest.approx(
        masses["panda_link7"] + masses["panda_hand"] + 2 * masses["panda_leftfinger"]
    )
    assert r.joints[0].limits.upper == 2.8973 and r.joints[3].limits.upper == -0.0698
    assert r.limits.effort[0] == 87.0 and r.limits.velocity[6] == 2.61
    assert r.joints[0].viscous == 0.003
    np.testing.assert_allclose(r.tool_xyz, [0, 0, 0.107 + 0.1034])


def test_locked_joint_value_moves_the_locked_body():
    _, path = robots.panda()
    a = models.from_urdf(path, locked=robots.PANDA_LOCKED)
    b = models.from_urdf(path, locked={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04})
    assert a.links[-1].mass == b.links[-1].mass
    # fingers move symmetrically apart: the com stays, the inertia grows
    np.testing.assert_allclose(a.links[-1].com, b.links[-1].com, atol=1e-15)
    assert np.trace(b.links[-1].inertia) > np.trace(a.links[-1].inertia)


# ---------------------------------------------------------------------------- errors
BOMB = """<?xml version="1.0"?>
<!DOCTYPE lolz [
 <!ENTITY lol "lol">
 <!ENTITY lol1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol2 "&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;&lol1;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol4 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
 <!ENTITY lol5 "&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;&lol4;">
 <!ENTITY lol6 "&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;&lol5;">
 <!ENTITY lol7 "&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;&lol6;">
 <!ENTITY lol8 "&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;&lol7;">
 <!ENTITY lol9 "&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;&lol8;">
]>
<robot name="&lol9;"><link name="a"/></robot>"""


def test_xml_bomb_rejected_quickly(tmp_path):
    f = tmp_path / "bomb.urdf"
    f.write_text(BOMB)
    for src in (BOMB, f):
        with pytest.raises(ValueError, match="entity"):
            models.from_urdf(src)


def test_external_entity_rejected():
    text = (
        '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
        '<robot name="&x;"><link name="a"/></robot>'
    )
    with pytest.raises(ValueError, match="entity"):
        models.from_urdf(text)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.urdf"):
        models.from_urdf(tmp_path / "nope.urdf")


def test_malformed_document():
    with pytest.raises(ValueError, match="malformed XML"):
        models.from_urdf('<robot name="x"><link name="a"></robot>')
    with pytest.raises(ValueError, match="root element must be <robot>"):
        models.from_urdf('<xacro name="x"/>')
    with pytest.raises(ValueError, match="invalid URDF"):
        models.from_urdf('<robot name="x"><joint name="j" type="revolute"/></robot>')


def test_floating_joint_rejected():
    with pytest.raises(ValueError, match="joint 'j2' is floating"):
        models.from_urdf(_two_link("floating"))
    with pytest.raises(ValueError, match="joint 'j2' is planar"):
        models.from_urdf(_two_link("planar"))


def test_mimic_joint_rejected():
    with pytest.raises(ValueError, match="joint 'j2' mimics joint 'j1'"):
        models.from_urdf(_two_link(j2_extra='<mimic joint="j1"/>'))


def test_negative_mass_rejected():
    with pytest.raises(ValueError, match="link 'l2'.*mass must be >= 0"):
        models.from_urdf(_two_link(m2=-1.0))


def test_non_pd_inertia_rejected():
    with pytest.raises(ValueError, match="link 'l2'.*positive semi-definite"):
        models.from_urdf(_two_link(ixx2=-0.5))


def test_inertial_without_inertia_rejected():
    text = _two_link().replace(
        '<link name="l2">' + INERTIAL.format(m=1.0, ixx=0.01),
        '<link name="l2"><inertial><mass value="1"/></inertial>',
    )
    with pytest.raises(ValueError, match="link 'l2': invalid <inertial>: missing <inertia>"):
        models.from_urdf(text)


def test_branching_tree_without_tip_lists_leaves():
    text = _urdf(
        _link("base"),
        _link("a"),
        _link("b"),
        _joint("ja", "base", "a"),
        _joint("jb", "base", "b"),
    )
    with pytest.raises(ValueError, match=r"branches.*\['a', 'b'\]"):
        models.from_urdf(text)
    assert models.from_urdf(text, tip="b").joint_names == ["jb"]  # off-base branch is world


def test_moving_branch_off_the_chain_must_be_locked():
    _, path = robots.panda()
    with pytest.raises(ValueError, match="'panda_finger_joint1' branches off the chain"):
        models.from_urdf(path, tip="panda_hand")


def test_unknown_locked_joint_named():
    with pytest.raises(ValueError, match="locked joint 'jX' does not exist"):
        models.from_urdf(_two_link(), locked={"jX": 0.0})


def test_locked_value_checked():
    with pytest.raises(ValueError, match=r"locked\['j2'\] = 3 is outside"):
        models.from_urdf(_two_link(), locked={"j2": 3.0})
    r = models.from_urdf(_two_link(), locked={"j2": 0.5})
    assert r.joint_names == ["j1"] and r.links[0].mass == 2.0


def test_unknown_tip_and_base_named():
    with pytest.raises(ValueError, match="tip link 'nope' does not exist"):
        models.from_urdf(_two_link(), tip="nope")
    with pytest.raises(ValueError, match="base link 'nope' does not exist"):
        models.from_urdf(_two_link(), base="nope")


def test_axis_is_normalised():
    r = models.from_urdf(_two_link().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 2 0"/>'))
    assert r.joints[0].axis.tolist() == [0.0, 1.0, 0.0]
    with pytest.raises(ValueError, match="joint 'j1': axis must be non-zero"):
        models.from_urdf(_two_link().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', 1))


def test_base_selects_a_sub_chain():
    r = models.from_urdf(_two_link(), base="l1")
    assert r.joint_names == ["j2"] and [lk.name for lk in r.links] == ["l2"]


def test_tip_inside_the_chain_needs_the_rest_locked():
    _, path = robots.panda()
    with pytest.raises(ValueError, match="'panda_joint6' branches off the chain"):
        models.from_urdf(path, tip="panda_link5", locked=robots.PANDA_LOCKED)
    locked = {**robots.PANDA_LOCKED, "panda_joint6": 1.0, "panda_joint7": 0.0}
    r = models.from_urdf(path, tip="panda_link5", locked=locked)
    assert r.n_dof == 5
    assert r.total_mass == pytest.approx(robots.panda()[0].total_mass)


# -------------------- bad inputs: an error that names the field, the value and the rule
def _example_ur5():
    """The repository's examples/robots/ur5_robot.urdf (not example-robot-data's)."""
    from pathlib import Path

    return Path(__file__).resolve().parents[1] / "examples" / "robots" / "ur5_robot.urdf"


def test_from_urdf_locked_must_be_a_dict():
    with pytest.raises(ValueError, match=r"from_urdf: locked must be a dict .*got list"):
        models.from_urdf(_example_ur5(), locked=["shoulder_pan_joint"])


def test_from_urdf_empty_string():
    with pytest.raises(ValueError, match=r"from_urdf: path_or_string is empty"):
        models.from_urdf("  ")


def test_friction_false_zeroes_friction_and_keeps_the_rigid_body():
    text = _two_link("continuous", '<dynamics damping="0.5" friction="0.25"/>')
    with_f = models.from_urdf(text)
    without = models.from_urdf(text, friction=False)
    assert [(j.viscous, j.coulomb) for j in without.joints] == [(0.0, 0.0), (0.0, 0.0)]
    assert without.digest() == with_f.with_joint_values(viscous=0.0, coulomb=0.0).digest()
    # the rigid-body dynamics are unchanged: friction was the only difference
    q, qd, qdd = [0.3, -0.4], [0.5, -1.0], [0.2, 0.1]
    a, b = models.derive(with_f), models.derive(without)
    np.testing.assert_allclose(a.mass_matrix(q), b.mass_matrix(q), rtol=0, atol=1e-15)
    tau_f = a.inverse_dynamics(q, qd, qdd) - b.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(tau_f, [0.0, 0.5 * -1.0 + 0.25 * np.tanh(-1.0 / 0.01)], atol=1e-12)


def test_friction_must_be_a_bool():
    with pytest.raises(ValueError, match="friction"):
        models.from_urdf(_two_link(), friction="no")


def test_a_mimic_joint_locks_with_the_joint_it_mimics():
    """Issue 19: Panda's panda_finger_joint2 mimics panda_finger_joint1; locking the first
    locks the second at multiplier·value + offset, as a real gripper moves."""
    from tests.robots import urdf_path

    p = urdf_path("panda")
    one = models.from_urdf(p, tip="panda_hand", locked={"panda_finger_joint1": 0.03})
    both = models.from_urdf(
        p, tip="panda_hand", locked={"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03}
    )
    other = models.from_urdf(
        p, tip="panda_hand", locked={"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.0}
    )
    assert one.n_dof == 7
    q = np.linspace(-0.5, 0.5, 7)
    M1, M2, M3 = (models.derive(r).mass_matrix(q) for r in (one, both, other))
    np.testing.assert_allclose(M1, M2, rtol=0, atol=1e-14)
    assert np.abs(M1 - M3).max() > 1e-6  # the mimic's value matters, and was followed


def test_every_joint_off_the_chain_is_named_in_one_message():
    from tests.robots import urdf_path

    with pytest.raises(models.InputError) as e:
        models.from_urdf(urdf_path("panda"), tip="panda_hand")
    msg = str(e.value)
    assert "'panda_finger_joint1' branches off the chain at link 'panda_hand'" in msg
    assert "and so does 'panda_finger_joint2' (at link 'panda_hand')" in msg
    assert "locked={'panda_finger_joint1': value, 'panda_finger_joint2': value}" in msg
    assert e.value.value == ["panda_finger_joint1", "panda_finger_joint2"]
