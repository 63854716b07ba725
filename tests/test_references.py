"""ocp.reference / ocp.reference_through: ruckig oracles, exact vectorised sampling, errors."""

from __future__ import annotations

import importlib
import socket

import numpy as np
import pytest
import ruckig

import models
import ocp
from ocp.references.ruckig_profiles import RuckigProfiles, pass_velocities, stretched
from ocp.trajectory import Trajectory, uniform_times

SYNCS = [
    ruckig.Synchronization.Time,
    ruckig.Synchronization.Phase,
    ruckig.Synchronization.No,
    ruckig.Synchronization.TimeIfNecessary,
]


# ---------------------------------------------------------------------------- oracles
@pytest.mark.parametrize(
    "qT, v, a, j, duration",
    [
        (1.0, 1.0, 1.0, 1.0, 4 * 0.5 ** (1 / 3)),  # 3.1748...
        (10.0, 2.0, 4.0, 20.0, 5.7),
        (10.0, 1.0, 4.0, 2.0, 11.414214),
    ],
)
def test_duration_oracles(qT, v, a, j, duration):
    tr = ocp.reference([0.0], [qT], v_max=v, a_max=a, j_max=j)
    assert tr.meta["duration"] == pytest.approx(duration, abs=1e-6)
    assert tr.duration == pytest.approx(duration, abs=1e-6)
    assert tr.q[0, 0] == 0.0 and tr.q[-1, 0] == pytest.approx(qT, abs=1e-12)
    # limits respected; the binding one is reached
    assert np.abs(tr.qd).max() <= v + 1e-12
    assert np.abs(tr.qdd).max() <= a + 1e-12
    assert np.abs(tr.extra["jerk"]).max() <= j + 1e-12
    assert tr.meta["source"].startswith("ruckig")


def test_sampling_rate_and_discrete_grid():
    tr = ocp.reference([0.0], [1.0], v_max=1, a_max=1, j_max=1, rate=250.0)
    assert np.allclose(np.diff(tr.t)[:-1], 1 / 250.0)
    assert tr.t[-1] == tr.meta["duration"]
    assert np.diff(tr.t)[-1] < 1 / 250.0  # the end point is included
    d = ocp.reference([0.0], [1.0], v_max=1, a_max=1, j_max=1, rate=250.0, discrete=True)
    assert np.allclose(np.diff(d.t), 1 / 250.0, rtol=1e-9, atol=0)
    assert d.meta["duration"] >= tr.meta["duration"]
    assert d.meta["duration"] - tr.meta["duration"] < 1 / 250.0
    assert d.q[-1, 0] == pytest.approx(1.0, abs=1e-12)
    assert uniform_times(1.0, 10.0).size == 11


# ---------------------------------------------------------------------------- evaluation
def _random_ruckig(rng, sync):
    n = int(rng.integers(1, 8))
    vmax = rng.uniform(0.5, 3, n)
    amax = rng.uniform(0.5, 5, n)
    jmax = rng.uniform(0.5, 20, n)
    inp = ruckig.InputParameter(n)
    inp.current_position = rng.uniform(-2, 2, n).tolist()
    inp.target_position = rng.uniform(-2, 2, n).tolist()
    # beyond the limits sometimes: exercises ruckig's brake pre-trajectory
    inp.current_velocity = (rng.uniform(-1.2, 1.2, n) * vmax).tolist()
    inp.current_acceleration = (rng.uniform(-1.1, 1.1, n) * amax).tolist()
    inp.target_velocity = (rng.uniform(-0.5, 0.5, n) * vmax).tolist()
    inp.target_acceleration = (rng.uniform(-0.2, 0.2, n) * amax).tolist()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
        vmax.tolist(),
        amax.tolist(),
        jmax.tolist(),
    )
    inp.synchronization = sync
    tr = ruckig.Trajectory(n)
    try:
        res = ruckig.Ruckig(n).calculate(inp, tr)
    except ruckig.RuckigError:
        return None
    return tr if res == ruckig.Result.Working else None


def _at_time(tr, ts):
    out = np.array([np.array(tr.at_time(float(x))) for x in ts])  # (M, 3, n)
    return out[:, 0], out[:, 1], out[:, 2]


