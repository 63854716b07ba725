"""ocp.plotting: figures inspected through their artists (legend texts, labels, line data)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.transforms import Bbox

import models
import ocp
from ocp import plotting
from ocp.experiments.schema import SCHEMA, _Check
from tests.robots import panda, ur5


# ---------------------------------------------------------------------------- helpers
def _traj(robot, n_samples=60, amplitude=1.0, duration=1.5):
    """A smooth motion of every joint (no solve needed), with τ and the terms."""
    n = robot.n_dof
    t = np.linspace(0.0, duration, n_samples)
    phase = np.linspace(0.0, 1.0, n)
    q = amplitude * np.sin(2 * np.pi * (t[:, None] / duration + phase))
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    tau = 3.0 * q
    extra = {"tau_inertial": 2.0 * q, "tau_gravity": q}
    return ocp.Trajectory(
        t,
        q,
        qd,
        qdd,
        tau,
        joint_names=robot.joint_names,
        joint_units=ocp.trajectory.joint_units_of(robot),
        extra=extra,
        meta={"model": robot.name, "source": "test"},
    )


def _legend_texts(fig):
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def _dashed(ax):
    """(y, rgba) of the horizontal dashed limit lines of ``ax``."""
    out = []
    for ln in ax.get_lines():
        if ln.get_linestyle() not in ("-", "None", "") and len(ln.get_ydata()) == 2:
            y0, y1 = ln.get_ydata()
            if y0 == y1:
                out.append((float(y0), to_rgba(ln.get_color())))
    return out


def _data_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


def _assert_legend_outside_data(fig):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    assert fig.legends, "the figure has no legend"
    for leg in fig.legends:
        lb = leg.get_window_extent(r)
        assert lb.x0 >= -1 and lb.y0 >= -1, "legend leaves the figure"
        assert lb.x1 <= fig.bbox.x1 + 1 and lb.y1 <= fig.bbox.y1 + 1, "legend leaves the figure"
        for ax in _data_axes(fig):
            ab = ax.get_window_extent(r)
            inter = Bbox.intersection(lb, ab)
            assert inter is None or inter.width * inter.height < 1.0, "legend covers an axes"
    # titles and axis labels stay inside the figure and off the legend
    texts = [t for t in fig.texts if t.get_text()]
    if fig._suptitle is not None:
        texts.append(fig._suptitle)
    for ax in _data_axes(fig):
        texts += [ax.xaxis.label, ax.yaxis.label, ax.title]
    for t in texts:
        if not t.get_text():
            continue
        b = t.get_window_extent(r)
        assert b.x0 >= -1 and b.x1 <= fig.bbox.x1 + 1, f"{t.get_text()!r} leaves the figure"
        assert b.y0 >= -1 and b.y1 <= fig.bbox.y1 + 1, f"{t.get_text()!r} leaves the figure"
        for leg in fig.legends:
            inter = Bbox.intersection(b, leg.get_window_extent(r))
            assert inter is None or inter.width * inter.height < 1.0, (
                f"{t.get_text()!r} overlaps the legend"
            )


@pytest.fixture(scope="module")
def panda_robot():
    return panda()[0]


@pytest.fixture(scope="module")
def ur5_robot():
    return ur5()[0]


# ---------------------------------------------------------------------------- 1. sweeps
def _objective_rows():
    rows = []
    for obj, scale in (("torque", 10.0), ("acceleration", 3.0)):
        for T in (2.0, 1.0, 1.5):
            rows.append(
                {"task.solve.objective": obj, "task.solve.T": T, "status": "ok", "cost": scale / T}
            )
    return rows


def test_sweep_string_parameter_groups_lines_over_the_numeric_one():
    fig = plotting.plot_sweep(_objective_rows(), ["task.solve.objective", "task.solve.T"])
    ax = fig.axes[0]
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata())]
    assert len(lines) == 2  # one line per objective, not one zig-zag through both
    for ln, scale in zip(lines, (10.0, 3.0)):
        np.testing.assert_allclose(ln.get_xdata(), [1.0, 1.5, 2.0])
        np.testing.assert_allclose(ln.get_ydata(), scale / np.array([1.0, 1.5, 2.0]))
    assert ax.get_xlabel() == "task.solve.T [s]"
    assert _legend_texts(fig) == [
        "task.solve.objective = torque",
        "task.solve.objective = acceleration",
    ]


def test_sweep_numeric_groups_in_numeric_order_with_units():
    rows = [
        {"model.payload_mass": m, "task.solve.T": T, "status": "ok", "cost": m + T}
        for T in (2.0, 10.0, 1.0)
        for m in (0.0, 1.0)
    ]
    fig = plotting.plot_sweep(rows, ["model.payload_mass", "task.solve.T"])
    assert _legend_texts(fig) == [
        "task.solve.T = 1.0 s",
        "task.solve.T = 2.0 s",
        "task.solve.T = 10.0 s",
    ]
    assert fig.axes[0].get_xlabel() == "model.payload_mass [kg]"


def test_sweep_vector_parameter_is_categorical_text():
    qTs = [[0.0, 0.0], [0.0, 0.5], [-0.0, 1.0], [0.3, 1.0]]
    rows = [{"task.solve.qT": q, "status": "ok", "cost": float(i)} for i, q in enumerate(qTs)]
    fig = plotting.plot_sweep(rows, "task.solve.qT", joint_units=["rad", "rad"])
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == [
        "[0.0, 0.0]",
        "[0.0, 0.5]",
        "[0.0, 1.0]",
        "[0.3, 1.0]",
    ]
    (ln,) = [ln for ln in ax.get_lines() if len(ln.get_xdata())]
    np.testing.assert_allclose(ln.get_xdata(), [0, 1, 2, 3])
    np.testing.assert_allclose(ln.get_ydata(), [0, 1, 2, 3])
    assert ax.get_xlabel() == "task.solve.qT [rad]"


def _grid_rows(**values):
    """One ok row per combination of ``values`` (key -> list), cost a product of them."""
    import itertools

    keys = list(values)
    rows = []
    for combo in itertools.product(*values.values()):
        d = dict(zip(keys, combo))
        cost = 1.0 + sum(
            i * (v if isinstance(v, (int, float)) else 0.5) for i, v in enumerate(combo)
        )
        rows.append({**d, "status": "ok", "cost": cost})
    return rows


def _lines(ax):
    return [ln for ln in ax.get_lines() if len(ln.get_xdata()) and ln.get_marker() != "x"]


def test_sweep_of_three_keys_has_one_line_per_combination_of_the_others():
    rows = _grid_rows(
        **{
            "task.solve.qT.1": [0.0, 0.5, 1.0],
            "model.params.m2": [1, 1.5, 2.5],
            "task.solve.T": [1.5, 2.0, 2.5],
        }
    )
    fig = plotting.plot_sweep(
        rows, ["task.solve.qT.1", "model.params.m2", "task.solve.T"], joint_units=["rad", "rad"]
    )
    (ax,) = _data_axes(fig)
    assert ax.get_xlabel() == "task.solve.qT.1 [rad]"
    lines = _lines(ax)
    assert len(lines) == 9
    for ln in lines:
        np.testing.assert_allclose(ln.get_xdata(), [0.0, 0.5, 1.0])
    texts = _legend_texts(fig)
    assert len(texts) == 9
    assert texts[0] == "model.params.m2 = 1 kg, task.solve.T = 1.5 s"
    assert texts[4] == "model.params.m2 = 1.5 kg, task.solve.T = 2.0 s"
    assert texts[8] == "model.params.m2 = 2.5 kg, task.solve.T = 2.5 s"
    assert not [t for t in ax.get_xticklabels() if "\n" in t.get_text()]  # no per-case ticks
    _assert_legend_outside_data(fig)
    # a list of cases: x is the first numeric key, the groups the others' combinations
    cases = [
        {"task.solve.N": 10, "task.solve.T": 1.5, "task.solve.method": "radau", "cost": 4.0},
        {"task.solve.N": 12, "task.solve.T": 1.5, "task.solve.method": "radau", "cost": 3.0},
        {"task.solve.N": 10, "task.solve.T": 2.0, "task.solve.method": "trapezoidal", "cost": 2.0},
    ]
    for r in cases:
        r["status"] = "ok"
    fig = plotting.plot_sweep(cases, ["task.solve.N", "task.solve.T", "task.solve.method"])
    assert fig.axes[0].get_xlabel() == "task.solve.N"
    assert _legend_texts(fig) == [
        "task.solve.T = 1.5 s, task.solve.method = radau",
        "task.solve.T = 2.0 s, task.solve.method = trapezoidal",
    ]
    assert [list(ln.get_xdata()) for ln in _lines(fig.axes[0])] == [[10, 12], [10]]


def test_sweep_legend_entries_wrap_one_key_a_line_outside_the_data():
    rows = _grid_rows(
        **{
            "model.locked.elbow_joint": [-0.5, 0.5],
            "model.viscous.wrist_1_joint": [0.0, 1.0],
            "task.feedforward.qT.0": [-0.5, 0.5],
        }
    )
    fig = plotting.plot_sweep(rows, list(rows[0])[:3], joint_units=["rad"] * 5)
    texts = _legend_texts(fig)
    assert (
        texts[0] == "model.viscous.wrist_1_joint = 0.0 N·m·s/rad\ntask.feedforward.qT.0 = -0.5 rad"
    )
    assert all(t.count("\n") == 1 for t in texts)  # all alike: one key a line
    fig.canvas.draw()
    (leg,) = fig.legends
    assert leg.get_window_extent().width / fig.dpi < 4.0
    _assert_legend_outside_data(fig)


def test_sweep_with_many_groups_draws_one_panel_per_value_of_a_key():
    keys = {
        "task.solve.qT.1": [0.0, 0.5, 1.0],
        "model.params.m2": [1, 1.5, 2.5],
        "task.solve.T": [1.5, 2.0, 2.5, 3.0],
        "task.solve.method": ["radau", "trapezoidal"],
    }
    rows = _grid_rows(**keys)
    rows[0].update(status="failed", cost=None)
    fig = plotting.plot_sweep(rows, list(keys), joint_units=["rad", "rad"])
    panels = _data_axes(fig)
    assert [ax.get_title() for ax in panels] == [
        f"task.solve.T = {T} s" for T in keys["task.solve.T"]
    ]
    assert all(len(_lines(ax)) == 6 for ax in panels)  # m2 × method, at most MAX_LINES a panel
    assert len({ax.get_ylim() for ax in panels}) == 1  # shared y: panels compare
    texts = _legend_texts(fig)
    assert texts[:2] == [
        "model.params.m2 = 1 kg\ntask.solve.method = radau",
        "model.params.m2 = 1 kg\ntask.solve.method = trapezoidal",
    ]
    assert len(texts) == 7 and texts[-1] == "failed (1)"
    assert {ax.get_xlabel() for ax in panels} <= {"task.solve.qT.1 [rad]", ""}
    _assert_legend_outside_data(fig)
    # two numeric keys: the one with more values goes on x when that leaves few lines
    rows = _grid_rows(**{"task.solve.T": [1.0, 2.0, 3.0], "model.params.l1": list(range(15))})
    fig = plotting.plot_sweep(rows, ["task.solve.T", "model.params.l1"])
    (ax,) = _data_axes(fig)
    assert ax.get_xlabel() == "model.params.l1 [m]" and len(_lines(ax)) == 3


def _assert_ticks_apart(fig):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in _data_axes(fig):
        boxes = sorted(
            (t.get_window_extent(r) for t in ax.get_xticklabels() if t.get_text()),
            key=lambda b: b.x0,
        )
        assert boxes, "no tick labels"
        for a, b in zip(boxes, boxes[1:]):
            assert a.x1 <= b.x0, "x tick labels overlap"
        for b in boxes:
            assert b.x0 >= 0 and b.x1 <= fig.bbox.x1 and b.y0 >= 0, "a tick label leaves the figure"


@pytest.mark.parametrize(
    "values",
    [
        [[0.1 * i, -0.35 * i, 0.123 * i] for i in range(12)],  # vectors: would rotate 30°
        [f"variant_{i}_with_a_long_name" for i in range(5)],  # wraps
        [{"torque": 1.0 * i, "acceleration": 0.5, "jerk": 0.01 * i} for i in range(60)],
        ["torque", "acceleration", "jerk"],
    ],
)
def test_categorical_sweep_tick_labels_never_overlap(values):
    rows = [
        {"task.solve.objective": v, "status": "ok", "cost": float(i)} for i, v in enumerate(values)
    ]
    fig = plotting.plot_sweep(rows, "task.solve.objective")
    _assert_ticks_apart(fig)
    labelled = [t.get_text() for t in fig.axes[0].get_xticklabels() if t.get_text()]
    assert len(labelled) >= min(len(values), 10)
    # categorical keys only: x is the first, the others' combinations dodge side by side
    rows = [
        {"a.method": v, "a.objective": o, "a.grid": g, "status": "ok", "cost": 1.0}
        for v in values[:8]
        for o in ("torque", "jerk")
        for g in ("fine", "coarse")
    ]
    fig = plotting.plot_sweep(rows, ["a.method", "a.objective", "a.grid"])
    _assert_ticks_apart(fig)
    assert len(_lines(fig.axes[0])) == 4


def test_sweep_two_categorical_parameters_dodge_groups():
    rows = [
        {"task.solve.method": m, "task.solve.objective": o, "status": "ok", "cost": 1.0}
        for m in ("trapezoidal", "radau")
        for o in ("torque", "acceleration")
    ]
    ax = plotting.plot_sweep(rows, ["task.solve.method", "task.solve.objective"]).axes[0]
    xs = [tuple(ln.get_xdata()) for ln in ax.get_lines() if len(ln.get_xdata())]
    assert len(xs) == 2 and xs[0] != xs[1]  # the groups do not hide each other
    assert [t.get_text() for t in ax.get_xticklabels()] == ["trapezoidal", "radau"]


def test_sweep_y_label_is_generic_when_the_value_means_different_things():
    rows = _objective_rows()
    for r in rows:
        r["value_label"] = f"cost of {r['task.solve.objective']}"
    fig = plotting.plot_sweep(
        rows, ["task.solve.objective", "task.solve.T"], value_label="cost ∫ τᵀWτ dt"
    )
    assert fig.axes[0].get_ylabel() == "cost"
    assert _legend_texts(fig)[0] == "task.solve.objective = torque\n(cost of torque)"
    for r in rows:
        r["value_label"] = "cost [J]"
    assert plotting.plot_sweep(rows, "task.solve.T").axes[0].get_ylabel() == "cost [J]"


# ---------------------------------------------------------------------------- 2. failed cases
def test_sweep_failed_cases_sit_on_the_axes_bottom():
    rows = [{"task.solve.T": T, "status": "ok", "cost": 1.0 / T} for T in (1.0, 2.0, 4.0)]
    rows.append({"task.solve.T": 0.5, "status": "failed", "cost": None})
    rows.append({"task.solve.T": 0.7, "status": "failed", "cost": 1e6})  # a last iterate
    fig = plotting.plot_sweep(rows, "task.solve.T")
    ax = fig.axes[0]
    (fail,) = [ln for ln in ax.get_lines() if ln.get_marker() == "x" and len(ln.get_xdata())]
    np.testing.assert_allclose(sorted(fail.get_xdata()), [0.5, 0.7])
    # y in axes coordinates (a blended transform): at the bottom, whatever the cost was
    x0, y0 = fail.get_xdata()[0], fail.get_ydata()[0]
    for ylim in (ax.get_ylim(), (-100.0, 100.0)):  # stays at the bottom whatever the y range
        ax.set_ylim(*ylim)
        y_px = fail.get_transform().transform([[x0, y0]])[0, 1]
        assert y_px == pytest.approx(ax.transAxes.transform((0.0, y0))[1])
        assert y0 < 0.1
    ax.set_ylim(*ax.dataLim.intervaly)
    assert ax.get_ylim()[1] < 10.0  # the 1e6 of the failed case does not stretch the axis
    (ok,) = [ln for ln in ax.get_lines() if ln.get_marker() == "o"]
    np.testing.assert_allclose(ok.get_xdata(), [1.0, 2.0, 4.0])
    assert "failed (2)" in _legend_texts(fig)


def test_sweep_where_every_case_failed_still_draws():
    rows = [{"task.solve.T": T, "status": "failed", "cost": None} for T in (0.1, 0.2)]
    fig = plotting.plot_sweep(rows, "task.solve.T")
    assert _legend_texts(fig) == ["failed (2)"]
    assert "every case failed" in [t.get_text() for t in fig.axes[0].texts]


# ---------------------------------------------------------------------------- 3. units
#: Dimensionless fields: integers, and the residual tolerance (relative to the efforts).
COUNTS = {"seed", "N", "degree", "max_iter", "max_refinements", "tolerance"}
COUNTS |= {"gear_ratio", "efficiency", "back_efficiency"}  # a drive's ratios


def _numeric_leaves(node, path=()):
    for k, v in node.items():
        if isinstance(v, dict):
            yield from _numeric_leaves(v, (*path, k))
        elif isinstance(v, _Check) and ("number" in v.expected or "integer" in v.expected):
            yield ".".join((*path, k))


def test_every_numeric_spec_field_has_an_si_unit():
    leaves = list(_numeric_leaves(SCHEMA))
    assert "task.feedforward.v_max" in leaves and "task.simulate.controller.Kp" in leaves
    for dotted in leaves:
        if dotted.rsplit(".", 1)[-1] in COUNTS:
            assert plotting.parameter_unit(dotted) is None, dotted
        else:
            assert plotting.parameter_unit(dotted), f"{dotted} has no unit"


@pytest.mark.parametrize(
    "dotted, kw, unit",
    [
        ("task.feedforward.v_max", {"joint_units": ["rad"] * 6}, "rad/s"),
        ("task.simulate.reference.v_max", {"joint_units": ["m"]}, "m/s"),
        ("task.feedforward.a_max", {"joint_units": ["m", "rad"]}, "rad/s² or m/s²"),
        ("task.feedforward.j_max", {"joint_units": ["rad"]}, "rad/s³"),
        ("task.solve.limits.effort", {"joint_units": ["rad"]}, "N·m"),
        ("task.solve.qd0", {}, "rad/s or m/s"),
        ("task.simulate.duration", {}, "s"),
        ("task.solve.rate", {}, "Hz"),
        ("model.viscous", {"joint_units": ["rad"]}, "N·m·s/rad"),
        ("model.armature", {"joint_units": ["m"]}, "kg"),
        ("model.params.l1", {}, "m"),
        ("model.params.m_pole", {}, "kg"),
        ("model.params.n", {}, None),
        ("model.locked.panda_finger_joint1", {}, "rad or m"),
        ("task.feedforward.track.Kp", {}, "1/s²"),
        ("task.feedforward.track.Kd", {}, "1/s"),
        ("task.feedforward.track.payload_error", {}, "kg"),
        ("task.simulate.controller.Kp", {"joint_units": ["rad"], "spec": {}}, None),
        (
            "task.simulate.controller.Kp",
            {
                "joint_units": ["rad"],
                "spec": {"task": {"simulate": {"controller": {"type": "pd"}}}},
            },
            "N·m/rad",
        ),
        (
            "task.simulate.controller.Kd",
            {"spec": {"task": {"simulate": {"controller": {"type": "computed_torque"}}}}},
            "1/s",
        ),
        ("task.solve.N", {}, None),
        ("task.solve.method", {}, None),
        # entries of a field: list elements and table entries
        ("task.solve.qT.1", {"joint_units": ["m", "rad"]}, "rad"),
        ("task.solve.qT.0", {"joint_units": ["m", "rad"]}, "m"),
        ("task.feedforward.waypoints.0.1", {"joint_units": ["m", "rad"]}, "rad"),
        ("task.feedforward.waypoints.1", {"joint_units": ["m", "rad"]}, "rad or m"),
        ("task.feedforward.v_max.0", {"joint_units": ["rad"] * 6}, "rad/s"),
        ("model.viscous.joint1", {"joint_units": ["rad", "rad"]}, "N·m·s/rad"),
        ("model.params.masses.0", {}, "kg"),
        ("task.solve.objective.torque", {}, None),
        (
            "task.simulate.controller.Kd.1",
            {
                "joint_units": ["m", "rad"],
                "spec": {"task": {"simulate": {"controller": {"type": "pd"}}}},
            },
            "N·m·s/rad",
        ),
    ],
)
def test_parameter_units(dotted, kw, unit):
    got = plotting.parameter_unit(dotted, **kw)
    if dotted == "task.simulate.controller.Kp" and unit is None:  # law unknown: both
        assert got == "N·m/rad (PD) or 1/s² (computed torque)"
    else:
        assert got == unit
    label = plotting.parameter_label(dotted, **kw)
    assert label == (f"{dotted} [{got}]" if got else dotted)


def _joint_types(robot):
    """Joint name -> type of a robot's moving joints (what the caller passes as joint_types)."""
    return {j.name: j.type for j in robot.joints}


