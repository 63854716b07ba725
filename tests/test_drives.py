"""Motor drives (models.Drive): description, reflected inertia in the dynamics, the motor
side of torque tables (RMS, current, electrical energy) and their checks.

Oracles: the definitions recomputed in NumPy on the table's own samples, ID without the
drive plus r²·J_m·q̈, and forward/inverse dynamics round trips."""

from __future__ import annotations

import numpy as np
import pytest

import models
import ocp
from models.drives import envelope_torque

DRIVE = dict(
    gear_ratio=50.0,
    efficiency=0.9,
    back_efficiency=0.8,
    rotor_inertia=2e-5,
    torque_constant=0.1,
    resistance=0.4,
)


def _with_drives(robot: models.Robot, **changes) -> models.Robot:
    for name in robot.joint_names:
        robot = robot.replace_joint(name, drive=models.Drive(**{**DRIVE, **changes}))
    return robot


@pytest.fixture(scope="module")
def dyn_drives():
    """The 2R arm with drives on both joints (and an explicit armature on the second)."""
    r = _with_drives(models.planar_2r())
    r = r.replace_joint(r.joint_names[1], armature=0.01)
    return models.derive(r)


@pytest.fixture(scope="module")
def ref():
    return ocp.reference(
        [0.0, 0.0], [1.0, -0.5], v_max=1.0, a_max=2.0, j_max=10.0, robot=models.planar_2r()
    )


# ---------------------------------------------------------------------- the description
def test_drive_validation_names_field_value_and_rule():
    with pytest.raises(models.InputError) as e:
        models.Drive(gear_ratio=-2.0)
    assert e.value.field == "Drive: drive gear_ratio" and e.value.value == -2.0
    assert "> 0" in e.value.rule
    with pytest.raises(models.InputError, match="efficiency") as e:
        models.Drive(gear_ratio=10.0, efficiency=1.5)
    assert e.value.rule == "must be in (0, 1]"
    with pytest.raises(models.InputError, match="continuous_torque"):
        models.Drive(gear_ratio=10.0, peak_torque=1.0, continuous_torque=2.0)
    with pytest.raises(models.InputError, match="torque_speed"):
        models.Drive(gear_ratio=10.0, torque_speed=[[1.0, 2.0], [3.0, 1.0]])  # not from 0
    r = models.planar_2r()
    with pytest.raises(models.InputError) as e:
        r.replace_joint(r.joint_names[0], drive={"gear_ratio": 10.0, "gear": 2})
    assert "gear" in str(e.value) and e.value.value == "gear"
    with pytest.raises(models.InputError) as e:
        r.replace_joint(r.joint_names[0], drive={"gear_ratio": 0.0})
    assert e.value.field == f"joint '{r.joint_names[0]}': drive gear_ratio"


def test_linear_envelope_is_two_points_and_interpolates():
    d = models.Drive(gear_ratio=10.0, torque_speed={"stall_torque": 2.0, "no_load_speed": 400.0})
    assert d.torque_speed == ((0.0, 2.0), (400.0, 0.0))
    w = np.array([0.0, -100.0, 200.0, 500.0])
    assert np.allclose(envelope_torque(d.torque_speed, w), [2.0, 1.5, 1.0, 0.0])


def test_no_drive_keeps_the_digest():
    r = models.planar_2r()
    assert r.replace_joint(r.joint_names[0], drive=None).digest() == r.digest()
    assert _with_drives(r).digest() != r.digest()


# ---------------------------------------------------------------------- the dynamics
def test_reflected_inertia_in_inverse_and_forward_dynamics(dyn_2r, dyn_drives):
    rng = np.random.default_rng(1)
    q, qd, qdd = rng.normal(size=(3, 200, 2))
    r2j = DRIVE["gear_ratio"] ** 2 * DRIVE["rotor_inertia"]
    extra = np.array([r2j, r2j + 0.01])  # the drive's r²J_m adds to the joint's armature
    tau = dyn_drives.inverse_dynamics(q, qd, qdd)
    assert np.abs(tau - (dyn_2r.inverse_dynamics(q, qd, qdd) + extra * qdd)).max() < 1e-12
    back = dyn_drives.forward_dynamics(q, qd, tau)
    assert np.abs(back - qdd).max() < 1e-10
    M = dyn_drives.mass_matrix(q)
    assert np.allclose(M - dyn_2r.mass_matrix(q), np.broadcast_to(np.diag(extra), M.shape))


