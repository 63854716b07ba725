"""ocp.feedforward / TorqueTable: Pinocchio oracle, term breakdown, checks, time stretch,
exports and closed-loop tracking."""

from __future__ import annotations

import copy
import json
import shutil
import subprocess

import numpy as np
import pytest

import models
import ocp
from ocp.references.ruckig_profiles import stretched
from ocp.tables.torque_table import TERMS, TorqueTable, evaluate_terms
from tests.robots import panda, pin_model, urdf_path

pin = pytest.importorskip("pinocchio")

Q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.7])
QT = np.array([1.0, 0.3, -0.5, -1.0, 0.8, 2.5, -0.5])


def _limits(robot, name, **changes):
    j = robot.joints[robot.joint_names.index(name)]
    lim = {f: getattr(j.limits, f) for f in ("lower", "upper", "velocity", "effort")}
    lim.update(changes)
    return robot.replace_joint(name, limits=models.JointLimits(**lim))


@pytest.fixture(scope="module")
def panda_model():
    robot, _ = panda(friction=False)
    robot = robot.with_joint_values(armature=0.05)
    return robot, models.derive(robot)


@pytest.fixture(scope="module")
def panda_table(panda_model):
    robot, dyn = panda_model
    ref = ocp.reference(Q0, QT, a_max=5.0, j_max=30.0, robot=robot, minimum_duration=5.0)
    return ref, ocp.feedforward(dyn, ref, compile=True)


# ---------------------------------------------------------------------------- oracle
def test_panda_table_equals_pinocchio_rnea(panda_table):
    ref, table = panda_table
    tr = table.trajectory
    assert tr.n_samples == 5001 and tr.duration == pytest.approx(5.0)
    model, data = pin_model("panda", armature=0.05)
    tau_pin = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(tr.q, tr.qd, tr.qdd)])
    assert np.abs(tr.tau - tau_pin).max() <= 1e-9
    # each term against its own Pinocchio quantity
    g = np.array([pin.computeGeneralizedGravity(model, data, q) for q in tr.q])
    nle = np.array([pin.nonLinearEffects(model, data, q, v) for q, v in zip(tr.q, tr.qd)])
    Mqdd = np.array([pin.crba(model, data, q) @ a for q, a in zip(tr.q, tr.qdd)])
    assert np.abs(tr.extra["tau_gravity"] - g).max() <= 1e-9
    assert np.abs(tr.extra["tau_coriolis"] - (nle - g)).max() <= 1e-9
    assert np.abs(tr.extra["tau_inertial"] + tr.extra["tau_armature"] - Mqdd).max() <= 1e-9
    assert np.abs(tr.extra["tau_armature"] - 0.05 * tr.qdd).max() <= 1e-15
    assert np.all(tr.extra["tau_friction"] == 0)


def test_terms_sum_to_tau(panda_table):
    _, table = panda_table
    tr = table.trajectory
    total = sum(tr.extra[k] for k in TERMS)
    assert np.abs(total - tr.tau).max() <= 1e-12
    assert set(TERMS) <= set(tr.extra) and "jerk" in tr.extra
    assert np.array_equal(tr.extra["power"], tr.tau * tr.qd)


def test_friction_term_and_vm_equals_compiled():
    robot = models.random_chain(4, seed=3, friction=True)
    dyn = models.derive(robot)
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.uniform(-2, 2, (300, 4)) for _ in range(3))
    tau_vm, terms_vm = evaluate_terms(dyn, q, qd, qdd, compile=False)
    tau_c, terms_c = evaluate_terms(dyn, q, qd, qdd, compile=True)
    assert np.abs(tau_vm - tau_c).max() <= 1e-12
    assert np.abs(tau_vm - dyn.inverse_dynamics(q, qd, qdd)).max() <= 1e-12
    b = np.array([j.viscous for j in robot.joints])
    fc = np.array([j.coulomb for j in robot.joints])
    assert np.any(fc > 0)
    law = b * qd + fc * np.tanh(qd / dyn.coulomb_smoothing)
    assert np.abs(terms_vm["tau_friction"] - law).max() <= 1e-12
    C = dyn.coriolis(q, qd)
    assert np.abs(terms_vm["tau_coriolis"] - np.einsum("nij,nj->ni", C, qd)).max() <= 1e-10
    for k in TERMS:
        assert np.abs(terms_vm[k] - terms_c[k]).max() <= 1e-12