def test_locked_joint_units_follow_the_joints_type_in_the_urdf(tmp_path, monkeypatch):
    from tests.robots import urdf_path

    ur5_spec = {"model": {"urdf": str(urdf_path("ur5")), "tip": "tool0", "locked": {}}}
    ur5_types = _joint_types(models.from_urdf(urdf_path("ur5"), tip="tool0"))
    # the finger joints are off the tool chain: the chain to a finger has them
    panda_types = _joint_types(
        models.from_urdf(
            urdf_path("panda"), tip="panda_leftfinger", locked={"panda_finger_joint2": 0.0}
        )
    )
    unit = plotting.parameter_unit
    assert unit("model.locked.elbow_joint", joint_types=ur5_types) == "rad"  # revolute
    assert unit("model.locked.panda_finger_joint1", joint_types=panda_types) == "m"  # prismatic
    assert unit("model.locked.panda_joint7", joint_types={"panda_joint7": "revolute"}) == "rad"
    assert unit("model.locked.nope", joint_types=ur5_types) == "rad or m"  # unknown joint: both
    # without joint_types the spec's model is not read: the type is unknown, both units
    assert unit("model.locked.elbow_joint", spec=ur5_spec) == "rad or m"
    # per-joint tables of a mixed robot take the named joint's type, not all the units
    cart = _joint_types(models.cart_pole())
    assert unit("model.viscous.cart", joint_types=cart, joint_units=["m", "rad"]) == "N·s/m"
    assert unit("model.armature.pole", joint_types=cart, joint_units=["m", "rad"]) == "kg·m²"
    # the sweep plot and the case titles of a lock sweep (the reduced robot's joint_units)
    rows = [
        {"model.locked.elbow_joint": v, "status": "ok", "cost": 1.0 + v} for v in (-0.5, 0.0, 0.5)
    ]
    fig = plotting.plot_sweep(
        rows,
        "model.locked.elbow_joint",
        spec=ur5_spec,
        joint_units=["rad"] * 5,
        joint_types=ur5_types,
    )
    assert fig.axes[0].get_xlabel() == "model.locked.elbow_joint [rad]"
    title = plotting.case_title({"model.locked.elbow_joint": 0.5}, joint_types=ur5_types)
    assert title == "model.locked.elbow_joint = 0.5 rad"
    # plotting never parses a URDF (the caller's joint_types are the one source); the
    # types follow the file when the caller reads it again after a change
    copy = tmp_path / "ur5.urdf"
    copy.write_text(urdf_path("ur5").read_text())
    types = _joint_types(models.from_urdf(copy, tip="tool0"))
    import models.urdf as URDF

    calls = []
    parse = URDF._parse_safely
    monkeypatch.setattr(URDF, "_parse_safely", lambda *a, **k: calls.append(a) or parse(*a, **k))
    for _ in range(3):
        assert unit("model.locked.elbow_joint", spec={"model": {"urdf": str(copy)}}) == "rad or m"
        assert unit("model.locked.elbow_joint", joint_types=types) == "rad"
    assert len(calls) == 0
    copy.write_text(
        copy.read_text().replace(
            'name="elbow_joint" type="revolute"', 'name="elbow_joint" type="prismatic"'
        )
    )
    types = _joint_types(models.from_urdf(copy, tip="tool0"))
    assert unit("model.locked.elbow_joint", joint_types=types) == "m" and len(calls) == 1


