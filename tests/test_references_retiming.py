"""ocp.retime: time-optimal retiming along a path, against toppra and Pinocchio.

toppra (the test extra) is the oracle for the duration where it applies (no friction, no
jerk); Pinocchio's rnea (plus the friction law) is the oracle for the torques of the
retimed samples.
"""

from __future__ import annotations

import numpy as np
import pytest

import models
import ocp
from models.errors import InputError
from ocp.references import retiming_nlp
from ocp.references.retiming import RetimeInfeasible
from tests import robots

Q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
QT = np.array([1.5, -1.2, 1.0, 0.6, -0.5, 1.0])
#: Efforts low enough that torque binds on the UR5 line (the URDF's 150/28 N·m do not).
TIGHT = [150.0, 66.0, 20.0, 28.0, 28.0, 28.0]
FRICTION = {
    "shoulder_pan_joint": (8.0, 4.0),
    "shoulder_lift_joint": (8.0, 4.0),
    "elbow_joint": (5.0, 3.0),
}


@pytest.fixture(scope="module")
def ur5_rigid():
    robot, _ = robots.ur5(friction=False)
    return robot, models.derive(robot)


@pytest.fixture(scope="module")
def ur5_friction(tmp_path_factory):
    """The UR5 from a copy of its URDF with <dynamics damping friction> on three joints."""
    text = robots.urdf_path("ur5").read_text()
    for name, (b, fc) in FRICTION.items():
        head = f'<joint name="{name}" type="revolute">'
        i = text.index(head)
        j = text.index('<dynamics damping="0.0" friction="0.0"/>', i)
        text = text[:j] + f'<dynamics damping="{b}" friction="{fc}"/>' + text[j + 40 :]
    path = tmp_path_factory.mktemp("urdf") / "ur5_friction.urdf"
    path.write_text(text)
    robot = models.from_urdf(path, tip="tool0")
    assert robot.joints[0].viscous == 8.0 and robot.joints[2].coulomb == 3.0
    return robot, models.derive(robot)


@pytest.fixture(scope="module")
def pin_ur5():
    return robots.pin_model("ur5")


def line(robot) -> ocp.Trajectory:
    """The straight joint-space line Q0 → QT as a two-sample Hermite trajectory."""
    d = QT - Q0
    return ocp.Trajectory([0.0, 1.0], [Q0, QT], [d, d], joint_names=robot.joint_names)


def pin_tau(pin_ur5, traj, robot=None) -> np.ndarray:
    """τ by pin.rnea per sample, plus the friction law b q̇ + f_c tanh(q̇/ε) of ``robot``."""
    import pinocchio as pin

    model, data = pin_ur5
    tau = np.array([pin.rnea(model, data, q, v, a) for q, v, a in zip(traj.q, traj.qd, traj.qdd)])
    if robot is not None:
        b = np.array([j.viscous for j in robot.joints])
        fc = np.array([j.coulomb for j in robot.joints])
        tau += b * traj.qd + fc * np.tanh(traj.qd / 0.01)
    return tau


def toppra_duration(lim, N: int) -> float:
    """toppra's duration on the same line and limits (interpolation discretisation)."""
    import pinocchio as pin
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as tc

    ta.setup_logging("WARNING")
    model, data = robots.pin_model("ur5")
    path = ta.SplineInterpolator([0.0, 1.0], np.array([Q0, QT]), bc_type="natural")
    cons = [
        tc.JointVelocityConstraint(np.c_[-lim.velocity, lim.velocity]),
        tc.JointAccelerationConstraint(np.c_[-lim.acceleration, lim.acceleration]),
        tc.JointTorqueConstraint(
            lambda q, v, a: pin.rnea(model, data, q, v, a),
            np.c_[-lim.effort, lim.effort],
            np.zeros(6),
        ),
    ]
    for c in cons[1:]:
        c.set_discretization_type(tc.DiscretizationType.Interpolation)
    inst = algo.TOPPRA(cons, path, gridpoints=np.linspace(0.0, 1.0, N + 1))
    return float(inst.compute_trajectory(0.0, 0.0).duration)