def test_sampling_between_samples_is_exact(panda_table, panda_model):
    _, dyn = panda_model
    _, table = panda_table
    t = np.linspace(0.0, 5.0, 333)
    s = table.trajectory.sample(t)
    assert np.abs(s.tau - dyn.inverse_dynamics(s.q, s.qd, s.qdd)).max() <= 1e-10
    assert set(TERMS) <= set(s.extra)


def test_parameters_are_passed():
    robot = models.planar_2r()
    dyn = models.derive(robot, parameters={"payload_mass": 0.0})
    ref = ocp.reference([0.0, 0.0], [1.0, -1.0], v_max=2, a_max=4, j_max=20)
    t0 = ocp.feedforward(dyn, ref)
    t1 = ocp.feedforward(dyn, ref, p={"payload_mass": 2.0})
    tr = t1.trajectory
    assert np.abs(tr.tau - dyn.inverse_dynamics(tr.q, tr.qd, tr.qdd, p=[2.0])).max() <= 1e-12
    assert np.abs(tr.tau - t0.trajectory.tau).max() > 1.0
    assert tr.meta["parameters"] == {"payload_mass": 2.0}


# ---------------------------------------------------------------------------- peaks and checks
def test_peaks_margins_and_check(panda_table, panda_model):
    robot, _ = panda_model
    _, table = panda_table
    tr = table.trajectory
    pk = table.peaks()
    j = 1
    assert pk["torque"][j] == pytest.approx(np.abs(tr.tau[:, j]).max())
    i = np.argmax(np.abs(tr.tau[:, j]))
    assert pk["t_torque"][j] == tr.t[i]
    assert pk["power"][j] == pytest.approx(np.abs(tr.tau[:, j] * tr.qd[:, j]).max())
    m = table.margins()
    assert np.allclose(m["effort"], robot.limits.effort - pk["torque"])
    c = table.check()
    assert c.ok and bool(c) and all(v.ok for v in c.joints)
    assert "within their limits" in str(c)


def test_check_reports_which_limit_by_how_much_and_when():
    robot, _ = panda(friction=False)
    robot = _limits(robot, "panda_joint1", effort=15.0)
    dyn = models.derive(robot)
    v = 1.2 * robot.limits.velocity  # above the robot's own velocity limits
    ref = ocp.reference(Q0, QT, v_max=v, a_max=15.0, j_max=100.0, robot=robot)
    table = ocp.feedforward(dyn, ref)
    c = table.check()
    assert not c.ok
    by = {(x["joint"], x["kind"]): x for x in c.violations}
    eff = by[("panda_joint1", "effort")]
    tr = table.trajectory
    i = np.argmax(np.abs(tr.tau[:, 0]))
    assert eff["limit"] == 15.0
    assert eff["excess"] == pytest.approx(abs(tr.tau[i, 0]) - 15.0)
    assert eff["t_worst"] == tr.t[i]
    assert eff["t_first"] <= eff["t_worst"] <= eff["t_last"]
    vel = by[("panda_joint7", "velocity")]  # the joint that limits the motion's duration
    assert vel["excess"] == pytest.approx(v[6] - robot.limits.velocity[6], rel=1e-6)
    text = str(c)
    assert "panda_joint1: effort limit 15 exceeded by" in text and "at t =" in text
    assert c.joints[2].ok


def test_passive_joint_needing_torque_is_reported():
    robot = models.cart_pole()
    dyn = models.derive(robot)
    ref = ocp.reference([0.0, 0.0], [0.5, 0.0], v_max=1, a_max=2, j_max=10, robot=robot)
    table = ocp.feedforward(dyn, ref)
    c = table.check()
    assert not c.ok and any(v["kind"] == "passive" for v in c.violations)
    res = table.fit_to_limits()
    assert res.status == "passive_infeasible" and not res.ok