def test_case_title_names_values_with_units():
    title = plotting.case_title(
        {"task.solve.T": 1.0, "model.payload_mass": 2, "task.solve.objective": "torque"}
    )
    assert title == "task.solve.T = 1.0 s, model.payload_mass = 2 kg, task.solve.objective = torque"
    assert plotting.format_value([0.0, -0.0, 0.5], "rad") == "[0.0, 0.0, 0.5] rad"
    assert plotting.format_value(True) == "true"
    assert plotting.format_value({"torque": 1.0}) == "{torque: 1.0}"


# ---------------------------------------------------------------------------- 4. limits
def _use(fig, n_fields: int = 3) -> list:
    """The utilisation panels (after the value panels) of a plot_trajectory figure."""
    return fig.axes[n_fields:]


def _use_lines(ax) -> list:
    """(N,) y data of the joints' utilisation lines of ``ax`` (not the ±1 lines or marks)."""
    return [
        np.asarray(ln.get_ydata())
        for ln in ax.get_lines()
        if len(ln.get_ydata()) > 2 and ln.get_marker() in ("None", "", None)
    ]


def test_limits_are_one_line_at_plus_minus_one_in_utilisation_panels(panda_robot):
    """Issue 19: per-joint dashed limit lines crossed other joints' traces (a -58 N·m
    shoulder torque crossed the wrist's -28 N·m line): each field's use of its limits is
    its own panel, every joint scaled to its own limits, the limit ±1 for all."""
    robot = panda_robot
    traj = _traj(robot, amplitude=1.5)
    fig = plotting.plot_trajectory(traj, robot=robot)
    assert len(fig.axes) == 6
    for ax in fig.axes[:3]:  # the values: no limit lines at all
        assert not _dashed(ax)
    q_use = _use(fig)[0]
    assert sorted({y for y, _ in _dashed(q_use)}) == [-1.0, 1.0]
    assert {c for _, c in _dashed(q_use)} == {to_rgba("k")}
    lo, up = robot.limits.q_lower, robot.limits.q_upper
    expected = 2 * (traj.q - (lo + up) / 2) / (up - lo)
    lines = _use_lines(q_use)
    assert len(lines) == robot.n_dof
    for j, y in enumerate(lines):
        np.testing.assert_allclose(y, expected[:, j], rtol=1e-12)
    assert plotting.LIMIT_LABEL in _legend_texts(fig)
    assert q_use.get_ylim()[0] <= -1 and q_use.get_ylim()[1] >= 1