def dense_ratios(traj, lim, tau) -> dict[str, float]:
    return {
        "velocity": float(np.max(np.abs(traj.qd) / lim.velocity)),
        "acceleration": float(np.max(np.abs(traj.qdd) / lim.acceleration)),
        "effort": float(np.max(np.abs(tau) / lim.effort)),
    }


def off_line(traj) -> float:
    """Largest distance [rad] of the samples from the line Q0 → QT."""
    d = QT - Q0
    lam = (traj.q - Q0) @ d / (d @ d)
    return float(np.abs(traj.q - Q0 - lam[:, None] * d).max())


# ---------------------------------------------------------------------------- toppra
@pytest.mark.parametrize("effort", ["urdf", "tight"])
def test_duration_matches_toppra(ur5_rigid, pin_ur5, effort):
    robot, dyn = ur5_rigid
    lim = robot.limits.replace(acceleration=5.0)
    if effort == "tight":
        lim = lim.replace(effort=TIGHT)
    fast = ocp.retime(dyn, line(robot), limits=lim)
    oracle = toppra_duration(lim, 1000)
    assert toppra_duration(lim, 2000) == pytest.approx(oracle, rel=1e-4)  # converged
    assert fast.meta["duration"] == pytest.approx(oracle, rel=5e-3)
    assert fast.duration == pytest.approx(fast.meta["duration"], abs=1e-12)
    # acceptance 2: the 1 kHz samples hold the limits (τ from Pinocchio), on the line
    r = dense_ratios(fast, lim, pin_tau(pin_ur5, fast))
    assert max(r.values()) <= 1 + 1e-3, r
    assert max(r.values()) >= 0.99  # and the binding one is reached
    assert off_line(fast) <= 1e-6
    assert np.allclose(fast.q[[0, -1]], [Q0, QT], atol=1e-12)
    assert fast.meta["verdict"]["ok"]
    kinds = set(fast.meta["binding"]["kind"])
    assert ("effort" in kinds) == (effort == "tight")


def test_ruckig_reference_path_is_kept_and_faster(ur5_rigid, pin_ur5):
    robot, dyn = ur5_rigid
    lim = robot.limits.replace(acceleration=5.0, effort=TIGHT)
    ref = ocp.reference(Q0, QT, v_max=1.0, a_max=1.0, j_max=5.0, sync="phase", robot=robot)
    fast = ocp.retime(dyn, ref, limits=lim)
    assert fast.duration < ref.duration
    # the same path: each sample is the reference at the path parameter s
    q = ref.sample(np.asarray(fast.extra["s"])).q
    assert np.abs(fast.q - q).max() <= 1e-12
    assert off_line(fast) <= 1e-6
    r = dense_ratios(fast, lim, pin_tau(pin_ur5, fast))
    assert max(r.values()) <= 1 + 1e-3
    # exact sampling: off-grid times evaluate the path, not an interpolation of samples
    t = np.linspace(0.0, fast.duration, 777)
    off = fast.sample(t)
    assert np.abs(off.q - ref.sample(np.asarray(off.extra["s"])).q).max() <= 1e-12
    assert np.allclose(off.tau, dyn.inverse_dynamics(off.q, off.qd, off.qdd), atol=1e-9)
    assert fast.meta["source"] == "retime" and fast.meta["path_source"] == "ruckig"
    g = fast.meta["grid"]
    assert g["N"] == 100 and len(g["s"]) == len(g["t"]) == 101