# ---------------------------------------------------------------------------- limits
@pytest.fixture(scope="module")
def tight_solution(dyn_2r):
    """A 2R swing solved under limits tighter than the URDF's (which has none)."""
    tight = dyn_2r.robot.limits.replace(velocity=2.0, effort=[40.0, 15.0])
    pr = ocp.Problem(dyn_2r, T=2.0, q0=[-np.pi / 2, 0.0], qT=[0.5, 1.0], limits=tight)
    sol = ocp.solve(pr, method=ocp.HermiteSimpson(N=40))
    assert sol.success
    return sol


def _header_array(text: str, cname: str) -> list[float]:
    body = text.split(f"static const double {cname}[")[1].split("{", 1)[1].split("}", 1)[0]
    return [float("inf") if x.strip() == "INFINITY" else float(x) for x in body.split(",")]


def test_a_solution_is_judged_against_its_problems_limits(tmp_path, dyn_2r, tight_solution):
    sol = tight_solution
    tight = sol.problem.limits
    assert tight != dyn_2r.robot.limits  # the URDF has no velocity or effort limits
    assert sol.trajectory.meta["limits"] == tight.as_dict()  # they travel with it
    table = ocp.feedforward(dyn_2r, sol.trajectory.resample(500.0))
    assert table.limits == tight and table.trajectory.meta["limits"] == tight.as_dict()
    c = table.check()
    assert [v.velocity_limit for v in c.joints] == [2.0, 2.0]
    assert [v.effort_limit for v in c.joints] == [40.0, 15.0]
    # the velocity bound is active in the solve: the table sits at it (between nodes a
    # hair above, which the URDF's limits would never show)
    assert np.abs(table.margins()["velocity_ratio"]).max() < 0.01
    text = table.to_c_header(tmp_path / "ff.h", "ff").read_text()
    assert _header_array(text, "ff_velocity_limit") == [2.0, 2.0]
    assert _header_array(text, "ff_effort_limit") == [40.0, 15.0]
    # a table made from the table (or stretched) keeps the limits it is judged against
    assert ocp.feedforward(dyn_2r, table.trajectory).limits == tight
    assert table._table_of(table.trajectory).limits == tight


def test_explicit_limits_override_the_travelling_ones(tmp_path, dyn_2r, tight_solution):
    ref = tight_solution.trajectory.resample(500.0)
    urdf = ocp.feedforward(dyn_2r, ref, limits=dyn_2r.robot.limits)
    assert urdf.limits == dyn_2r.robot.limits and urdf.check().ok
    slower = tight_solution.problem.limits.replace(velocity=1.0)
    table = ocp.feedforward(dyn_2r, ref, limits=slower)
    assert table.limits == slower and table.trajectory.meta["limits"] == slower.as_dict()
    c = table.check()
    assert not c.ok and {v["kind"] for v in c.violations} == {"velocity"}
    assert all(v["limit"] == 1.0 for v in c.violations)
    text = table.to_c_header(tmp_path / "ff.h", "ff").read_text()
    assert _header_array(text, "ff_velocity_limit") == [1.0, 1.0]
    # the stretch that fits them judges the stretched table by them too
    res = table.fit_to_limits(method="uniform")
    assert res.ok and res.k > 1.9 and res.table.limits == slower and res.table.check().ok


def test_a_references_kinematic_limits_do_not_judge_its_table():
    robot = models.planar_2r().with_joint_values(
        limits=models.JointLimits(velocity=3.0, effort=50.0)
    )
    ref = ocp.reference([0.0, 0.0], [1.0, -1.0], v_max=0.5, a_max=4.0, j_max=20.0, robot=robot)
    assert ref.meta["reference_limits"]["velocity"] == [0.5, 0.5] and "limits" not in ref.meta
    table = ocp.feedforward(models.derive(robot), ref)
    assert table.limits == robot.limits  # effort 50 and velocity 3, not ruckig's 0.5
    assert table.trajectory.meta["reference_limits"] == ref.meta["reference_limits"]