def test_samples_beyond_a_limit_are_marked_and_free_joints_named(ur5_robot):
    traj = _traj(ur5_robot, amplitude=2.0)
    tight = ur5_robot.limits.replace(velocity=0.5)
    fig = plotting.plot_trajectory(traj, robot=ur5_robot, limits=tight, fields=("q", "qd"))
    qd_use = _use(fig, 2)[1]
    marks = [ln for ln in qd_use.get_lines() if ln.get_marker() == "x"]
    assert marks and all(np.all(np.abs(ln.get_ydata()) > 1) for ln in marks)
    assert plotting.BEYOND_LABEL in _legend_texts(fig)
    # a joint without a limit is named, not drawn
    free = ur5_robot.limits.replace(velocity=[np.inf, 3.0, 3.0, 3.0, 3.0, 3.0])
    fig = plotting.plot_trajectory(traj, robot=ur5_robot, limits=free, fields=("qd",))
    (use,) = _use(fig, 1)
    assert len(_use_lines(use)) == 5
    assert use.get_title(loc="right") == "no limit: shoulder_pan_joint"
    # no limits at all: no utilisation panels and no legend entry
    free = models.planar_2r()
    fig = plotting.plot_trajectory(_traj(free), robot=free)
    assert len(fig.axes) == 3 and plotting.LIMIT_LABEL not in _legend_texts(fig)
    assert not any(_dashed(ax) for ax in fig.axes)