def test_reflected_inertia_on_the_ur5(ur5):
    """Six joints, two drive sizes and an explicit armature on one: ID and the round trip."""
    robot = ur5.replace_joint(ur5.joint_names[2], armature=0.05)
    for i, name in enumerate(robot.joint_names):
        robot = robot.replace_joint(
            name, drive=models.Drive(gear_ratio=101.0, rotor_inertia=4e-5 if i < 3 else 1.5e-5)
        )
    plain, driven = models.derive(ur5), models.derive(robot)
    extra = 101.0**2 * np.array([4e-5] * 3 + [1.5e-5] * 3) + np.array([0, 0, 0.05, 0, 0, 0])
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.normal(size=(3, 50, 6))
    tau = driven.inverse_dynamics(q, qd, qdd)
    assert np.abs(tau - plain.inverse_dynamics(q, qd, qdd) - extra * qdd).max() < 1e-12
    assert np.abs(driven.forward_dynamics(q, qd, tau) - qdd).max() < 1e-10


# ---------------------------------------------------------------------- the table
def _oracle(tab, drives):
    """The motor side recomputed in NumPy from the table's τ and q̇ (module conventions)."""
    tau, qd = tab.tau, tab.trajectory.qd
    r = np.array([d.gear_ratio for d in drives])
    eta = np.array([d.efficiency for d in drives])
    eta_b = np.array([d.eta_back for d in drives])
    kt = np.array([d.torque_constant for d in drives])
    R = np.array([d.resistance for d in drives])
    driving = (tau * qd >= 0) | (np.abs(qd) <= 1e-9)  # at rest: holding, as driving
    tm = np.where(driving, tau / (r * eta), tau * eta_b / r)
    wm = r * qd
    i = tm / kt
    P = i**2 * R + tm * wm
    return tm, wm, i, P


def test_motor_side_rms_current_energy_equal_numpy(dyn_drives, ref):
    tab = ocp.feedforward(dyn_drives, ref)
    tm, wm, i, P = _oracle(tab, dyn_drives.robot.drives)
    m = tab.motor()
    for key, want in (("motor_torque", tm), ("motor_speed", wm), ("current", i)):
        assert np.abs(m[key] - want).max() <= 1e-9 * max(1.0, np.abs(want).max())
    assert np.abs(m["electrical_power"] - P).max() <= 1e-9 * max(1.0, np.abs(P).max())
    t = tab.trajectory.t
    T = t[-1] - t[0]
    assert (tm * wm < 0).any() and (P < 0).any()  # the move back-drives and regenerates
    rms = np.sqrt(np.trapezoid(tm**2, t, axis=0) / T)
    assert np.allclose(tab.rms(), rms, rtol=1e-9, atol=0)
    dwell = 0.7
    rms_d = np.sqrt((np.trapezoid(tm**2, t, axis=0) + dwell * tm[-1] ** 2) / (T + dwell))
    assert np.allclose(tab.rms(dwell=dwell), rms_d, rtol=1e-9, atol=0)
    e_regen = np.trapezoid(np.maximum(P, 0) - 0.6 * np.maximum(-P, 0), t, axis=0)
    e_dissip = np.trapezoid(np.maximum(P, 0), t, axis=0)
    assert np.allclose(tab.electrical_energy(regen_efficiency=0.6), e_regen, rtol=1e-9, atol=1e-12)
    assert np.allclose(tab.electrical_energy(regenerative=False), e_dissip, rtol=1e-9, atol=1e-12)
    assert np.allclose(tab.electrical_energy(), np.trapezoid(P, t, axis=0), rtol=1e-9, atol=1e-12)
    assert (tab.electrical_energy(False) >= tab.electrical_energy(True)).all()