def test_bad_limits_name_field_value_and_rule(dyn_2r):
    ref = ocp.reference([0.0, 0.0], [1.0, -1.0], v_max=2, a_max=4, j_max=20)
    cases = [
        ({"velocity": 2.0}, {"velocity": 2.0}, "a models.Limits", "must be a models.Limits"),
        (models.Limits(["joint1"]), 1, "2 joints, as the model", "limits has 1 joints"),
        (models.Limits(["a", "b"]), ["a", "b"], "the model's joints", "limits are of joints"),
    ]
    for bad, value, rule, words in cases:
        with pytest.raises(models.InputError, match=words) as e:
            ocp.feedforward(dyn_2r, ref, limits=bad)
        assert e.value.field == "feedforward: limits"
        assert e.value.value == value and e.value.rule == rule
    broken = ref.replace(meta={**ref.meta, "limits": {"velocity": [1.0, 2.0, 3.0]}})
    with pytest.raises(models.InputError, match="not the limits of the trajectory's 2") as e:
        ocp.feedforward(dyn_2r, broken)
    assert e.value.field == "feedforward: traj.meta['limits']"


# ---------------------------------------------------------------------------- time stretch
def test_fit_to_limits_effort():
    robot, _ = panda(friction=True)
    robot = _limits(robot, "panda_joint1", effort=15.0)
    dyn = models.derive(robot)
    ref = ocp.reference(Q0, QT, a_max=15.0, j_max=100.0, robot=robot)
    table = ocp.feedforward(dyn, ref)
    assert not table.check().ok
    res = table.fit_to_limits(method="uniform")
    new_ref, new_table = res  # unpacks as (reference, table)
    assert res.status == "stretched" and res.ok and res.k > 1
    assert new_table.check().ok
    b = res.binding
    assert b["joint"] == "panda_joint1" and b["kind"] == "effort"
    assert 1 - 0.005 <= b["ratio"] <= 1.0
    # a true ruckig trajectory at the scaled limits, as long as the stretch says
    assert new_ref.meta["source"].startswith("ruckig")
    assert np.allclose(
        new_ref.meta["reference_limits"]["acceleration"],
        np.array(ref.meta["reference_limits"]["acceleration"]) / res.k**2,
    )
    assert new_ref.meta["duration"] == pytest.approx(res.k * ref.meta["duration"], rel=1e-9)
    # smallest: 1 % less stretch breaks the limit again
    worse = ocp.feedforward(dyn, stretched(ref, 0.99 * res.k, robot=robot))
    assert not worse.check().ok
    assert "binding effort limit of joint 'panda_joint1'" in res.message


def test_fit_to_limits_velocity_and_already_feasible(panda_table):
    _, table = panda_table
    res = table.fit_to_limits(method="uniform")
    assert res.status == "feasible" and res.k == 1.0 and res.table is table
    robot, _ = panda(friction=False)
    for name in robot.joint_names:
        robot = _limits(robot, name, effort=1e4)
    dyn = models.derive(robot)
    v = 1.5 * robot.limits.velocity
    ref = ocp.reference(Q0, QT, v_max=v, a_max=15.0, j_max=100.0, robot=robot)
    t = ocp.feedforward(dyn, ref)
    res = t.fit_to_limits(method="uniform")
    assert res.status == "stretched" and res.binding["kind"] == "velocity"
    assert res.table.check().ok
    assert 1 - 0.005 <= res.binding["ratio"] <= 1.0


def test_fit_to_limits_with_coulomb_friction():
    robot = models.planar_2r().with_joint_values(
        coulomb=0.8,
        viscous=0.3,
        limits=models.JointLimits(lower=-3, upper=3, velocity=3.0, effort=40.0),
    )
    dyn = models.derive(robot)
    W = [[0.0, 0.0], [1.5, -1.0], [-0.5, 1.0]]
    ref = ocp.reference_through(W, a_max=20.0, j_max=200.0, robot=robot, mode="pass")
    table = ocp.feedforward(dyn, ref)
    assert not table.check().ok
    res = table.fit_to_limits(method="uniform")
    assert res.status == "stretched", res.message
    assert res.table.check().ok and 1 - 0.005 <= res.binding["ratio"] <= 1.0