# ---------------------------------------------------------------------------- 8. own limits
def test_partial_limits_merge_with_the_robots(panda_robot):
    robot = panda_robot
    traj = _traj(robot, amplitude=1.5)

    def used(fig, k: int, x: np.ndarray, limit) -> bool:  # panel k shows x / limit
        lines = _use_lines(_use(fig)[k])
        return len(lines) == x.shape[1] and all(
            np.allclose(y, x[:, j] / np.broadcast_to(limit, x.shape[1])[j])
            for j, y in enumerate(lines)
        )

    fig = plotting.plot_trajectory(traj, robot=robot, limits={"tau": ([-4.0] * 7, [4.0] * 7)})
    assert used(fig, 2, traj.tau, 4.0)
    # the keys of Problem limits: scalars broadcast, one side replaces one side
    fig = plotting.plot_trajectory(
        traj, robot=robot, limits={"effort": 5.0, "q_upper": 2.0, "velocity": np.full(7, 9.0)}
    )
    assert used(fig, 2, traj.tau, 5.0) and used(fig, 1, traj.qd, 9.0)
    lo = robot.limits.q_lower
    q_lines = _use_lines(_use(fig)[0])
    np.testing.assert_allclose(q_lines[0], 2 * (traj.q[:, 0] - (lo[0] + 2.0) / 2) / (2.0 - lo[0]))
    # a Problem's own (complete) limits dict works as is
    mid = (robot.limits.q_lower + robot.limits.q_upper) / 2
    problem = ocp.Problem(models.derive(robot), T=1.0, q0=mid, qT=mid, limits={"effort": 6.0})
    fig = plotting.plot_trajectory(traj, robot=robot, limits=problem.limits)
    assert used(fig, 2, traj.tau, 6.0)
    # without a robot, the given limits alone: one-sided limits have no utilisation
    fig = plotting.plot_trajectory(traj, limits={"tau": (-3.0, 3.0)})
    assert len(fig.axes) == 4 and used(fig, 0, traj.tau, 3.0)