def test_vectorised_profiles_match_at_time():
    rng = np.random.default_rng(7)
    checked = brakes = 0
    worst = 0.0
    for trial in range(160):
        tr = _random_ruckig(rng, SYNCS[trial % 4])
        if tr is None:
            continue
        prof = RuckigProfiles([tr])
        ts = np.concatenate(
            [
                np.linspace(0, tr.duration * 1.05, 150),
                rng.uniform(0, tr.duration, 50),
                [tr.duration],
            ]
        )
        got = prof.evaluate(ts)
        want = _at_time(tr, ts)
        worst = max(worst, *(np.abs(g - w).max() for g, w in zip(got[:3], want)))
        checked += 1
        brakes += any(p.brake.duration > 0 for p in tr.profiles[0])
    assert checked > 100 and brakes > 20
    assert worst <= 1e-12


def test_compiled_and_numpy_profiles_agree_to_the_bit():
    """The C kernel (used when a compiler is there) and the numpy path (without one) make
    the same bits, brakes and chained segments included, for unsorted times too."""
    reference_module = importlib.import_module("ocp.references.ruckig_profiles")

    rng = np.random.default_rng(11)
    assert reference_module._kernel() is not None  # the CI machine has a compiler
    trs = [tr for tr in (_random_ruckig(rng, SYNCS[k % 4]) for k in range(60)) if tr]
    by_n: dict = {}
    for tr in trs:
        by_n.setdefault(tr.degrees_of_freedom, []).append(tr)
    brakes = 0
    for group in by_n.values():
        for prof in (RuckigProfiles(group[:1]), RuckigProfiles(group)):
            ts = rng.uniform(-0.1, prof.duration * 1.05, 3000)  # unsorted, beyond both ends
            got = prof.evaluate(ts)
            block = np.empty((4, prof.n_dof, ts.size))
            order = np.argsort(ts, kind="stable")
            prof._evaluate_numpy(ts[order], block)
            for k in range(4):
                want = np.empty_like(block[k].T)
                want[order] = block[k].T
                assert np.array_equal(got[k], want), k
            brakes += int(np.any(prof.brake_duration > 0))
    assert brakes > 3


def test_jerk_is_derivative_of_acceleration():
    tr = ocp.reference(
        [0.0, 1.0],
        [1.0, -0.5],
        v_max=[1, 2],
        a_max=[2, 1],
        j_max=[5, 3],
        qd0=[0.3, 0],
        qdT=[0, -0.2],
        rate=2000,
    )
    dqdd = np.gradient(tr.qdd, tr.t, axis=0)
    jerk = tr.extra["jerk"]
    # away from the jerk switches the finite difference equals the piecewise-constant jerk
    smooth = np.all(np.abs(np.diff(jerk, axis=0)) == 0, axis=1)
    ok = smooth[1:] & smooth[:-1]
    assert ok.sum() > 100
    assert np.allclose(dqdd[1:-1][ok[: len(dqdd) - 2]], jerk[1:-1][ok[: len(dqdd) - 2]], atol=1e-6)


def test_sample_is_exact_between_samples():
    tr = ocp.reference([0.0, 0.5], [1.0, -1.0], v_max=1, a_max=2, j_max=4, qdd0=[0.5, 0], rate=100)
    t = np.linspace(0, tr.duration, 777)
    s = tr.sample(t)
    q, qd, qdd, jerk = tr.interpolation.evaluate(t)
    assert (
        np.array_equal(s.q, q)
        and np.array_equal(s.qd, qd)
        and np.array_equal(s.extra["jerk"], jerk)
    )


def test_reference_through_chains_segments_and_matches_at_time():
    W = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, -0.2], [1.5, -0.5, 0.4], [0.2, 0.1, 0.4]])
    lim = dict(v_max=[1.0, 1.5, 2.0], a_max=[2.0, 3.0, 2.5], j_max=[10.0, 8.0, 12.0])
    stop = ocp.reference_through(W, **lim)
    durs = stop.meta["segment_durations"]
    assert len(durs) == 3 and stop.meta["duration"] == pytest.approx(sum(durs))
    # at rest exactly at each interior waypoint
    ends = np.cumsum(durs)[:-1]
    s = stop.sample(ends)
    assert np.allclose(s.q, W[1:-1], atol=1e-12) and np.allclose(s.qd, 0, atol=1e-12)
    # each segment equals ruckig's own at_time (local time)
    prof = stop.interpolation
    rng = np.random.default_rng(0)
    for k in range(3):
        n = 3
        inp = ruckig.InputParameter(n)
        inp.current_position, inp.target_position = W[k].tolist(), W[k + 1].tolist()
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
            lim["v_max"],
            lim["a_max"],
            lim["j_max"],
        )
        tr = ruckig.Trajectory(n)
        ruckig.Ruckig(n).calculate(inp, tr)
        tl = rng.uniform(0, tr.duration, 60)
        got = prof.evaluate(prof.starts[k] + tl)
        want = _at_time(tr, (prof.starts[k] + tl) - prof.starts[k])
        for g, w in zip(got[:3], want):
            assert np.abs(g - w).max() <= 1e-12
    # pass-through is faster and keeps moving at the interior waypoints
    pas = ocp.reference_through(W, mode="pass", **lim)
    assert pas.meta["duration"] < stop.meta["duration"]
    V = np.array(pas.meta["waypoint_velocities"])
    assert np.any(V[1:-1] != 0)
    s = pas.sample(np.cumsum(pas.meta["segment_durations"])[:-1])
    assert np.allclose(s.q, W[1:-1], atol=1e-12)
    assert np.allclose(s.qd, V[1:-1], atol=1e-12)
    assert np.all(np.abs(pas.qd) <= np.array(lim["v_max"]) + 1e-12)