def test_fit_to_limits_non_ruckig_trajectory():
    robot = models.pendulum().with_joint_values(
        limits=models.JointLimits(velocity=10.0, effort=12.0)
    )
    dyn = models.derive(robot)
    t = np.linspace(0, 1, 1001)
    q = 0.5 * np.sin(2 * np.pi * t)[:, None]
    qd = (np.pi * np.cos(2 * np.pi * t))[:, None]
    qdd = (-2 * np.pi**2 * np.sin(2 * np.pi * t))[:, None]
    traj = ocp.Trajectory(t, q, qd, qdd, joint_names=robot.joint_names)
    table = ocp.feedforward(dyn, traj)
    g_peak = np.abs(table.trajectory.extra["tau_gravity"]).max()
    assert g_peak < 12.0 < table.peaks()["torque"][0]
    res = table.fit_to_limits(method="uniform")
    assert res.status == "stretched" and res.table.check().ok
    assert res.reference.duration == pytest.approx(res.k * 1.0)


def test_gravity_infeasible_is_reported():
    robot, _ = panda(friction=False)
    robot = _limits(robot, "panda_joint2", effort=10.0)
    dyn = models.derive(robot)
    ref = ocp.reference(Q0, QT, a_max=5.0, j_max=30.0, robot=robot)
    res = ocp.feedforward(dyn, ref).fit_to_limits()
    assert res.status == "gravity_infeasible" and not res.ok
    assert res.k == np.inf and res.reference is None and res.table is None
    w = res.where
    assert w["joint"] == "panda_joint2" and abs(w["gravity_torque"]) > w["limit"] == 10.0
    assert 0.0 <= w["t_first"] <= w["t"] <= w["t_last"] <= ref.duration
    i = np.searchsorted(ref.t, w["t"])
    assert w["gravity_torque"] == pytest.approx(dyn.gravity(ref.q[i])[1])
    assert "no time stretch can help" in res.message and "panda_joint2" in res.message


