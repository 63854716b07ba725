"""The Trajectory type: sampling with the declared interpolation, I/O, slicing, basics."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ocp.trajectory import Trajectory, joint_units_of


def _cubic(t):
    """q = (t³, 2 − t³/2), exact for cubic Hermite; qd, qdd its derivatives."""
    q = np.stack([t**3, 2 - t**3 / 2], axis=1)
    qd = np.stack([3 * t**2, -1.5 * t**2], axis=1)
    qdd = np.stack([6 * t, -3 * t], axis=1)
    return q, qd, qdd


@pytest.fixture
def traj():
    t = np.linspace(0.0, 2.0, 21)
    q, qd, qdd = _cubic(t)
    tau = np.stack([np.sin(t), np.cos(t)], axis=1)
    return Trajectory(
        t,
        q,
        qd,
        qdd,
        tau,
        joint_names=["shoulder", "slide"],
        joint_units=["rad", "m"],
        extra={"jerk": np.ones((21, 2)), "cost": np.arange(21.0)},
        meta={"source": "test", "model": "toy", "numbers": [1, 2.5]},
    )


# ---------------------------------------------------------------------- basics
def test_basics(traj):
    assert traj.n_dof == 2
    assert traj.n_samples == len(traj) == 21
    assert traj.duration == pytest.approx(2.0)
    assert "N=21" in repr(traj) and "source='test'" in repr(traj)
    assert Trajectory([0.5, 1.5], tau=[[1.0], [2.0]]).n_dof == 1
    assert Trajectory([0.5, 1.5], tau=[1.0, 2.0]).duration == 1.0  # (N,) promotes to (N, 1)


def test_arrays_are_read_only(traj):
    with pytest.raises(ValueError):
        traj.q[0, 0] = 1.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(t=[0, 1, 1], q=np.zeros((3, 1))), "strictly increasing"),
        (dict(t=[0, np.nan], q=np.zeros((2, 1))), "NaN"),
        (dict(t=[], q=np.zeros((0, 1))), "empty"),
        (dict(t=[0, 1]), "at least one"),
        (dict(t=[0, 1], q=np.zeros((3, 1))), "shape"),
        (dict(t=[0, 1], q=np.zeros((2, 2)), qd=np.zeros((2, 3))), r"qd must have shape \(2, 2\)"),
        (dict(t=[0, 1], q=[[0.0], [np.inf]]), "q contains NaN"),
        (dict(t=[0, 1], q=[["a"], ["b"]]), "numeric"),
        (dict(t=[0, 1], q=np.zeros((2, 2)), joint_names=["a"]), "joint_names"),
        (dict(t=[0, 1], q=np.zeros((2, 1)), joint_units=["deg"]), "joint_units"),
        (dict(t=[0, 1], q=np.zeros((2, 1)), interpolation="spline"), "interpolation"),
        (dict(t=[0, 1], q=np.zeros((2, 1)), extra={"x": np.zeros(3)}), "extra 'x'"),
    ],
)
def test_invalid(kwargs, match):
    t = kwargs.pop("t")
    with pytest.raises(ValueError, match=match):
        Trajectory(t, **kwargs)


# ---------------------------------------------------------------------- sampling
def test_sample_hermite_is_exact_for_cubics(traj):
    t_new = np.array([0.0, 0.03, 0.77, 1.234, 1.99, 2.0])
    s = traj.sample(t_new)
    q, qd, qdd = _cubic(t_new)
    np.testing.assert_allclose(s.q, q, atol=1e-13)
    np.testing.assert_allclose(s.qd, qd, atol=1e-13)  # Hermite of qd from (qd, qdd)
    np.testing.assert_allclose(s.qdd, qdd, atol=1e-13)  # qdd linear: exact for linear qdd
    assert s.interpolation == "hermite" and s.joint_names == traj.joint_names
    assert s.meta == traj.meta
    np.testing.assert_allclose(s.extra["cost"], 10 * t_new, atol=1e-12)  # extras linear


def test_sample_hermite_velocity_from_positions_only():
    t = np.linspace(0, 1, 6)
    q, qd, _ = _cubic(t)
    tr = Trajectory(t, q, qd)  # no qdd: qd is the derivative of the q Hermite cubic
    t_new = np.linspace(0, 1, 37)
    q2, qd2, _ = _cubic(t_new)
    s = tr.sample(t_new)
    np.testing.assert_allclose(s.q, q2, atol=1e-13)
    np.testing.assert_allclose(s.qd, qd2, atol=1e-12)


def test_sample_linear_and_zoh():
    t = np.array([0.0, 1.0, 3.0])
    tau = np.array([[0.0], [2.0], [-2.0]])
    lin = Trajectory(t, tau=tau, interpolation="linear").sample([0.5, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(lin.tau[:, 0], [1.0, 2.0, 0.0, -2.0])
    zoh = Trajectory(t, tau=tau, interpolation="zoh").sample([0.0, 0.99, 1.0, 2.9, 3.0])
    np.testing.assert_allclose(zoh.tau[:, 0], [0.0, 0.0, 2.0, 2.0, -2.0])
    # hermite with q but without qd falls back to linear for q
    h = Trajectory(t, q=tau).sample([0.5])
    np.testing.assert_allclose(h.q, [[1.0]])


def test_sample_callable_interpolation():
    calls = []

    def exact(t_new):
        calls.append(t_new.copy())
        return {"q": np.sin(t_new)[:, None], "qd": np.cos(t_new)[:, None], "phase": t_new}

    t = np.linspace(0, 1, 3)
    tr = Trajectory(t, np.sin(t)[:, None], np.cos(t)[:, None], interpolation=exact)
    s = tr.sample([0.1, 0.7])
    np.testing.assert_allclose(s.q[:, 0], np.sin([0.1, 0.7]))
    np.testing.assert_allclose(s.extra["phase"], [0.1, 0.7])
    assert len(calls) == 1  # one vectorised call, not one per sample


def test_sample_single_sample_and_errors(traj):
    one = Trajectory([1.0], q=[[3.0, 4.0]])
    np.testing.assert_allclose(one.sample([1.0]).q, [[3, 4]])
    with pytest.raises(ValueError, match="strictly increasing"):
        traj.sample([1.0, 0.5])  # the result is a Trajectory: t_new must increase
    with pytest.raises(ValueError, match="outside"):
        traj.sample([2.5])
    with pytest.raises(ValueError, match="outside"):
        traj.sample([-0.1])
    with pytest.raises(ValueError, match="non-empty and finite"):
        traj.sample([np.nan])
    with pytest.raises(ValueError, match="non-empty"):
        traj.sample([])


def test_resample(traj):
    r = traj.resample(100.0)
    assert r.n_samples == 201
    np.testing.assert_allclose(np.diff(r.t), 0.01, atol=1e-12)
    np.testing.assert_allclose(r.q, _cubic(r.t)[0], atol=1e-12)
    r3 = traj.resample(3.0)  # 2 s at 3 Hz: 0, 1/3, ..., 2 (end point appended)
    assert r3.t[-1] == pytest.approx(2.0) and r3.n_samples == 7
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError, match="rate"):
            traj.resample(bad)


def test_resample_is_capped_by_the_sample_count_before_any_work(traj, monkeypatch):
    """Issue 15 item 10: resample(rate) refuses a rate giving more than MAX_SAMPLES samples
    (InputError naming rate, the value and the count) before making any of them."""
    from models.errors import InputError
    from ocp import trajectory

    def no_grid(*a, **k):
        raise AssertionError("the grid was made before the cap was checked")

    monkeypatch.setattr(trajectory, "uniform_times", no_grid)
    with pytest.raises(InputError) as err:
        traj.resample(2.5e6)  # 2 s: 5,000,001 samples
    assert err.value.field == "Trajectory.resample: rate" and err.value.value == 2.5e6
    assert "5000001 samples" in str(err.value) and f"{trajectory.MAX_SAMPLES}" in str(err.value)
    monkeypatch.undo()
    assert traj.resample(4.9e5).n_samples == 980_001  # below the cap: unchanged


# ---------------------------------------------------------------------- slicing
def test_slicing(traj):
    s = traj[5:10]
    assert isinstance(s, Trajectory) and s.n_samples == 5
    np.testing.assert_array_equal(s.t, traj.t[5:10])
    np.testing.assert_array_equal(s.tau, traj.tau[5:10])
    np.testing.assert_array_equal(s.extra["jerk"], traj.extra["jerk"][5:10])
    assert s.duration == pytest.approx(traj.t[9] - traj.t[5])
    assert s.joint_units == ["rad", "m"] and s.meta == traj.meta
    assert traj[::10].n_samples == 3
    assert traj[3].n_samples == 1 and traj[3].t[0] == traj.t[3]
    assert traj[-1].t[0] == traj.t[-1]
    assert traj[-2].t[0] == traj.t[-2]
    b = traj.between(0.5, 1.0)
    assert b.t[0] >= 0.5 and b.t[-1] <= 1.0 and b.n_samples == 6


def test_replace(traj):
    r = traj.replace(tau=None, meta={"source": "x"}, interpolation="linear")
    assert r.tau is None and r.meta == {"source": "x"} and r.interpolation == "linear"
    np.testing.assert_array_equal(r.q, traj.q)
    with pytest.raises(ValueError, match="unknown field"):
        traj.replace(torque=1)


# ---------------------------------------------------------------------- I/O
def test_save_load_is_lossless(tmp_path, traj):
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(1e-3, 1.0, 50))
    arrays = {k: rng.normal(size=(50, 3)) * 10.0 ** rng.integers(-12, 12) for k in ("q", "qd")}
    tr = Trajectory(
        t,
        arrays["q"],
        arrays["qd"],
        None,
        rng.normal(size=(50, 3)),
        joint_names=["a", "b", "c"],
        joint_units=["rad", "m", "rad"],
        interpolation="zoh",
        extra={"frames": rng.normal(size=(50, 2, 4, 4))},
        meta={"source": "test", "nested": {"x": [1.5, None]}, "arr": np.arange(3)},
    )
    path = tr.save(tmp_path / "sub" / "run")  # suffix added, folders created
    assert path.suffix == ".npz" and path.exists()
    back = Trajectory.load(path)
    for k in ("t", "q", "qd", "tau"):
        np.testing.assert_array_equal(getattr(back, k), getattr(tr, k))  # bit-exact
    assert back.qdd is None
    np.testing.assert_array_equal(back.extra["frames"], tr.extra["frames"])
    assert back.joint_names == ["a", "b", "c"] and back.joint_units == ["rad", "m", "rad"]
    assert back.interpolation == "zoh"
    assert back.meta == {"source": "test", "nested": {"x": [1.5, None]}, "arr": [0, 1, 2]}
    assert not list(path.parent.glob("*.tmp"))  # atomic: no temporaries left


def test_save_callable_interpolation_falls_back(tmp_path):
    t = np.linspace(0, 1, 3)
    tr = Trajectory(t, np.zeros((3, 1)), np.zeros((3, 1)), interpolation=lambda s: {})
    assert Trajectory.load(tr.save(tmp_path / "a.npz")).interpolation == "hermite"


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        Trajectory.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="not a saved Trajectory"):
        Trajectory.load(tmp_path / "other.npz")


def test_to_csv_header_names_and_units(tmp_path, traj):
    path = traj.to_csv(tmp_path / "traj.csv")
    lines = path.read_text().splitlines()
    assert json.loads(lines[0][2:]) == traj.meta  # '# {meta}'
    header = lines[1].split(",")
    assert header[:3] == ["t [s]", "q[shoulder] [rad]", "q[slide] [m]"]
    assert "qd[slide] [m/s]" in header and "qdd[shoulder] [rad/s^2]" in header
    assert "tau[shoulder] [N*m]" in header and "tau[slide] [N]" in header
    assert "jerk[shoulder] [rad/s^3]" in header and "cost[0]" in header
    table = np.loadtxt(path, delimiter=",", skiprows=2)
    names, ref = traj.columns()
    assert names == header
    np.testing.assert_array_equal(table, ref)  # %.17g round-trips doubles exactly
    np.testing.assert_array_equal(table[:, 1:3], traj.q)
    plain = traj.to_csv(tmp_path / "plain.csv", comment_meta=False)
    assert plain.read_text().startswith("t [s],")


def test_joint_units_of():
    import models

    assert joint_units_of(models.cart_pole()) == ["m", "rad"]


# -------------------- bad inputs: an error that names the field, the value and the rule
def test_csv_units_are_per_joint_for_extras():
    import ocp

    t = np.linspace(0.0, 1.0, 3)
    z = np.zeros((3, 2))
    traj = ocp.Trajectory(
        t,
        z,
        tau=z,
        joint_names=["x", "theta"],
        joint_units=["m", "rad"],
        extra={"jerk": z, "tau_gravity": z, "power": z},
        meta={"units": {"power": "W"}},
    )
    names, _ = traj.columns()
    for want in (
        "jerk[x] [m/s^3]",
        "jerk[theta] [rad/s^3]",
        "tau_gravity[x] [N]",
        "tau_gravity[theta] [N*m]",
        "power[x] [W]",
        "power[theta] [W]",
    ):
        assert want in names, names


def test_trajectory_nan_names_sample_and_joint():
    import ocp

    q = np.zeros((4, 2))
    q[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"Trajectory: q contains NaN .*sample 2, joint 'b'"):
        ocp.Trajectory(np.arange(4.0), q, joint_names=["a", "b"])


@pytest.mark.parametrize(
    "extra, rule",
    [
        ({"jerk": "abc"}, r"extra 'jerk' must be numeric"),
        ({"jerk": np.full((3, 1), np.inf)}, r"extra 'jerk' contains NaN or inf"),
        ([1, 2, 3], r"extra must be a dict"),
    ],
)
def test_trajectory_extra_checked(extra, rule):
    import ocp

    with pytest.raises(ValueError, match=rule):
        ocp.Trajectory(np.arange(3.0), np.zeros((3, 1)), extra=extra)


def test_trajectory_sample_resample_between_errors():
    import ocp

    traj = ocp.Trajectory(np.arange(3.0), np.zeros((3, 1)))
    with pytest.raises(ValueError, match=r"t_new must be numeric times"):
        traj.sample("now")
    with pytest.raises(ValueError, match=r"rate must be a number, got 'fast'"):
        traj.resample("fast")
    with pytest.raises(ValueError, match=r"between: no samples in \[5, 6\] s"):
        traj.between(5.0, 6.0)


def test_trajectory_iterates_and_indexes_like_a_sequence():
    import ocp

    traj = ocp.Trajectory(np.arange(3.0), np.zeros((3, 1)))
    assert [s.t[0] for s in traj] == [0.0, 1.0, 2.0]  # stops at IndexError, not ValueError
    assert traj[-1].t[0] == 2.0 and traj[-3].t[0] == 0.0
    with pytest.raises(IndexError, match=r"index 3 is out of range for 3 samples"):
        traj[3]


def test_trajectory_joint_names_unique_and_load_of_other_files(tmp_path):
    import ocp

    with pytest.raises(ValueError, match=r"joint_names must be unique, 'a' appears twice"):
        ocp.Trajectory([0.0, 1.0], np.zeros((2, 2)), joint_names=["a", "a"])
    other = tmp_path / "notes.npz"
    other.write_text("not an npz")
    with pytest.raises(
        ValueError, match=r"Trajectory.load: '.*notes.npz' is not a saved Trajectory"
    ):
        ocp.Trajectory.load(other)


def _npz_with_header(path, header, **arrays):
    arrays.setdefault("t", np.linspace(0.0, 1.0, 3))
    arrays.setdefault("q", np.zeros((3, 2)))
    np.savez(path, __header__=np.array(json.dumps(header)), **arrays)
    return path


_GOOD_HEADER = {
    "joint_names": ["a", "b"],
    "joint_units": ["rad", "rad"],
    "interpolation": "linear",
    "meta": {},
    "extra": [],
}


@pytest.mark.parametrize(
    "header, key",
    [
        ({k: v for k, v in _GOOD_HEADER.items() if k != "joint_names"}, "joint_names"),
        ({k: v for k, v in _GOOD_HEADER.items() if k != "interpolation"}, "interpolation"),
        (["not", "a", "dict"], "__header__"),
        ("just a string", "__header__"),
        ({**_GOOD_HEADER, "meta": [1, 2]}, "meta"),
        ({**_GOOD_HEADER, "extra": 5}, "extra"),
        ({**_GOOD_HEADER, "extra": ["gone"]}, "extra__gone"),
        ({**_GOOD_HEADER, "joint_names": "ab"}, "joint_names"),
        ({**_GOOD_HEADER, "joint_units": ["rad", "furlong"]}, "joint_units"),
        ({**_GOOD_HEADER, "interpolation": 3}, "interpolation"),
    ],
)
def test_load_bad_header_names_file_and_key(tmp_path, header, key):
    """Issue 15 item 9: a bad header is an InputError naming the file and the key, not a
    KeyError or AttributeError."""
    from models.errors import InputError

    path = _npz_with_header(tmp_path / "bad.npz", header)
    with pytest.raises(InputError) as err:
        Trajectory.load(path)
    assert "bad.npz" in str(err.value) and key in str(err.value)
    assert "bad.npz" in err.value.field and key in err.value.field
    assert err.value.rule


def test_load_good_handmade_header(tmp_path):
    path = _npz_with_header(tmp_path / "good.npz", _GOOD_HEADER)
    assert Trajectory.load(path).joint_names == ["a", "b"]
