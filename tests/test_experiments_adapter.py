"""The one spec → objects adapter: robots from a model section, cached by content."""

import models.urdf as URDF
from ocp.experiments import adapter
from tests.robots import urdf_path


def test_joint_types_parse_a_urdf_once_and_follow_its_content(tmp_path, monkeypatch):
    # (moved from the plotting test: plotting no longer reads URDFs, the adapter does)
    copy = tmp_path / "ur5.urdf"
    # unique content: the cache is keyed by content, and other tests load the same UR5
    copy.write_text(urdf_path("ur5").read_text() + f"<!-- {tmp_path} -->\n")
    model = {"urdf": str(copy), "tip": "tool0", "locked": {"elbow_joint": 0.0}}
    calls = []
    parse = URDF._parse_safely
    monkeypatch.setattr(URDF, "_parse_safely", lambda *a, **k: calls.append(a) or parse(*a, **k))
    for _ in range(3):
        types = adapter.joint_types(model)
        assert types["elbow_joint"] == "revolute"  # a locked joint keeps its type
    assert len(calls) == 1  # parsed once, then cached
    copy.write_text(
        copy.read_text().replace(
            'name="elbow_joint" type="revolute"', 'name="elbow_joint" type="prismatic"'
        )
    )
    assert adapter.joint_types(model)["elbow_joint"] == "prismatic" and len(calls) == 2
    assert adapter.joint_types({"builtin": "cart_pole"}) == {
        "cart": "prismatic",
        "pole": "revolute",
    }