def test_bad_limits_name_the_key(dyn_2r):
    traj = _traj(dyn_2r.robot)
    with pytest.raises(ValueError, match=r"unknown limits key 'torque'"):
        plotting.plot_trajectory(traj, limits={"torque": 1.0})
    with pytest.raises(ValueError, match=r"limits\['effort'\] must have shape \(2,\)"):
        plotting.plot_trajectory(traj, limits={"effort": [1.0, 2.0, 3.0]})
    with pytest.raises(ValueError, match=r"limits\['q'\] must be a pair"):
        plotting.plot_trajectory(traj, limits={"q": 1.0})


# ---------------------------------------------------------------------------- 5. legends
def test_legends_are_outside_the_data(dyn_2r, panda_robot, ur5_robot):
    for robot in (dyn_2r.robot, panda_robot, ur5_robot):
        traj = _traj(robot)
        _assert_legend_outside_data(plotting.plot_trajectory(traj, robot=robot))
        _assert_legend_outside_data(plotting.plot_torque_terms(traj, subtitle="case x = 1"))
    _assert_legend_outside_data(plotting.plot_arm(dyn_2r, _traj(dyn_2r.robot)))
    _assert_legend_outside_data(plotting.plot_sweep(_objective_rows(), ["task.solve.T"]))
    rows = [{"task.solve.qT": [0.1 * i, -0.35 * i], "status": "ok", "cost": i} for i in range(12)]
    _assert_legend_outside_data(plotting.plot_sweep(rows, "task.solve.qT"))  # rotated ticks