def test_pass_velocity_heuristic():
    W = np.array([[0.0, 0.0], [1.0, 1.0], [3.0, 0.0], [4.0, 0.0]])
    v = pass_velocities(W, np.array([1.0, 1.0, 1.0]), np.array([1.5, 5.0]))
    # joint 0: slopes 1, 2 -> harmonic mean 4/3; then 2, 1 -> 4/3
    assert v[1, 0] == pytest.approx(4 / 3) and v[2, 0] == pytest.approx(4 / 3)
    # joint 1: reverses at waypoint 1 -> 0; rests after waypoint 2 -> 0
    assert v[1, 1] == 0 and v[2, 1] == 0
    # clipped to the limit
    assert np.all(pass_velocities(W * 10, np.ones(3), np.array([1.0, 1.0])) <= 1.0)
    assert np.all(v[[0, -1]] == 0)


def test_sync_modes():
    lim = dict(v_max=1.0, a_max=1.0, j_max=1.0)
    t = ocp.reference([0.0, 0.0], [1.0, 0.2], sync="time", **lim)
    nosync = ocp.reference([0.0, 0.0], [1.0, 0.2], sync="none", **lim)
    # without synchronisation joint 1 finishes early and then holds
    i = np.searchsorted(nosync.t, 2.0)
    assert nosync.qd[i, 1] == 0.0 and nosync.q[i, 1] == pytest.approx(0.2)
    assert abs(t.qd[i, 1]) > 0
    phase = ocp.reference([0.0, 0.0], [1.0, 0.2], sync="phase", **lim)
    # phase synchronisation moves on a straight line in joint space
    assert np.allclose(phase.q[:, 1], 0.2 * phase.q[:, 0], atol=1e-9)
    md = ocp.reference([0.0], [1.0], minimum_duration=5.0, **lim)
    assert md.meta["duration"] == pytest.approx(5.0)


def test_robot_defaults_names_units_and_limits():
    robot = models.slider() if hasattr(models, "slider") else None
    r2 = models.planar_2r().with_joint_values(
        limits=models.JointLimits(lower=-2.0, upper=2.0, velocity=1.5)
    )
    tr = ocp.reference([-1.9, 0.0], [1.9, -1.0], a_max=3, j_max=10, robot=r2)
    assert tr.joint_names == r2.joint_names
    assert np.abs(tr.qd).max() == pytest.approx(1.5, rel=1e-9)
    assert tr.meta["model"] == r2.name and tr.meta["model_digest"] == r2.digest()
    assert tr.meta["reference_limits"]["velocity"] == [1.5, 1.5]
    assert "limits" not in tr.meta  # kinematic limits, not joint limits (one key each)
    with pytest.raises(ValueError, match="outside its limits"):
        ocp.reference([0.0, 0.0], [3.0, 0.0], a_max=3, j_max=10, robot=r2)
    with pytest.raises(
        ValueError, match=f"leaves joint .{r2.joint_names[0]}. position limits: q = 2.3"
    ):
        ocp.reference([1.9, 0.0], [0.0, 0.0], qd0=[1.5, 0], a_max=3, j_max=10, robot=r2)
    if robot is not None:
        s = ocp.reference([0.0], [0.5], v_max=1, a_max=1, j_max=1, robot=robot)
        assert s.joint_units == ["m"]
    d = models.derive(r2)
    assert (
        ocp.reference([0.0, 0.0], [1.0, -1.0], a_max=3, j_max=10, robot=d).joint_names
        == r2.joint_names
    )
    assert ocp.reference([0.0, 0.0], [1.0, -1.0], a_max=3, j_max=10, dyn=d).meta["model"] == r2.name
    with pytest.raises(ValueError, match="not both"):
        ocp.reference([0.0, 0.0], [1.0, -1.0], a_max=3, j_max=10, dyn=d, robot=r2)