# ---------------------------------------------------------------------------- friction
def test_friction_limits_hold_and_ignoring_it_breaks_them(ur5_rigid, ur5_friction, pin_ur5):
    rigid, dyn0 = ur5_rigid
    robot, dyn = ur5_friction
    lim = rigid.limits.replace(acceleration=5.0, effort=TIGHT)
    path = line(robot)
    naive = ocp.retime(dyn0, path, limits=lim)
    broken = np.abs(pin_tau(pin_ur5, naive, robot)) / lim.effort
    assert broken.max() > 1.1  # the frictionless timing needs 30 % more than the limit
    fast = ocp.retime(dyn, path, limits=lim)
    r = dense_ratios(fast, lim, pin_tau(pin_ur5, fast, robot))
    assert max(r.values()) <= 1 + 1e-3, r
    assert r["effort"] >= 0.99
    assert fast.duration > naive.duration
    assert off_line(fast) <= 1e-6
    assert fast.meta["verdict"]["ok"], fast.meta["verdict"]


# ---------------------------------------------------------------------------- jerk
def test_jerk_limit_holds_between_the_free_and_the_uniform_durations(ur5_rigid, pin_ur5):
    robot, dyn = ur5_rigid
    lim = robot.limits.replace(acceleration=5.0, effort=TIGHT)
    J = 50.0
    ref = ocp.reference(Q0, QT, v_max=lim.velocity, a_max=5.0, j_max=J, sync="phase", robot=robot)
    uniform = ocp.feedforward(dyn, ref, limits=lim).fit_to_limits(method="uniform")
    assert uniform.ok
    free = ocp.retime(dyn, ref, limits=lim)
    smooth = ocp.retime(dyn, ref, limits=lim, jerk=J)
    assert free.duration <= smooth.duration <= uniform.reference.duration
    h = 1.0 / smooth.meta["rate"]
    dt = np.diff(smooth.t)
    assert np.allclose(dt[:-1], h)
    fd = np.diff(smooth.q[:-1], 3, axis=0) / h**3  # the uniform samples (the last is off-grid)
    assert np.abs(fd).max() <= J * (1 + 1e-2)
    assert np.abs(smooth.extra["jerk"]).max() <= J * (1 + 1e-6)
    r = dense_ratios(smooth, lim, pin_tau(pin_ur5, smooth))
    assert max(r.values()) <= 1 + 1e-3
    assert off_line(smooth) <= 1e-6
    assert np.abs(smooth.qdd[[0, -1]]).max() <= 1e-9  # rest to rest, s̈ = 0 at both ends
    v = smooth.meta["verdict"]
    assert v["ok"] and [c["name"] for c in v["checks"]] == ["limits", "converged"]


def test_a_sweep_over_limits_reuses_the_nlp(ur5_rigid):
    robot, dyn = ur5_rigid
    ref = ocp.reference(Q0, QT, v_max=1.0, a_max=1.0, j_max=5.0, sync="phase", robot=robot)
    lim = robot.limits.replace(acceleration=5.0, effort=TIGHT)
    durations, solvers = [], []
    for J in (30.0, 60.0):
        durations.append(ocp.retime(dyn, ref, limits=lim, jerk=J, grid=40).duration)
        key = next(reversed(retiming_nlp._CACHE))  # the last used
        solvers.append((key, retiming_nlp._CACHE[key][0]))
    assert solvers[0][0][0] == "jerk" and solvers[1][0] == solvers[0][0]
    assert solvers[1][1] is solvers[0][1]  # built once, re-solved with new parameters
    assert durations[1] < durations[0]