def test_torque_terms_have_one_legend_for_all_joints(panda_robot):
    fig = plotting.plot_torque_terms(_traj(panda_robot))
    assert not any(ax.get_legend() for ax in fig.axes)
    assert _legend_texts(fig) == ["inertial M q̈", "gravity g(q)", "total τ"]
    visible = _data_axes(fig)
    assert len(visible) == 7
    assert all(ax.get_ylabel() == "torque [N·m]" for ax in visible)
    assert sum(ax.get_xlabel() == "time [s]" for ax in visible) == 2


# ---------------------------------------------------------------------------- 6. tool path
def test_arm_tool_path_goes_through_every_sample_in_one_batched_call(dyn_2r, monkeypatch):
    traj = _traj(dyn_2r.robot, n_samples=301)
    calls = []
    evaluate = dyn_2r.evaluate
    monkeypatch.setattr(
        dyn_2r, "evaluate", lambda name, *a, **k: calls.append(name) or evaluate(name, *a, **k)
    )
    fig = plotting.plot_arm(dyn_2r, traj, n_frames=12)
    assert len(calls) <= 3  # batched: independent of the number of samples
    ax = fig.axes[0]
    assert ax.name != "3d"
    (path,) = [
        ln for ln in ax.get_lines() if ln.get_label().startswith("_") and ln.get_ls() == "--"
    ]
    expected = dyn_2r.tool_pose(traj.q)[:, :3, 3]
    np.testing.assert_allclose(path.get_xdata(), expected[:, 0])
    np.testing.assert_allclose(path.get_ydata(), expected[:, 1])
    assert "tool path (301 samples)" in _legend_texts(fig)


def test_arm_of_a_spatial_robot_is_3d(ur5_robot):
    dyn = models.derive(ur5_robot)
    traj = _traj(ur5_robot, n_samples=40, amplitude=0.5)
    fig = plotting.plot_arm(dyn, traj, n_frames=4)
    ax = fig.axes[0]
    assert ax.name == "3d"
    assert ax.get_xlabel() == "x [m]" and ax.get_zlabel() == "z [m]"
    path = [ln for ln in ax.get_lines() if ln.get_ls() == "--"]
    assert len(path) == 1 and len(path[0].get_data_3d()[2]) == 40
    _assert_legend_outside_data(fig)


# ---------------------------------------------------------------------------- 7. titles
def test_subtitles_name_the_case(dyn_2r):
    traj = _traj(dyn_2r.robot)
    sub = plotting.case_title({"task.solve.T": 1.5, "model.payload_mass": 0.5})
    for fig in (
        plotting.plot_trajectory(traj, subtitle=sub),
        plotting.plot_torque_terms(traj, subtitle=sub),
        plotting.plot_arm(dyn_2r, traj, subtitle=sub),
    ):
        assert sub in [t.get_text() for t in fig.texts]
        assert fig._suptitle.get_text()  # the default title stays
    fig = plotting.plot_trajectory(traj, title="mine")
    assert fig._suptitle.get_text() == "mine"
    with pytest.raises(ValueError, match=r"plot_arm: subtitle must be a string or None"):
        plotting.plot_arm(dyn_2r, traj, subtitle=3)


def test_long_subtitles_wrap_inside_the_figure(panda_robot):
    params = {f"model.params.m{i}": float(i) for i in range(12)}
    fig = plotting.plot_trajectory(_traj(panda_robot), subtitle=plotting.case_title(params))
    (sub,) = [t for t in fig.texts if t.get_text().startswith("model.params.m0")]
    assert "\n" in sub.get_text()
    _assert_legend_outside_data(fig)


# ---------------------------------------------------------------------------- axes labels
def test_trajectory_axes_carry_si_units():
    robot = models.cart_pole()
    fig = plotting.plot_trajectory(_traj(robot), robot=robot, fields=("q", "qd", "qdd", "tau"))
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == [
        "position [m, rad]",
        "velocity [m/s, rad/s]",
        "acceleration [m/s², rad/s²]",
        "torque / force [N, N·m]",
    ]
    assert fig.axes[-1].get_xlabel() == "time [s]"


