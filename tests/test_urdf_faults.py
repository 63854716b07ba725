"""Hostile or broken URDF and DH input: clean InputErrors, quick, and quiet."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import models
from models.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
INERTIA = 'ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"'
LIMIT = 'lower="-1" upper="1" effort="10" velocity="2"'


def _arm(limit=LIMIT, inertia=INERTIA, extra=""):
    return (
        f'<robot name="t">{extra}<link name="base"/>'
        f'<link name="l1"><inertial><mass value="1"/><inertia {inertia}/></inertial></link>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
        f'<axis xyz="0 0 1"/><limit {limit}/></joint></robot>'
    )


# ------------------------------------------------------------------ item 8: NaN limits
@pytest.mark.parametrize("key", ["effort", "velocity"])
def test_nan_rate_limit_rejected_naming_the_joint(key):
    limit = LIMIT.replace(f'{key}="', f'{key}="nan" x="')
    with pytest.raises(InputError) as e:
        models.from_urdf(_arm(limit=limit))
    assert "joint 'j1'" in str(e.value) and key in str(e.value) and "nan" in str(e.value)
    assert e.value.field == f"from_urdf: joint 'j1': limit {key}"
    assert e.value.rule and "NaN" in e.value.rule


# ------------------------------------------------------------------ item 13: smaller ones
def test_limit_message_names_from_urdf_once():
    with pytest.raises(InputError) as e:
        models.from_urdf(_arm(limit=LIMIT.replace('velocity="2"', 'velocity="-1"')))
    assert str(e.value).count("from_urdf:") == 1, str(e.value)
    assert e.value.field.count("from_urdf:") == 1


def test_infinite_inertia_is_a_clean_error():
    inertia = INERTIA.replace('ixx="0.1"', 'ixx="inf"')
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would fail here
        with pytest.raises(InputError) as e:
            models.from_urdf(_arm(inertia=inertia))
    assert "link 'l1'" in str(e.value) and "inf" in str(e.value)
    assert "nan" not in str(e.value).lower()
    assert e.value.rule == "must be finite"


def test_directory_is_not_a_urdf_file(tmp_path):
    with pytest.raises(InputError, match="is a directory") as e:
        models.from_urdf(tmp_path)
    assert "not found" not in str(e.value)


def test_device_is_not_a_urdf_file():
    with pytest.raises(InputError, match="not a regular file") as e:
        models.from_urdf("/dev/zero")
    assert "not found" not in str(e.value)


@pytest.mark.parametrize("bad", ["1", True, b"1"])
def test_dh_numbers_must_be_real_numbers(bad):
    with pytest.raises(InputError) as e:
        models.from_dh([{"a": 1.0, "mass": bad}])
    assert e.value.field == "from_dh: row 1: mass" and e.value.value == bad
    assert e.value.rule == "must be a number"
    with pytest.raises(InputError, match="row 1: a"):
        models.from_dh([{"a": bad}])
    with pytest.raises(InputError, match="must be a number"):
        models.Link("l", mass=bad)


# ------------------------------------------------------------------ item 5: large URDFs
def test_parser_chatter_is_silenced_in_its_own_namespace():
    text = _arm(extra='<material name="m"/>' * 50 + "<unknown_tag/>")
    code = f"import models; models.from_urdf({text!r})"
    r = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
    )
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""


def test_64_mib_of_materials_is_refused_within_seconds(tmp_path, monkeypatch):
    """Counted, not timed: the parse stops at the element after the limit, before
    urdf_parser_py (whose work grew with every element: 112 s for 6 MB) sees any of it."""
    from urdf_parser_py import urdf as U

    from models import urdf

    read = []
    from_xml = U.URDF.from_xml
    monkeypatch.setattr(U.URDF, "from_xml", lambda *a, **k: read.append(1) or from_xml(*a, **k))
    f = tmp_path / "big.urdf"
    one = b'<material name="m"/>'
    head, tail = _arm().split("</robot>")[0].encode(), b"</robot>"
    n = (64 * 1024 * 1024 - len(head) - len(tail)) // len(one)
    f.write_bytes(head + one * n + tail)
    with pytest.raises(InputError, match="elements") as e:
        models.from_urdf(f)
    assert e.value.rule.startswith("at most")
    assert e.value.value == urdf._MAX_ELEMENTS + 1 < n  # refused at the first one too many
    assert read == []


def _chain(n):
    links = "".join(
        f'<link name="l{i}"><inertial><mass value="1"/><inertia {INERTIA}/></inertial>'
        '<visual><geometry><box size="1 1 1"/></geometry><material name="m"/></visual>'
        "</link>"
        for i in range(n + 1)
    )
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/>'
        f'<child link="l{i + 1}"/><axis xyz="0 0 1"/><limit {LIMIT}/></joint>'
        for i in range(n)
    )
    materials = '<material name="m"/>' * n
    return f'<robot name="c">{materials}{links}{joints}</robot>'


def test_load_work_is_linear_in_the_chain_length(monkeypatch):
    """Counted, not timed: the chain walks and what urdf_parser_py reads grow like n."""
    from urdf_parser_py import urdf as U

    from models import urdf

    walked, read = [], []
    path, from_xml = urdf._Tree.path, U.URDF.from_xml

    def counted_path(self, base, tip):
        out = path(self, base, tip)
        walked.append(len(out))
        return out

    def counted_from_xml(node, *a, **k):
        read.append(sum(1 for _ in node.iter()))
        return from_xml(node, *a, **k)

    monkeypatch.setattr(urdf._Tree, "path", counted_path)
    monkeypatch.setattr(U.URDF, "from_xml", counted_from_xml)
    for n in (100, 800):
        walked.clear()
        read.clear()
        assert models.from_urdf(_chain(n)).n_dof == n
        assert sum(walked) <= 3 * n, (n, sum(walked))
        assert read == [1 + (n + 1) * 4 + n * 5], (n, read)  # robot, links, joints