def test_motor_columns_in_exports_and_they_round_trip(dyn_drives, ref, tmp_path):
    tab = ocp.feedforward(dyn_drives, ref)
    tab.to_csv(tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[1]
    for col in ("motor_torque[joint1] [N*m]", "motor_speed[joint2] [rad/s]",
                "current[joint1] [A]", "electrical_power[joint2] [W]"):  # fmt: skip
        assert col in header
    tab.save(tmp_path / "t.npz")
    back = ocp.TorqueTable.load(tmp_path / "t.npz")
    assert back.drives == dyn_drives.robot.drives
    assert np.allclose(back.rms(), tab.rms(), rtol=1e-12)
    text = tab.to_c_header(tmp_path / "t.h").read_text()
    assert "feedforward_motor_torque[FEEDFORWARD_N_SAMPLES][FEEDFORWARD_DOF]" in text
    assert "feedforward_current" in text


def test_without_drives_the_motor_side_is_refused(dyn_2r, ref):
    tab = ocp.feedforward(dyn_2r, ref)
    assert tab.drives is None and "motor_torque" not in tab.trajectory.extra
    with pytest.raises(models.InputError, match="drive"):
        tab.rms()
    with pytest.raises(models.InputError, match="dwell"):
        ocp.feedforward(dyn_2r, ref).check(dwell=-1.0)


def _table(ref, **ratings):
    r = _with_drives(models.planar_2r(), **ratings)
    return ocp.feedforward(models.derive(r), ref)


def test_check_flags_rms_while_peaks_pass_and_the_reverse(dyn_drives, ref):
    tab = ocp.feedforward(dyn_drives, ref)
    m = tab.motor()
    peak = np.abs(m["motor_torque"]).max(axis=0)
    rms = tab.rms()
    # RMS over its rating, peak within its rating
    c = _table(ref, peak_torque=float(peak.max()) * 1.1, continuous_torque=float(rms[0]) * 0.9)
    kinds = {v["kind"] for v in c.check().violations}
    assert not c.check().ok and kinds == {"motor_rms"}
    v = next(v for v in c.check().violations if v["joint"] == "joint1")
    assert np.isclose(v["worst"], rms[0], rtol=1e-12) and v["excess"] > 0
    assert c.check().binding["kind"] == "motor_rms"
    assert "motor_rms" in str(c.check())
    # the reverse: a peak over its rating with the RMS well within the continuous one
    c2 = _table(ref, peak_torque=float(peak[0]) * 0.95, continuous_torque=float(peak[0]) * 0.95)
    kinds = {(v["joint"], v["kind"]) for v in c2.check().violations}
    assert ("joint1", "motor_torque") in kinds and all(k != "motor_rms" for _, k in kinds)
    v = next(v for v in c2.check().violations if v["kind"] == "motor_torque")
    i = int(np.argmax(np.abs(m["motor_torque"][:, 0])))
    assert v["t_worst"] == tab.trajectory.t[i]
    # a dwell at the end (holding gravity, below the cycle's RMS) changes the RMS verdict
    c3 = _table(ref, continuous_torque=float(rms[0]) * 0.99)
    held = abs(m["motor_torque"][-1, 0])
    assert held < 0.9 * rms[0] and not c3.check().ok and c3.check(dwell=5.0).ok


def test_envelope_flags_a_sample_above_the_curve(dyn_drives, ref):
    tab = ocp.feedforward(dyn_drives, ref)
    m = tab.motor()
    tm, wm = np.abs(m["motor_torque"][:, 0]), np.abs(m["motor_speed"][:, 0])
    k = int(np.argmax(wm))  # the fastest sample: put the curve just below it there
    stall = 1.5 * tm.max()
    w0 = wm[k] / (1 - 0.99 * tm[k] / stall)  # τ_env(ω_k) = 0.99 τ_k
    c = _table(ref, torque_speed={"stall_torque": stall, "no_load_speed": w0})
    env = stall * (1 - wm / w0)
    over = tm - env > 1e-9 * np.maximum(1.0, env)
    v = [v for v in c.check().violations if v["kind"] == "motor_envelope"]
    assert over.any() and len(v) == 1 and v[0]["joint"] == "joint1"
    assert v[0]["n_samples"] == int(over.sum())
    iw = int(np.argmax(tm - env))
    assert v[0]["t_worst"] == tab.trajectory.t[iw]
    assert np.isclose(v[0]["limit"], env[iw]) and np.isclose(abs(v[0]["worst"]), tm[iw])
    ok = _table(ref, torque_speed={"stall_torque": 10 * stall, "no_load_speed": 10 * w0})
    assert ok.check().ok


# ---------------------------------------------------------------------- URDF
_LINK = """
  <link name="{n}"><inertial><origin xyz="0.25 0 0"/><mass value="1.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>"""
_JOINT = """
  <joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/>
    <origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="3"/></joint>"""
_URDF = """<?xml version="1.0"?>
<robot name="arm3">
  <link name="base"/>{links}{joints}
  <transmission name="t1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>100</mechanicalReduction></actuator>
  </transmission>
  <transmission name="t2" type="pr2_mechanism_model/SimpleTransmission">
    <joint name="j2"/><actuator name="m2"/><mechanicalReduction>-80.5</mechanicalReduction>
  </transmission>
  <ros2_control name="arm" type="system">
    <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
    <joint name="j3"><command_interface name="effort"/></joint>
    <transmission name="t3">
      <plugin>transmission_interface/SimpleTransmission</plugin>
      <actuator name="m3" role="m3"/>
      <joint name="j3" role="j3"><mechanical_reduction>50.0</mechanical_reduction></joint>
    </transmission>
  </ros2_control>
</robot>
"""


def _urdf_text() -> str:
    links = "".join(_LINK.format(n=f"l{i}") for i in (1, 2, 3))
    parents = ["base", "l1", "l2"]
    joints = "".join(
        _JOINT.format(n=f"j{i}", p=parents[i - 1], c=f"l{i}", x=0.0 if i == 1 else 0.5)
        for i in (1, 2, 3)
    )
    return _URDF.format(links=links, joints=joints)


def test_urdf_transmissions_give_gear_ratios(tmp_path):
    path = tmp_path / "arm3.urdf"
    path.write_text(_urdf_text())
    robot = models.from_urdf(path, transmissions=True)
    assert [d.gear_ratio for d in robot.drives] == [100.0, 80.5, 50.0]
    plain = models.from_urdf(path)  # off by default: the description is unchanged
    assert plain.drives == [None, None, None] and plain.digest() != robot.digest()
    twice = _urdf_text().replace('<joint name="j2"/>', '<joint name="j1"/>')
    with pytest.raises(models.InputError, match="two transmissions"):
        models.from_urdf(twice, transmissions=True)
    bad = _urdf_text().replace(">100<", ">fast<")
    with pytest.raises(models.InputError) as e:
        models.from_urdf(bad, transmissions=True)
    assert "mechanicalReduction" in e.value.field and e.value.value == "fast"


# ---------------------------------------------------------------------- electrical energy
def _ee_robot(base: models.Robot, drives: list[dict]) -> models.Robot:
    for name, d in zip(base.joint_names, drives):
        base = base.replace_joint(name, drive=models.Drive(**d))
    return base


def _energy_vs_torque(dyn, N=30, **problem):
    """(min-torque table, min-energy table, min-energy solution) of one move."""
    out = []
    for objective in ("torque", "electrical_energy"):
        sol = ocp.solve(
            ocp.Problem(dyn, objective=objective, **problem), method=ocp.HermiteSimpson(N=N)
        )
        assert sol.verdict.ok, str(sol.verdict)
        out.append(ocp.feedforward(dyn, sol.trajectory.resample(1000.0)))
    return out[0], out[1], sol


def _tau2(tab):
    tr = tab.trajectory
    return np.trapezoid((tr.tau**2).sum(axis=1), tr.t)


def test_minimum_electrical_energy_on_the_2r_is_not_degenerate():
    drives = [
        dict(DRIVE, efficiency=0.8, back_efficiency=0.7),
        dict(DRIVE, gear_ratio=30.0, torque_constant=0.05, resistance=1.2, efficiency=0.8,
             back_efficiency=0.7),
    ]  # fmt: skip
    dyn = models.derive(_ee_robot(models.planar_2r(), drives))
    torque, energy, sol = _energy_vs_torque(dyn, T=2.0, q0=[-np.pi / 2, 0.0], qT=[0.5, 1.0])
    E_t, E_e = torque.electrical_energy().sum(), energy.electrical_energy().sum()
    assert sol.cost > 0 and np.isfinite(sol.cost)
    assert E_e < E_t and _tau2(energy) > _tau2(torque)
    assert np.abs(energy.tau).max() < 100.0  # not the degenerate 'power' kind of solution
    assert abs(sol.cost - E_e) < 0.02 * E_e  # the smoothed cost is the table's energy


def test_minimum_electrical_energy_on_the_ur5_within_its_limits(ur5):
    # UR5-class drives (examples/ur5_drives.py): size-3 joints 0-2, size-1 joints 3-5
    big = dict(gear_ratio=101.0, efficiency=0.8, back_efficiency=0.7, rotor_inertia=4e-5,
               torque_constant=0.125, resistance=0.5)  # fmt: skip
    small = dict(big, rotor_inertia=1.5e-5, torque_constant=0.07, resistance=1.8)
    dyn = models.derive(_ee_robot(ur5, [big] * 3 + [small] * 3))
    q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    qT = q0 + np.array([1.2, 0.5, -0.6, 0.4, 0.8, 0.5])
    torque, energy, sol = _energy_vs_torque(dyn, N=10, T=2.0, q0=q0, qT=qT)  # refined to ~50
    E_t, E_e = torque.electrical_energy().sum(), energy.electrical_energy().sum()
    assert sol.cost > 0 and E_e < E_t and _tau2(energy) > _tau2(torque)
    assert (np.abs(energy.tau).max(axis=0) <= dyn.robot.limits.effort).all()


def test_electrical_energy_needs_drives_with_copper_losses(dyn_2r):
    with pytest.raises(models.InputError, match="has no drive") as e:
        ocp.Problem(dyn_2r, T=1.0, q0=[0, 0], qT=[1, 1], objective="electrical_energy")
    assert e.value.field == "Problem: objective" and e.value.value == "electrical_energy"
    r = _with_drives(models.planar_2r(), resistance=0.0)
    with pytest.raises(models.InputError, match="resistance 0"):
        ocp.Problem(models.derive(r), T=1.0, q0=[0, 0], qT=[1, 1], objective="electrical_energy")


# ---------------------------------------------------------------------- specs
def test_spec_drives_build_the_robot_and_name_bad_keys():
    from ocp.experiments import check_model
    from ocp.experiments.schema import SpecError

    model, robot = check_model(
        {
            "builtin": "planar_2r",
            "drives": {
                "gear_ratio": {"joint1": 50.0, "joint2": 30.0},
                "torque_constant": 0.1,
                "resistance": 0.4,
                "stall_torque": 2.0,
                "no_load_speed": 300.0,
            },
        }
    )
    assert [d.gear_ratio for d in robot.drives] == [50.0, 30.0]
    assert robot.drives[1].torque_speed == ((0.0, 2.0), (300.0, 0.0))
    for drives, key in (
        ({"gear_ratio": -1.0}, "model.drives.gear_ratio"),
        ({"gear_ratio": 10.0, "efficiency": 1.2}, "model.drives.efficiency"),
        ({"gear_ratio": {"joint9": 10.0}}, "model.drives.gear_ratio.joint9"),
        ({"gear_ratio": 10.0, "peak_torque": 1.0, "continuous_torque": 2.0},
         "model.drives.continuous_torque"),
        ({"gear_ratio": 10.0, "stall_torque": 1.0}, "model.drives"),
        ({"gear": 10.0}, "model.drives.gear"),
    ):  # fmt: skip
        with pytest.raises(SpecError) as e:
            check_model({"builtin": "planar_2r", "drives": drives})
        assert e.value.key == key, (drives, str(e.value))
    # no drives: the model section (and so every case id) is what it was
    plain, _ = check_model({"builtin": "planar_2r"})
    assert "drives" not in plain


def test_example_spec_sweeps_the_gear_ratio():
    from pathlib import Path

    from ocp.experiments import load_spec

    spec = load_spec(Path(__file__).parents[1] / "examples" / "drives_gear_sweep_2r.toml")
    cases = spec.cases()
    ratios = [o["model.drives.gear_ratio"] for o, _ in cases]
    assert ratios == [20.0, 35.0, 50.0, 70.0, 100.0]
    assert {r["model"]["drives"]["gear_ratio"] for _, r in cases} == set(ratios)
    assert all(r["task"]["solve"]["objective"] == "electrical_energy" for _, r in cases)


def test_a_drives_case_runs_and_reports_the_motor_side(tmp_path):
    from ocp.experiments.cli import main

    spec = tmp_path / "d.toml"
    spec.write_text(
        """name = "d"
[model]
builtin = "planar_2r"
[model.drives]
gear_ratio = 50.0
torque_constant = 0.1
resistance = 0.5
efficiency = 0.85
continuous_torque = 0.4
[task]
kind = "solve"
[task.solve]
T = 2.0
q0 = [-1.5707963267948966, 0.0]
qT = [0.5, 1.0]
objective = "electrical_energy"
drive_limits = true
dwell = 0.5
N = 20
feedforward = true
[outputs]
plots = []
formats = ["csv"]
"""
    )
    assert main(["run", str(spec), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    import json

    (summary,) = (tmp_path / "out").glob("cases/*/summary.json")
    s = json.loads(summary.read_text())
    motor = s["feedforward"]["motor"]
    assert s["cost"] > 0 and s["cost_unit"] == "J" and len(motor["rms_torque"]) == 2
    assert motor["electrical_energy_no_regen"] >= motor["electrical_energy"] > 0
    assert s["feedforward"]["ok"] and max(motor["rms_torque"]) <= 0.4 * (1 + 1e-3)


def test_spec_drive_limits_need_drives():
    from ocp.experiments import validation
    from ocp.experiments.schema import SpecError

    data = {
        "name": "x",
        "model": {"builtin": "planar_2r"},
        "task": {
            "kind": "solve",
            "solve": {"T": 1.0, "q0": [0.0, 0.0], "qT": [1.0, 1.0], "drive_limits": True},
        },
    }
    with pytest.raises(SpecError) as e:
        validation.validate(data, "s.toml")
    assert e.value.key == "task.solve.drive_limits" and "no drives" in str(e.value)


# ---------------------------------------------------------------------- constraints
def _rated_2r(**ratings) -> models.Dynamics:
    return models.derive(_with_drives(models.planar_2r(), efficiency=0.9, **ratings))


_MOVE = dict(T=2.0, q0=[-np.pi / 2, 0.0], qT=[0.5, 1.0])


def _solved_table(dyn, constraints=()):
    sol = ocp.solve(
        ocp.Problem(dyn, constraints=constraints, **_MOVE), method=ocp.HermiteSimpson(N=40)
    )
    assert sol.verdict.ok, str(sol.verdict)
    return sol, ocp.feedforward(dyn, sol.trajectory.resample(1000.0))


def test_drive_limits_constrain_speed_and_envelope():
    dyn = _rated_2r(max_speed=200.0, torque_speed={"stall_torque": 0.45, "no_load_speed": 250.0})
    _, free = _solved_table(dyn)
    kinds = {v["kind"] for v in free.check().violations}
    assert {"motor_speed", "motor_envelope"} <= kinds
    sol, held = _solved_table(dyn, ocp.DriveLimits())
    assert held.check().ok, str(held.check())
    m = held.motor()
    assert np.abs(m["motor_speed"]).max() <= 200.0 * (1 + 1e-6)
    env = envelope_torque(dyn.robot.drives[0].torque_speed, m["motor_speed"])
    assert (np.abs(m["motor_torque"]) <= env + 1e-6).all()
    assert sol.problem.limits.velocity.tolist() == [4.0, 4.0]  # ω_max / r


def test_drive_limits_constrain_the_rms_with_a_dwell():
    dyn0 = _rated_2r()
    _, free = _solved_table(dyn0)
    rms = free.rms()
    rating = 0.95 * float(rms.max())
    dyn = _rated_2r(continuous_torque=rating)
    assert not ocp.feedforward(dyn, free.trajectory).check().ok  # the free solution fails
    for dwell in (0.0, 1.0):
        _, held = _solved_table(dyn, ocp.DriveLimits(dwell=dwell))
        assert held.check(dwell=dwell).ok, str(held.check(dwell=dwell))
        assert held.rms(dwell=dwell).max() <= rating * (1 + 1e-3)
        if dwell == 0.0:  # it binds (with the dwell the held pose lowers the RMS)
            assert held.rms().max() >= rating * (1 - 1e-2)
    # the verdict judges the RMS on the dense samples: the free solution breaks it
    from ocp.collocation.refinement import assess

    free_sol = ocp.solve(ocp.Problem(dyn0, **_MOVE), method=ocp.HermiteSimpson(N=40))
    rated = ocp.Problem(dyn, constraints=ocp.DriveLimits(), **_MOVE)
    found = assess(rated, free_sol.trajectory, 1000.0).violations
    assert [v.kind for v in found] == ["motor_rms"] and found[0].joint == "joint1"
    with pytest.raises(models.InputError, match="no drives"):
        ocp.Problem(models.derive(models.planar_2r()), constraints=ocp.DriveLimits(), **_MOVE)
    with pytest.raises(models.InputError, match="dwell"):
        ocp.DriveLimits(dwell=-1.0)


# ---------------------------------------------------------------------- retime and fit
def _swing(robot, speed=1.0):
    """A swing through the hanging pose (gravity small, the dynamics large)."""
    down = -np.pi / 2
    return ocp.reference(
        [down - 0.8, 0.3],
        [down + 0.8, -0.3],
        v_max=3.0 * speed,
        a_max=20.0 * speed**2,
        j_max=200.0 * speed**3,
        robot=robot,
    )


def test_retime_holds_the_motor_peak_and_speed():
    dyn = _rated_2r(peak_torque=0.5, max_speed=150.0)
    lim = dyn.robot.limits.replace(velocity=10.0, acceleration=50.0, effort=100.0)
    ref = _swing(dyn.robot)
    fast = ocp.retime(dyn, ref, limits=lim)
    tab = ocp.feedforward(dyn, fast)
    m = tab.motor()
    assert np.abs(m["motor_speed"]).max() <= 150.0 * (1 + 1e-6)
    assert np.abs(m["motor_torque"]).max() <= 0.5 * (1 + 1e-6)
    assert tab.check().ok, str(tab.check())
    # the binding one is a motor rating: without drives the same path is faster
    plain = ocp.retime(dyn, ref, limits=lim, drives=False)
    assert plain.duration < fast.duration


@pytest.mark.parametrize("method", ["retime", "uniform"])
def test_fit_to_limits_holds_the_rms_rating(method):
    dyn0 = _rated_2r()
    ref = _swing(dyn0.robot)
    rms = ocp.feedforward(dyn0, ref).rms(dwell=0.5)
    dyn = _rated_2r(continuous_torque=0.9 * float(rms.max()), peak_torque=5.0, max_speed=500.0)
    tab = ocp.feedforward(dyn, ref)
    assert {v["kind"] for v in tab.check(dwell=0.5).violations} == {"motor_rms"}
    fit = tab.fit_to_limits(method=method, dwell=0.5)
    assert fit.ok, fit.message
    assert fit.table.check(dwell=0.5).ok
    rated = dyn.robot.drives[0].continuous_torque
    got = fit.table.rms(dwell=0.5).max()
    assert rated * (1 - 2e-2) <= got <= rated  # the smallest stretch that holds it
    assert fit.table.trajectory.duration > ref.duration or method == "retime"


def test_fit_to_limits_says_when_no_stretch_holds_the_rms(ref):
    # the continuous rating below what gravity alone needs at the end pose
    dyn0 = _rated_2r()
    held = abs(ocp.feedforward(dyn0, ref).motor()["motor_torque"][-1]).max()
    dyn = _rated_2r(continuous_torque=0.5 * float(held))
    fit = ocp.feedforward(dyn, ref).fit_to_limits(method="uniform", dwell=10.0)
    assert not fit.ok and fit.status == "drive_infeasible"
    assert "motor_rms" in fit.message


def test_ur5_example_fails_on_rms_and_the_fit_passes(tmp_path):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "ur5_drives.py"
    spec = importlib.util.spec_from_file_location("ur5_drives", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.main(["--out", str(tmp_path)])
    table, fit = out["table"], out["fit"]
    c = table.check(mod.DWELL)
    assert not c.ok and {v["kind"] for v in c.violations} == {"motor_rms"}
    assert (table.peaks()["torque"] <= table.limits.effort).all()  # joint limits hold
    assert fit.ok and fit.table.check(mod.DWELL).ok
    e = fit.table.electrical_energy(True, dwell=mod.DWELL).sum()
    assert 0 < e < fit.table.electrical_energy(False, dwell=mod.DWELL).sum()
    assert "motor_torque[shoulder_lift_joint] [N*m]" in (tmp_path / "ur5_drives.csv").read_text()


def test_cli_drive_flags_solve_and_show(tmp_path, capsys):
    from ocp.experiments.cli import main

    common = ["planar_2r", "--drive", "gear_ratio=50", "--drive", "torque_constant=0.1"]
    assert main(["show", *common, "--drive", "rotor_inertia=1e-5"]) == 0
    out = capsys.readouterr().out
    assert "drive: r 50" in out and "r^2 J_m 0.025" in out
    argv = ["solve", *common, "--drive", "resistance=0.4", "--q0=-1.5708,0", "--qT", "0.5,1.0"]
    argv += ["--T", "2", "--N", "20", "--objective", "electrical_energy"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert "J" in capsys.readouterr().out
    bad = ["solve", "planar_2r", "--drive", "gear_ratio=-5", "--q0=0,0", "--qT", "1,1"]
    assert main([*bad, "--T", "1", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "model.drives.gear_ratio" in err and "--drive gear_ratio=VALUE" in err


def test_a_table_of_a_robot_with_some_drives_or_no_torque_constant(tmp_path):
    """A newcomer's trial: a drive on one joint only (or without k_t) made feedforward
    raise "extra 'motor_torque' contains NaN" from deep inside the Trajectory."""
    r = models.planar_2r().replace_joint("joint1", drive=models.Drive(gear_ratio=50.0))
    ref = ocp.reference([0, 0], [1, 1], v_max=1, a_max=2, j_max=10, robot=r)
    table = ocp.feedforward(models.derive(r), ref)
    m = table.motor()
    assert np.isnan(m["motor_torque"][:, 1]).all() and np.isfinite(m["motor_torque"][:, 0]).all()
    np.testing.assert_allclose(m["motor_speed"][:, 0], 50.0 * ref.qd[:, 0])
    assert "motor_torque" not in table.trajectory.extra  # undefined for joint2: not exported
    table.to_csv(tmp_path / "t.csv")
    assert table.check().ok