# ---------------------------------------------------------------------------- odd paths
def test_path_that_stops_midway_is_handled(ur5_rigid, pin_ur5):
    robot, dyn = ur5_rigid
    mid = 0.5 * (Q0 + QT) + np.array([0.3, 0.2, -0.2, 0.0, 0.1, 0.0])
    ref = ocp.reference_through(
        [Q0, mid, QT], v_max=1.0, a_max=2.0, j_max=10.0, mode="stop", robot=robot
    )
    i = int(np.argmin(np.abs(ref.q - mid).sum(axis=1)))
    assert np.abs(ref.qd[i]).max() <= 1e-9  # q'(s) = 0 inside the path
    lim = robot.limits.replace(acceleration=5.0, effort=TIGHT)
    fast = ocp.retime(dyn, ref, limits=lim)
    assert fast.duration < ref.duration and fast.meta["verdict"]["ok"]
    r = dense_ratios(fast, lim, pin_tau(pin_ur5, fast))
    assert max(r.values()) <= 1 + 1e-3
    k = int(np.argmin(np.abs(fast.q - mid).sum(axis=1)))  # it passes the waypoint...
    assert np.abs(fast.q[k] - mid).max() <= 1e-2
    assert np.abs(fast.qd[k]).max() <= 0.05  # ...nearly at rest (a corner needs a stop)


def test_dwell_costs_no_time(ur5_rigid):
    robot, dyn = ur5_rigid
    d = QT - Q0
    dwell = ocp.Trajectory(
        [0.0, 1.0, 2.0, 3.0],
        [Q0, Q0 + 0.5 * d, Q0 + 0.5 * d, QT],
        [d, 0 * d, 0 * d, d],
        joint_names=robot.joint_names,
    )
    lim = robot.limits.replace(acceleration=5.0)
    fast = ocp.retime(dyn, dwell, limits=lim, grid=120)
    assert fast.meta["verdict"]["ok"]
    assert np.abs(fast.qd).max() <= lim.velocity.max() * (1 + 1e-9)


def test_gravity_infeasible_path_says_where(ur5_rigid):
    robot, dyn = ur5_rigid
    lim = robot.limits.replace(acceleration=5.0, effort=[150.0, 10.0, 20.0, 28.0, 28.0, 28.0])
    with pytest.raises(RetimeInfeasible, match="effort limit") as e:
        ocp.retime(dyn, line(robot), limits=lim)
    assert 0.0 <= e.value.s <= 1.0


# ---------------------------------------------------------------------------- bad input
def test_bad_input_names_the_field(ur5_rigid):
    robot, dyn = ur5_rigid
    path = line(robot)
    with pytest.raises(InputError) as e:
        ocp.retime(dyn, path, limits=robot.limits.replace(velocity=-1.0))
    assert "velocity" in str(e.value)
    with pytest.raises(InputError) as e:
        ocp.retime(dyn, path, jerk=-50.0)
    assert e.value.field.startswith("retime: jerk") and e.value.rule == "> 0"
    with pytest.raises(InputError) as e:
        ocp.retime(dyn, path[:1])
    assert e.value.field == "retime: traj" and "2 samples" in e.value.rule
    with pytest.raises(InputError) as e:
        ocp.retime(dyn, path.replace(interpolation="linear"))
    assert "corners" in str(e.value)
    with pytest.raises(InputError) as e:
        ocp.retime(dyn, path, rate=0.0)
    assert e.value.field == "retime: rate"
    with pytest.raises(InputError) as e:
        ocp.retime(dyn, path, grid=1)
    assert e.value.field == "retime: grid"
    with pytest.raises(InputError) as e:
        ocp.retime(dyn, path, grid=[0.0, 0.7, 0.5, 1.0])
    assert e.value.field == "retime: grid"
    with pytest.raises(InputError) as e:
        ocp.retime(dyn, path, sd0=-1.0)
    assert e.value.field == "retime: sd0"
    with pytest.raises(InputError):
        ocp.retime(models.derive(models.planar_2r()), path)


# ---------------------------------------------------------------------------- integration
@pytest.fixture(scope="module")
def rated_2r():
    robot = models.planar_2r().with_joint_values(
        limits=models.JointLimits(lower=-3, upper=3, velocity=3.0, effort=40.0)
    )
    return robot, models.derive(robot)