def test_no_network_is_touched(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("network access attempted")

    monkeypatch.setattr(socket, "socket", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    W = np.array([[0.0, 0.0], [1.0, 0.5], [0.3, 1.0], [0.0, 0.0]])
    tr = ocp.reference_through(W, v_max=1, a_max=2, j_max=5, mode="pass")
    assert tr.n_samples > 10
    tr = ocp.reference([0, 0], [1, 1], v_max=1, a_max=2, j_max=5)
    assert tr.n_samples > 10
    tr2 = stretched(tr, 2.0)
    assert tr2.meta["duration"] == pytest.approx(2 * tr.meta["duration"], rel=1e-9)


def test_stretched_is_a_time_scaled_copy():
    tr = ocp.reference(
        [0.0, 0.3], [1.0, -0.4], v_max=[1, 2], a_max=[2, 1], j_max=[5, 3], qd0=[0.2, 0.0]
    )
    k = 1.7
    s = stretched(tr, k)
    assert s.meta["duration"] == pytest.approx(k * tr.meta["duration"], rel=1e-9)
    t = np.linspace(0, tr.duration, 50)
    a, b = tr.sample(t), s.sample(k * t)
    assert np.allclose(b.q, a.q, atol=1e-9)
    assert np.allclose(b.qd, a.qd / k, atol=1e-9)
    assert np.allclose(b.qdd, a.qdd / k**2, atol=1e-8)
    W = ocp.reference_through([[0.0], [1.0], [2.0]], v_max=1, a_max=1, j_max=1, mode="pass")
    assert stretched(W, 2.0).meta["duration"] == pytest.approx(2 * W.meta["duration"], rel=1e-9)
    with pytest.raises(ValueError, match="not made by"):
        stretched(ocp.Trajectory([0, 1], [[0.0], [1.0]]), 2.0)


# ---------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(v_max=0.0), "v_max for joint 'joint0' must be positive"),
        (dict(v_max=-1.0), "v_max for joint 'joint0' must be positive"),
        (dict(a_max=np.inf), "a_max for joint 'joint0' must be positive and finite"),
        (dict(j_max=np.nan), "j_max for joint 'joint0'"),
        (dict(v_max=[1.0, 2.0, 3.0]), r"v_max must have shape \(2,\)"),
        (dict(a_max=None), "a_max is required"),
        (dict(j_max=None), "j_max is required"),
        (dict(qd0=[0.0, 3.0]), "qd0 of joint 'joint1' is 3, beyond v_max = 2"),
        (dict(qdT=[-1.5, 0.0]), "qdT of joint 'joint0' is -1.5, beyond v_max = 1"),
        (dict(qddT=[0.0, 9.0]), "qddT of joint 'joint1' is 9, beyond a_max"),
        (dict(sync="fastest"), "sync must be one of"),
        (dict(rate=0.0), "rate must be > 0"),
        (dict(minimum_duration=-1.0), "minimum_duration must be >= 0"),
        (dict(qd0=[np.nan, 0.0]), "qd0 must be finite"),
        # a state that will inevitably overshoot the velocity limit
        (dict(qd0=[0.9, 0.0], qdd0=[1.9, 0.0]), "joint 'joint0' will inevitably reach a velocity"),
        # a target that cannot be reached from below the velocity limit
        (
            dict(qdT=[0.9, 0.0], qddT=[2.0, 0.0], j_max=[0.5, 5.0]),
            "joint 'joint0' will inevitably have reached a velocity",
        ),
    ],
)
def test_bad_inputs_raise_clear_errors(kwargs, match):
    base = dict(v_max=[1.0, 2.0], a_max=[2.0, 3.0], j_max=[1.0, 5.0])
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ocp.reference([0.0, 0.0], [1.0, 1.0], **base)