def test_figures_show_units_with_a_middle_dot_while_csv_headers_stay_ascii(tmp_path):
    robot = models.cart_pole()
    traj = _traj(robot)
    shown = [
        ax.get_ylabel()
        for fig in (
            plotting.plot_trajectory(traj, fields=("qdd", "tau")),
            plotting.plot_torque_terms(traj),
        )
        for ax in _data_axes(fig)
    ]
    assert "torque / force [N, N·m]" in shown and "torque [N·m]" in shown
    assert not any("*" in t or "^" in t for t in shown), shown
    traj.to_csv(tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[1]
    assert "tau[pole] [N*m]" in header and "·" not in header
    assert plotting.display_unit("N*m*s/rad") == "N·m·s/rad"


# -------------------- bad inputs: an error that names the field, the value and the rule
def test_plotting_checks_its_arguments(dyn_2r):
    import ocp
    from ocp import plotting

    traj = ocp.Trajectory([0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"plot_arm: dyn must be a models.Dynamics .*got Robot"):
        plotting.plot_arm(dyn_2r.robot, traj)
    with pytest.raises(ValueError, match=r"plot_trajectory: traj must be an ocp.Trajectory"):
        plotting.plot_trajectory(dyn_2r)
    with pytest.raises(ValueError, match=r"plot_sweep: rows is empty"):
        plotting.plot_sweep([], "task.solve.T")


def test_sweep_axes_carry_units():
    from ocp.plotting import parameter_label, plot_sweep

    assert parameter_label("task.solve.T") == "task.solve.T [s]"
    assert parameter_label("model.payload_mass") == "model.payload_mass [kg]"
    assert parameter_label("task.solve.N") == "task.solve.N"  # a count has no unit
    rows = [{"task.solve.T": T, "cost": 1.0 / T, "status": "ok"} for T in (1.0, 2.0)]
    ax = plot_sweep(rows, "task.solve.T", value_label="cost [J]").axes[0]
    assert ax.get_xlabel() == "task.solve.T [s]" and ax.get_ylabel() == "cost [J]"


def test_ocp_plot_is_the_public_face_of_the_figures(tmp_path):
    import ocp

    dyn = models.derive(models.planar_2r())
    traj = ocp.reference([0.0, 0.0], [1.0, -0.5], v_max=2.0, a_max=4.0, j_max=20.0, rate=100.0)
    table = ocp.feedforward(dyn, traj)
    for name, fig_of in (
        ("trajectory", lambda p: ocp.plot.trajectory(traj, p)),
        ("terms", lambda p: ocp.plot.terms(table.trajectory, p)),
        ("arm", lambda p: ocp.plot.arm(dyn, traj, p)),
    ):
        path = tmp_path / f"{name}.png"
        fig = fig_of(path)
        assert fig.axes and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert ocp.plot.sweep is ocp.plotting.plot_sweep


def test_a_case_breaking_its_neighbours_trend_is_circled():
    """Issue 19: in one sweep T = 1.5 s cost 2615 against 564 at T = 1.0 s, unflagged."""
    from ocp.plotting.sweeps import trend_breaks

    T = np.array([0.8, 1.0, 1.2, 1.5, 1.8, 2.0])
    cost = np.array([900.0, 564.0, 400.0, 2615.0, 300.0, 250.0])
    assert trend_breaks(T, cost).tolist() == [False, False, False, True, False, False]
    shuffled = np.array([3, 0, 5, 1, 4, 2])  # the order of the rows does not matter
    assert trend_breaks(T[shuffled], cost[shuffled]).tolist() == [True] + [False] * 5
    assert not trend_breaks(T, 1000.0 / T).any()  # a smooth trend: nothing
    rows = [{"task.solve.T": t, "status": "ok", "cost": c} for t, c in zip(T, cost)]
    fig = plotting.plot_sweep(rows, "task.solve.T", model="panda")
    (ax,) = _data_axes(fig)
    (ring,) = [ln for ln in ax.get_lines() if ln.get_label() == "_suspect"]
    assert list(ring.get_xdata()) == [1.5] and list(ring.get_ydata()) == [2615.0]
    assert plotting.sweeps.SUSPECT_LABEL in _legend_texts(fig)
    assert fig._suptitle.get_text() == "panda: cost against the horizon T"


def test_readable_names_of_swept_fields():
    from ocp.plotting.labels import readable_name

    assert readable_name("task.solve.T") == "the horizon T"
    assert readable_name("model.params.m2") == "model parameter m2"
    assert readable_name("task.solve.qT.1") == "the goal position of joint 2"
    assert readable_name("model.locked.elbow_joint") == "the locked position of elbow_joint"
    assert readable_name("model.viscous.j1") == "the viscous friction of j1"
    assert readable_name("outputs.something") == "outputs.something"


def test_arm_draws_obstacles_and_link_bodies(dyn_2r):
    """Planar: a circle per sphere obstacle, a polygon per box, a line per half-space and
    the link bodies at the sample of least clearance (named with it in the legend)."""
    from matplotlib.patches import Circle, Polygon

    import ocp

    traj = _traj(dyn_2r.robot, n_samples=50)
    avoid = ocp.AvoidCollisions(
        [
            ocp.Sphere([1.0, 1.0, 0.0], 0.2),
            ocp.Box([-1.0, 1.0, 0.0], [0.1, 0.2, 0.1]),
            ocp.HalfSpace([0.0, 1.0, 0.0], -2.5),
        ],
        geometry={"link2": [([0.5, 0.0, 0.0], 0.1), ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.05)]},
    )
    fig = plotting.plot_arm(dyn_2r, traj, n_frames=4, collisions=avoid)
    ax = fig.axes[0]
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert len(circles) == 1 + 3  # the ball, the link sphere, the capsule's two ends
    assert sum(isinstance(p, Polygon) for p in ax.patches) == 1
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "Sphere obstacle" in labels and "HalfSpace obstacle" in labels
    assert any(lb.startswith("link bodies at t = ") and "least clearance" in lb for lb in labels)
    with pytest.raises(models.InputError, match="plot_arm: collisions"):
        plotting.plot_arm(dyn_2r, traj, collisions=[ocp.Sphere([1, 1, 0], 0.2)])