def test_fit_to_limits_retimes_by_default_and_beats_the_uniform_stretch(rated_2r):
    robot, dyn = rated_2r
    ref = ocp.reference([0.0, 0.0], [1.5, -1.0], a_max=30.0, j_max=300.0, robot=robot)
    table = ocp.feedforward(dyn, ref)
    assert not table.check().ok
    uniform = table.fit_to_limits(method="uniform")
    fit = table.fit_to_limits()
    assert uniform.status == "stretched" and fit.status == "retimed" and fit.ok
    assert fit.reference.duration < uniform.reference.duration
    assert fit.k == pytest.approx(fit.reference.duration / ref.duration)
    assert fit.table.check().ok and fit.table.limits == table.limits
    assert fit.reference.meta["source"] == "retime"
    kin = fit.reference.meta["limits"]  # within the reference's own kinematic bounds
    assert kin["acceleration"] == [30.0, 30.0] and kin["jerk"] == [300.0, 300.0]
    assert np.abs(fit.reference.extra["jerk"]).max() <= 300.0 * (1 + 1e-9)
    assert np.allclose(np.diff(fit.table.trajectory.t), 1e-3)  # on the table's grid
    with pytest.raises(InputError, match="method"):
        table.fit_to_limits(method="fast")


def test_spec_retime_and_cli_flag(tmp_path, rated_2r):
    from ocp.experiments import run_experiment, validate
    from ocp.experiments.arguments import build_parser

    opts = {"q0": [0.0, 0.0], "qT": [1.5, -1.0], "v_max": 3.0, "a_max": 30.0, "j_max": 300.0}
    spec = {
        "name": "retime",
        "model": {"builtin": "planar_2r"},
        "task": {"kind": "feedforward", "feedforward": {**opts, "rate": 200.0, "retime": True}},
        "outputs": {"plots": [], "formats": ["npz"]},
    }
    assert validate(spec).data["task"]["feedforward"]["retime"] is True
    res = run_experiment(spec, tmp_path / "out", workers=1, progress=False)
    (row,) = res.rows
    assert row["status"] == "ok", row["message"]
    assert row["fit"]["status"] in ("retimed", "feasible")
    args = build_parser().parse_args(
        [
            "feedforward",
            "planar_2r",
            "--q0",
            "0,0",
            "--qT",
            "1,1",
            "--v-max",
            "1",
            "--a-max",
            "2",
            "--j-max",
            "10",
            "--retime",
        ]
    )
    assert args.retime is True


def test_no_finite_limit_is_an_input_error_not_a_microsecond_timing():
    """A newcomer's trial: the 2R (no limits) came back in 2.25e-6 s with the verdict ok."""
    dyn = models.derive(models.planar_2r())
    ref = ocp.reference([0, 0], [1, 1], v_max=1, a_max=1, j_max=5)
    with pytest.raises(models.InputError, match="no velocity, acceleration or effort") as e:
        ocp.retime(dyn, ref)
    assert e.value.field == "retime: limits"


def test_a_retiming_slower_than_its_feasible_input_fails_its_verdict():
    """A newcomer's trial: a jerk-limited retiming of a waypoint chain that already held
    a = 6 and j = 40 came back slower than the input, with the verdict ok."""
    robot, _ = robots.ur5()
    dyn = models.derive(robot)
    W = [
        [0, -1.5708, 1.5708, 0, 0, 0],
        [0.8, -1, 1.2, -0.4, 0.6, 0.5],
        [1.6, -0.6, 0.6, 0.3, -0.4, 1.2],
        [0.4, -1.2, 1.8, 0, 0.3, -0.5],
    ]
    ref = ocp.reference_through(W, a_max=6.0, j_max=40.0, robot=robot, mode="pass")
    r = ocp.retime(dyn, ref, limits=robot.limits.replace(acceleration=6.0), jerk=40.0)
    verdict = r.meta["verdict"]
    if r.meta["duration"] > ref.duration * (1 + 1e-6):
        assert not verdict["ok"] and "slower than its input" in verdict["status"]
    else:
        assert "faster" not in [c["name"] for c in verdict["checks"]]