def test_bad_shapes_and_waypoints():
    with pytest.raises(ValueError, match=r"qT must have shape \(2,\)"):
        ocp.reference([0.0, 0.0], [1.0, 1.0, 1.0], v_max=1, a_max=1, j_max=1)
    with pytest.raises(ValueError, match="q0 must be finite"):
        ocp.reference([np.inf, 0.0], [1.0, 1.0], v_max=1, a_max=1, j_max=1)
    with pytest.raises(ValueError, match="at least 2 rows"):
        ocp.reference_through([[0.0, 1.0]], v_max=1, a_max=1, j_max=1)
    with pytest.raises(ValueError, match="mode must be one of"):
        ocp.reference_through([[0.0], [1.0]], v_max=1, a_max=1, j_max=1, mode="blend")
    with pytest.raises(ValueError, match="waypoints contains NaN"):
        ocp.reference_through([[0.0], [np.nan]], v_max=1, a_max=1, j_max=1)
    with pytest.raises(ValueError, match=r"q0 must have shape \(2,\)"):
        ocp.reference([0.0], [1.0], a_max=1, j_max=1, robot=models.planar_2r())
    with pytest.raises(ValueError, match="no velocity limit"):
        ocp.reference([0.0, 0.0], [1.0, 1.0], a_max=1, j_max=1, robot=models.planar_2r())
    with pytest.raises(ValueError, match="robot must be a models.Robot"):
        ocp.reference([0.0], [1.0], v_max=1, a_max=1, j_max=1, robot="ur5")


def test_zero_motion_gives_one_sample():
    tr = ocp.reference([0.5, 0.5], [0.5, 0.5], v_max=1, a_max=1, j_max=1)
    assert tr.meta["duration"] == 0.0 and tr.n_samples == 1
    assert np.all(tr.q == 0.5) and np.all(tr.qd == 0)


def test_sampling_is_order_free_and_arrays_are_shared_read_only():
    inp = ruckig.InputParameter(2)
    inp.current_position, inp.target_position = [0.0, 0.5], [1.0, -1.0]
    inp.current_velocity = [1.3, 0.0]  # beyond its limit: ruckig brakes first
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1.0, 1.0], [2.0, 2.0], [4.0, 4.0]
    rt = ruckig.Trajectory(2)
    ruckig.Ruckig(2).calculate(inp, rt)
    prof = RuckigProfiles([rt])
    assert np.any(prof.brake_duration > 0)
    rng = np.random.default_rng(3)
    t = rng.uniform(-0.1, prof.duration + 0.1, 500)
    shuffled = prof.evaluate(t)
    order = np.argsort(t)
    for a, b in zip(shuffled, prof.evaluate(t[order])):
        assert np.array_equal(a[order], b)
    for a, b in zip(shuffled[:3], _at_time(rt, t)):
        assert np.array_equal(a, b)
    tr = ocp.reference([0.0, 0.5], [1.0, -1.0], v_max=1, a_max=2, j_max=4)
    # the reference's arrays are read-only and shared by Trajectories made from them ...
    for a in (tr.t, tr.q, tr.qd, tr.qdd, tr.extra["jerk"]):
        assert not a.flags.writeable
    with pytest.raises(ValueError):
        tr.q[0, 0] = 1.0
    assert Trajectory(tr.t, tr.q, tr.qd).q is tr.q
    # ... while writable data (or a read-only view of it) is copied
    w = np.array(tr.q)
    view = w[:]
    view.setflags(write=False)
    copies = [Trajectory(tr.t, w), Trajectory(tr.t, view)]
    w[0, 0] = 99.0
    assert all(c.q[0, 0] == tr.q[0, 0] for c in copies)


def test_unsafe_cache_falls_back_to_numpy_with_a_warning(monkeypatch):
    from models import codegen

    reference_module = importlib.import_module("ocp.references.ruckig_profiles")
    want = ocp.reference([0.0, 0.0], [1.0, -0.5], v_max=1.0, a_max=2.0, j_max=10.0, rate=100.0)

    def unsafe(*a, **k):
        raise codegen.UnsafeCacheError("cache directory /x is writable by group or others")

    monkeypatch.setattr(codegen, "load_source", unsafe)
    reference_module._kernel.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match="numpy: cache directory"):
            assert reference_module._kernel() is None
        got = ocp.reference([0.0, 0.0], [1.0, -0.5], v_max=1.0, a_max=2.0, j_max=10.0, rate=100.0)
    finally:
        reference_module._kernel.cache_clear()
    for k in ("q", "qd", "qdd"):
        assert np.array_equal(getattr(got, k), getattr(want, k))