# ---------------------------------------------------------------------------- exports
def test_csv_and_npz_exports_carry_metadata(tmp_path, panda_table):
    _, table = panda_table
    path = table.to_csv(tmp_path / "table.csv")
    lines = path.read_text().splitlines()
    meta = json.loads(lines[0][2:])
    assert meta["model"] == "panda" and len(meta["model_digest"]) == 16
    assert meta["rate"] == 1000.0 and meta["package_version"]
    assert meta["limits"]["effort"][0] == 87.0 and "velocity" in meta["reference_limits"]
    header = lines[1].split(",")
    assert header[0] == "t [s]"
    assert "q[panda_joint1] [rad]" in header and "tau[panda_joint7] [N*m]" in header
    assert "tau_gravity[panda_joint2] [N*m]" in header and "power[panda_joint1] [W]" in header
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    assert data.shape == (table.trajectory.n_samples, len(header))
    col = header.index("tau[panda_joint2] [N*m]")
    assert np.array_equal(data[:, col], table.tau[:, 1])
    saved = table.save(tmp_path / "table.npz")
    back = TorqueTable.load(saved)
    assert np.array_equal(back.tau, table.tau)
    for k in TERMS:
        assert np.array_equal(back.trajectory.extra[k], table.trajectory.extra[k])
    assert back.metadata == table.metadata and back.check().ok
    with pytest.raises(ValueError, match="needs the model"):
        back.fit_to_limits()


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_c_header_compiles_and_holds_the_table(tmp_path, panda_table):
    _, table = panda_table
    short = TorqueTable(table.trajectory[:50], dyn=table.dyn)
    h = short.to_c_header(tmp_path / "panda_ff.h", "panda_ff", terms=True)
    text = h.read_text()
    assert "static const double panda_ff_tau[PANDA_FF_N_SAMPLES][PANDA_FF_DOF]" in text
    assert short.metadata["model_digest"] in text and "robot-ocp" in text
    main = tmp_path / "main.c"
    main.write_text(
        '#include <stdio.h>\n#include "panda_ff.h"\n'
        "int main(void) {\n"
        '  printf("%d %d %.17g %.17g %.17g %s %d\\n", panda_ff_dof, panda_ff_n_samples, '
        "panda_ff_rate_hz, panda_ff_tau[17][3], panda_ff_tau_gravity[49][1], "
        "panda_ff_joint_names[6], panda_ff_uniform);\n"
        "  return 0;\n}\n"
    )
    obj = tmp_path / "main.o"
    res = subprocess.run(
        [
            "cc",
            "-c",
            "-Wall",
            "-Werror",
            "-Wextra",
            "-std=c99",
            "-pedantic",
            str(main),
            "-o",
            str(obj),
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    exe = tmp_path / "main"
    subprocess.run(["cc", str(obj), "-o", str(exe), "-lm"], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    tr = short.trajectory
    assert out[:2] == ["7", "50"] and float(out[2]) == 1000.0
    assert float(out[3]) == tr.tau[17, 3]  # 17 significant digits: exact round trip
    assert float(out[4]) == tr.extra["tau_gravity"][49, 1]
    assert out[5] == "panda_joint7" and out[6] == "1"
    # the header alone compiles too (as its own translation unit)
    only = tmp_path / "only.c"
    only.write_text('#include "panda_ff.h"\nint f(void) { return panda_ff_dof; }\n')
    res = subprocess.run(
        ["cc", "-c", "-Wall", "-Werror", str(only), "-o", str(tmp_path / "only.o")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    with pytest.raises(ValueError, match="C identifier"):
        short.to_c_header(tmp_path / "x.h", "2bad")
    with pytest.raises(ValueError, match="dtype"):
        short.to_c_header(tmp_path / "x.h", "ok", dtype="half")
    f = short.to_c_header(tmp_path / "f.h", "ff32", dtype="float")
    assert "static const float ff32_q" in f.read_text()


# ---------------------------------------------------------------------------- tracking
def test_track_reports_the_payload_error():
    robot = models.planar_2r().with_joint_values(
        limits=models.JointLimits(velocity=3.0, effort=50.0)
    )
    nominal = models.derive(robot)
    heavy = models.derive(robot.replace_link(robot.links[-1].name, mass=robot.links[-1].mass + 1.0))
    ref = ocp.reference([0.0, 0.0], [1.0, -1.0], a_max=4.0, j_max=20.0, robot=robot)
    table = ocp.feedforward(nominal, ref)
    gains = {"Kp": 100.0, "Kd": 20.0}
    perfect = ocp.track(nominal, table, gains)
    wrong = ocp.track(heavy, table, gains, controller="computed_torque", model=nominal)
    assert perfect.rms.shape == (2,) and perfect.max.shape == (2,)
    assert perfect.max.max() < 1e-5
    assert wrong.max.max() > 100 * perfect.max.max()
    assert np.all(wrong.rms <= wrong.max)
    assert "tracking error (computed_torque)" in str(wrong)
    pd = ocp.track(nominal, table, (400.0, 40.0), controller="gravity_pd")
    assert pd.max.max() > perfect.max.max()
    with pytest.raises(ValueError, match="controller must be one of"):
        ocp.track(nominal, table, gains, controller="mpc")
    with pytest.raises(ValueError, match="gains must"):
        ocp.track(nominal, table, 5.0)


# ---------------------------------------------------------------------------- errors
def test_bad_inputs():
    robot = models.planar_2r()
    dyn = models.derive(robot)
    ref = ocp.reference([0.0, 0.0], [1.0, -1.0], v_max=2, a_max=4, j_max=20)
    with pytest.raises(ValueError, match="dyn must be a models.Dynamics"):
        ocp.feedforward(robot, ref)
    with pytest.raises(ValueError, match="traj must be an ocp.Trajectory"):
        ocp.feedforward(dyn, ref.q)
    with pytest.raises(ValueError, match="traj has 1 joints"):
        ocp.feedforward(dyn, ocp.reference([0.0], [1.0], v_max=1, a_max=1, j_max=1))
    with pytest.raises(ValueError, match=r"lacks \['qdd'\]"):
        ocp.feedforward(dyn, ocp.Trajectory(ref.t, ref.q, ref.qd))
    with pytest.raises(ValueError, match="rate must be > 0"):
        ocp.feedforward(dyn, ref, rate=-5)
    with pytest.raises(ValueError, match="no parameters"):
        ocp.feedforward(dyn, ref, p=[1.0])
    with pytest.raises(ValueError, match="TorqueTable: trajectory lacks"):
        TorqueTable(ref)
    table = ocp.feedforward(dyn, ref, rate=250.0)
    assert table.rate == 250.0 and np.allclose(np.diff(table.trajectory.t)[:-1], 1 / 250)
    with pytest.raises(ValueError, match="margin"):
        table.fit_to_limits(margin=0.01, tolerance=0.005)


def test_rate_follows_the_samples_through_the_stretch():
    robot = models.planar_2r().with_joint_values(
        limits=models.JointLimits(lower=-3, upper=3, velocity=3.0, effort=40.0)
    )
    dyn = models.derive(robot)
    ref = ocp.reference([0.0, 0.0], [1.5, -1.0], a_max=30.0, j_max=300.0, robot=robot)
    table = ocp.feedforward(dyn, ref.resample(250.0))
    assert table.rate == 250.0 and not table.check().ok
    res = table.fit_to_limits(method="uniform")
    assert res.ok and res.table.rate == 250.0
    assert np.allclose(np.diff(res.table.trajectory.t)[:-1], 1 / 250.0)


def test_compiled_by_default_and_vm_fallback_with_one_warning(monkeypatch):
    import warnings

    import casadi as cs

    robot = models.random_chain(3, seed=11, friction=True, armature=0.02)
    ref = ocp.reference([0.0, 0.1, -0.2], [0.5, -0.4, 0.3], v_max=1, a_max=3, j_max=20)
    vm = ocp.feedforward(models.derive(robot), ref, compile=False).trajectory

    def no_map(*_a, **_k):
        raise AssertionError("the table went through Function.map on the VM")

    with monkeypatch.context() as m:
        m.setattr(cs.Function, "map", no_map)
        compiled = ocp.feedforward(models.derive(robot), ref).trajectory  # compiled: default
    for k in ("tau", *TERMS):
        a = compiled.tau if k == "tau" else compiled.extra[k]
        b = vm.tau if k == "tau" else vm.extra[k]
        assert np.abs(a - b).max() <= 1e-12
    # no C compiler: the VM, with one warning per model
    monkeypatch.setenv("CC", "/nonexistent/cc")
    dyn = models.derive(robot)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t1 = ocp.feedforward(dyn, ref).trajectory
        t2 = ocp.feedforward(dyn, ref).trajectory
    assert len(caught) == 1 and "CasADi VM" in str(caught[0].message)
    assert np.array_equal(t1.tau, t2.tau) and np.abs(t1.tau - vm.tau).max() <= 1e-12


def test_track_nominal_model_believes_the_table_parameters():
    # a table made for a 1.5 kg payload, tracked on a plant that carries 1.5 kg: perfect
    robot = models.planar_2r()
    dyn = models.derive(robot, parameters={"payload_mass": 0.0})
    ref = ocp.reference(
        [0.0, 0.0], [1.0, -1.0], v_max=2.0, a_max=4.0, j_max=20.0, robot=robot, rate=200
    )
    table = ocp.feedforward(dyn, ref, p=[1.5])
    gains = {"Kp": 100.0, "Kd": 20.0}
    same = ocp.track(dyn, table, gains, p=[1.5])
    assert same.max.max() < 1e-5
    lighter = ocp.track(dyn, table, gains, p=[0.0])  # the plant lost its payload
    assert lighter.max.max() > 100 * same.max.max()


def test_proven_finite_arrays_are_not_scanned_again(panda_table, monkeypatch):
    """The reference's polynomials (finite, bounded coefficients) and the compiled loop's
    outputs (scanned in C) are certified finite; a Trajectory holding them skips its scan,
    while any other array is still scanned."""
    from ocp import trajectory

    ref, table = panda_table
    tr = table.trajectory
    for a in (ref.q, ref.qd, ref.qdd, ref.extra["jerk"], tr.tau, tr.extra["power"]):
        assert trajectory._CHECKED.get(id(a)) is a
    assert ref.interpolation.bounded(ref.t)
    assert not ref.interpolation.bounded(np.array([0.0, 1e80]))
    odd = copy.copy(ref.interpolation)
    odd.starts = np.array([np.nan])  # a segment start enters every local time
    assert not odd.bounded(ref.t)
    scanned = []
    monkeypatch.setattr(trajectory, "first_nonfinite", lambda *a, **k: scanned.append(a[0]))
    ocp.Trajectory(tr.t, tr.q, tr.qd, tr.qdd, tr.tau, extra=dict(tr.extra))
    assert scanned == []
    bad = np.array(tr.tau)  # a writable copy: scanned, and a NaN in it is named
    bad[3, 1] = np.nan
    monkeypatch.undo()
    with pytest.raises(ValueError, match="tau contains NaN or inf.*sample 3"):
        ocp.Trajectory(tr.t, tr.q, tau=bad)
    thawed = np.array(tr.tau)
    thawed.setflags(write=False)
    ocp.trajectory.certify_finite(thawed)
    thawed.setflags(write=True)  # writable again: the certificate no longer holds
    thawed[0, 0] = np.inf
    with pytest.raises(ValueError, match="tau contains NaN or inf"):
        ocp.Trajectory(tr.t, tr.q, tau=thawed)


def test_peak_time_of_a_tie_is_the_first_sample():
    t = np.arange(5.0)
    tau = np.array([[0.0], [-5.0], [1.0], [5.0], [0.0]])
    zeros = np.zeros_like(tau)
    tr = ocp.Trajectory(t, zeros, zeros, zeros, tau, extra={k: zeros for k in TERMS})
    pk = TorqueTable(tr).peaks()
    assert pk["torque"][0] == 5.0 and pk["t_torque"][0] == 1.0


def test_rate_is_capped_by_the_sample_count_before_any_work(monkeypatch):
    """Issue 15 item 10: rate=5e6 on a 1 s reference is refused at once (InputError naming
    rate and the sample count), with the spec's cap, before resampling anything."""
    from models.errors import InputError
    from ocp.experiments import validation
    from ocp.trajectory import MAX_SAMPLES, Trajectory

    assert validation.MAX_SAMPLES is MAX_SAMPLES  # the one cap of the spec and the API
    dyn = models.derive(models.planar_2r())
    t = np.linspace(0.0, 1.0, 11)
    z = np.zeros((11, 2))
    ref = ocp.Trajectory(t, z, z, z)

    def no_resample(self, rate):
        raise AssertionError(f"resampled at {rate} Hz before the cap was checked")

    monkeypatch.setattr(Trajectory, "resample", no_resample)
    with pytest.raises(InputError) as err:
        ocp.feedforward(dyn, ref, rate=5e6)
    assert err.value.field == "feedforward: rate" and err.value.value == 5e6
    assert "5000001 samples" in str(err.value) and f"{MAX_SAMPLES}" in str(err.value)
    monkeypatch.undo()
    assert ocp.feedforward(dyn, ref, rate=1e5).trajectory.n_samples == 100_001  # below it


def test_check_judges_position_acceleration_and_jerk_limits_too():
    """A newcomer's trial: check() passed a table whose q, q̈ and jerk broke table.limits."""
    robot = models.from_urdf(urdf_path("ur5"), tip="tool0")
    dyn = models.derive(robot)
    ref = ocp.reference(
        [0, -1.5708, 1.5708, 0, 0, 0],
        [1.2, -0.8, 0.9, 0.6, -0.5, 1.0],
        a_max=6.0,
        j_max=40.0,
        robot=robot,
    )
    tight = robot.limits.replace(q_upper=0.5, acceleration=3.0, jerk=10.0)
    check = ocp.feedforward(dyn, ref, limits=tight).check()
    assert not check.ok
    (pan,) = [j for j in check.joints if j.joint == "shoulder_pan_joint"]
    kinds = {v.kind for v in pan.violations}
    assert {"position_upper", "acceleration", "jerk"} <= kinds
    own = robot.limits.replace(acceleration=6.0, jerk=40.0)  # the reference's own: it holds them
    assert ocp.feedforward(dyn, ref, limits=own).check().ok
