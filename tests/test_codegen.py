"""Compiled evaluation: generated C agrees with the VM, the cache is reused and private."""

from __future__ import annotations

import os
import stat
import threading
import warnings

import numpy as np
import pytest

import models
from models import codegen
from models.dynamics import DEFAULT_COMPILED, NonFiniteResult
from tests import robots


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache") / "robot-ocp"


@pytest.fixture(scope="module")
def panda_pair(cache):
    robot, _ = robots.panda()
    vm = models.derive(robot)
    compiled = models.derive(robot).compile(cache_dir=cache)
    return robot, vm, compiled


def _args(robot, name, q, qd, qdd):
    return {
        "inverse_dynamics": (q, qd, qdd),
        "mass_matrix": (q,),
        "bias": (q, qd),
        "gravity": (q,),
        "coriolis": (q, qd),
        "friction": (qd,),
        "forward_dynamics": (q, qd, qdd),  # any τ will do
        "kinetic_energy": (q, qd),
        "potential_energy": (q,),
        "tool_pose": (q,),
        "tool_jacobian": (q,),
        "link_poses": (q,),
        "link_coms": (q,),
    }[name]


def test_compiled_agrees_with_vm(panda_pair):
    robot, vm, dyn = panda_pair
    assert dyn.compiled and not vm.compiled
    q, qd, qdd = robots.random_states(robot, 50, seed=4)
    for name in DEFAULT_COMPILED:
        assert dyn.numeric(name) is not dyn.functions[name]
        args = _args(robot, name, q, qd, 50 * qdd)
        a, b = vm.evaluate(name, *args), dyn.evaluate(name, *args)
        assert a.shape == b.shape
        # batch loops take sin/cos within 2 ulp of libm; M⁻¹ (forward dynamics) amplifies
        # that to ~1e-14 relative on values in the thousands
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12, err_msg=name)
        single = [x[3] for x in args]
        np.testing.assert_allclose(
            dyn.evaluate(name, *single), a[3], rtol=0, atol=1e-12, err_msg=name
        )
        # broadcasting a single state against a batch
        mixed = [args[0][3], *args[1:]] if len(args) > 1 else args
        np.testing.assert_allclose(
            dyn.evaluate(name, *mixed), vm.evaluate(name, *mixed), rtol=1e-12, atol=1e-12
        )


def test_batches_use_the_compiled_loop(panda_pair, monkeypatch):
    robot, vm, dyn = panda_pair

    def no_map(*_):
        raise AssertionError("batched call went through Function.map on the VM")

    monkeypatch.setattr(dyn, "_mapped", no_map)
    q, qd, qdd = robots.random_states(robot, 1000, seed=5)
    tau = dyn.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(tau, vm.inverse_dynamics(q, qd, qdd), rtol=0, atol=1e-12)


def test_parameters_compile(cache):
    robot, _ = robots.ur5()
    vm = models.derive(robot, parameters={"payload_mass": 1.0})
    dyn = models.derive(robot, parameters={"payload_mass": 1.0}).compile(
        ["inverse_dynamics", "mass_matrix"], cache_dir=cache
    )
    q, qd, qdd = robots.random_states(robot, 20, seed=6)
    p = np.linspace(0, 3, 20)[:, None]
    np.testing.assert_allclose(
        dyn.inverse_dynamics(q, qd, qdd, p=p), vm.inverse_dynamics(q, qd, qdd, p=p), atol=1e-12
    )
    np.testing.assert_allclose(
        dyn.mass_matrix(q, p={"payload_mass": 2.0}),
        vm.mass_matrix(q, p={"payload_mass": 2.0}),
        atol=1e-12,
    )
    assert not np.allclose(
        dyn.inverse_dynamics(q, qd, qdd, p=p)[0], dyn.inverse_dynamics(q, qd, qdd, p=p)[-1]
    )


def test_second_derive_reuses_the_cache(cache, panda_pair, monkeypatch):
    robot, _, _ = panda_pair
    before = sorted(cache.iterdir())

    def no_compile(*_a, **_k):
        raise AssertionError("compiled again instead of loading from the cache")

    monkeypatch.setattr(codegen, "_compile", no_compile)
    dyn = models.derive(robot).compile(cache_dir=cache)
    assert dyn.compiled
    assert sorted(cache.iterdir()) == before
    assert not [p for p in before if p.name.startswith(".tmp")]


def test_cache_directory_is_private(tmp_path):
    d = tmp_path / "fresh" / "robot-ocp"
    models.derive(models.planar_2r()).compile(["gravity"], cache_dir=d)
    assert stat.S_IMODE(os.stat(d).st_mode) == 0o700
    (so,) = d.glob("*.so")
    assert stat.S_IMODE(os.lstat(so).st_mode) & 0o022 == 0


def test_default_cache_location(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert codegen.cache_directory() == tmp_path / "robot-ocp"


def test_refuses_group_writable_directory(tmp_path):
    d = tmp_path / "shared"
    d.mkdir()
    os.chmod(d, 0o770)
    with pytest.raises(codegen.UnsafeCacheError, match="writable by group or others"):
        models.derive(models.planar_2r()).compile(["gravity"], cache_dir=d)


def test_refuses_writable_library(tmp_path):
    d = tmp_path / "c"
    models.derive(models.planar_2r()).compile(["gravity"], cache_dir=d)
    (so,) = d.glob("*.so")
    os.chmod(so, 0o722)
    with pytest.raises(codegen.UnsafeCacheError, match=str(so.name)):
        models.derive(models.planar_2r()).compile(["gravity"], cache_dir=d)


def test_refuses_foreign_owner(tmp_path, monkeypatch):
    d = tmp_path / "c"
    codegen.prepare_cache(d)
    monkeypatch.setattr(os, "getuid", lambda: os.stat(d).st_uid + 1)
    with pytest.raises(codegen.UnsafeCacheError, match="not by the current user"):
        models.derive(models.planar_2r()).compile(["gravity"], cache_dir=d)


def test_no_compiler_falls_back_with_one_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    dyn = models.derive(models.planar_2r())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dyn.compile(cache_dir=tmp_path / "c")
    assert len(caught) == 1 and "CasADi VM" in str(caught[0].message)
    assert not dyn.compiled
    q = np.array([[0.1, 0.2], [0.3, 0.4]])
    np.testing.assert_allclose(dyn.gravity(q), models.derive(models.planar_2r()).gravity(q))


def test_concurrent_compiles_do_not_corrupt(tmp_path):
    d = tmp_path / "c"
    robot = models.planar_nr(3)
    errors = []

    def work():
        try:
            dyn = models.derive(robot).compile(["inverse_dynamics"], cache_dir=d)
            assert dyn.compiled
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert [p.suffix for p in d.iterdir()] == [".so"]  # one library, no temporaries
    q = np.ones((4, 3))
    np.testing.assert_allclose(
        models.derive(robot).compile(["inverse_dynamics"], cache_dir=d).inverse_dynamics(q, q, q),
        models.derive(robot).inverse_dynamics(q, q, q),
        atol=1e-12,
    )


def test_compile_validates_names(tmp_path):
    with pytest.raises(ValueError, match="unknown dynamics function 'nope'"):
        models.derive(models.planar_2r()).compile(["nope"], cache_dir=tmp_path)


def _mixed_functions():
    import casadi as cs

    x, y = cs.SX.sym("x", 3), cs.SX.sym("y", 2)
    body = [
        cs.sin(x[0]) * cs.cos(x[1]) + cs.tanh(y[0]) * x[2] ** 2,
        cs.atan2(x[1], y[1]) - cs.sqrt(1 + x[2] ** 2) / 3.0,
        cs.exp(-(y[0] ** 2)) * cs.fabs(x[0]),
    ]
    straight = cs.Function(
        "straight", [x, y], [cs.vertcat(*body), x * y[0]], ["x", "y"], ["a", "b"]
    )
    branchy = cs.Function("branchy", [x, y], [cs.if_else(x[0] > y[0], x[1], cs.sin(x[2]))])
    return straight, branchy


def test_batch_loops_are_bit_identical_across_threads_and_layouts(cache, monkeypatch):
    monkeypatch.setattr(codegen, "MIN_THREAD_WORK", 1)  # threads even for tiny batches
    straight, branchy = _mixed_functions()
    _, unguarded = codegen.generate({"straight": straight, "branchy": branchy})
    assert "rocp_vec_straight(" in unguarded  # vectorised: straight-line arithmetic
    assert "rocp_vec_branchy(" not in unguarded  # a conditional: the scalar loop only
    _, batches = codegen.compile_functions(
        {"straight": straight, "branchy": branchy}, cache_dir=cache
    )
    rng = np.random.default_rng(0)
    for N in (1, 2, 5, 4001):
        X, Y = rng.uniform(-2, 2, (N, 3)), rng.uniform(-2, 2, (N, 2))
        for name, f in (("straight", straight), ("branchy", branchy)):
            b = batches[name]
            res = f.map(N)(X.T, Y.T)
            want = [np.asarray(o).T for o in (res if f.n_out() > 1 else [res])]
            serial = b([X, Y], N, threads=1)
            serial = serial if isinstance(serial, list) else [serial]
            for w, s in zip(want, serial):
                np.testing.assert_allclose(s, w, rtol=0, atol=1e-14)
            wide = np.zeros((N, 9))
            wide[:, 2:5] = X
            layouts = ([X, Y], [np.asfortranarray(X), Y], [wide[:, 2:5], Y], [X[0], Y])
            assert b.threads_for(N, 3) == min(3, N)
            for threads in (1, 2, 3):
                for ins in layouts:
                    got = b(ins, N, threads=threads)
                    got = got if isinstance(got, list) else [got]
                    ref = serial
                    if ins[0].ndim == 1:
                        ref = b([np.tile(X[0], (N, 1)), Y], N, threads=1)
                        ref = ref if isinstance(ref, list) else [ref]
                    assert all(np.array_equal(g, r) for g, r in zip(got, ref)), (name, N, threads)
                fortran = b([X, Y], N, threads=threads, order="F")
                fortran = fortran if isinstance(fortran, list) else [fortran]
                assert all(f.flags.f_contiguous for f in fortran)
                assert all(np.array_equal(g, r) for g, r in zip(fortran, serial))


def test_thread_count(monkeypatch, cache):
    monkeypatch.setenv(codegen.THREADS_ENV, "3")
    assert codegen.default_threads() == 3
    for bad in ("0", "two"):
        monkeypatch.setenv(codegen.THREADS_ENV, bad)
        with pytest.raises(ValueError, match=codegen.THREADS_ENV):
            codegen.default_threads()
    monkeypatch.delenv(codegen.THREADS_ENV)
    assert codegen.default_threads() >= 1
    straight, _ = _mixed_functions()
    _, batches = codegen.compile_functions({"straight": straight}, cache_dir=cache)
    b = batches["straight"]
    assert b.threads_for(10, 4) == 1  # too little work for a second thread
    big = 10 * codegen.MIN_THREAD_WORK // b.cost
    assert b.threads_for(big, 4) == 4 and b.threads_for(big, 1) == 1
    with pytest.raises(ValueError, match="threads must be >= 1"):
        b.threads_for(big, 0)


def test_batch_sin_cos_kernels_are_within_2_ulp_of_libm(cache, monkeypatch):
    import math

    monkeypatch.setattr(codegen, "MIN_THREAD_WORK", 1)

    import casadi as cs

    x = cs.SX.sym("x")
    f = cs.Function("trig", [x], [cs.vertcat(cs.sin(x), cs.cos(x))])
    _, unguarded = codegen.generate({"trig": f})
    assert "rocp_vsin(" in unguarded and "#define sin(x) rocp_ssin(x)" in unguarded
    _, batches = codegen.compile_functions({"trig": f}, cache_dir=cache)
    rng = np.random.default_rng(5)
    k = rng.integers(-20000, 20000, 3000)
    xs = np.concatenate(
        [
            rng.uniform(-4, 4, 20000),
            rng.uniform(-1e5, 1e5, 20000),
            k * (np.pi / 2) + rng.uniform(-1e-12, 1e-12, k.size),  # near multiples of pi/2
            [0.0, -0.0, 1e-300, -5e-324, 1e-9, 1e5, -1e5, 2e5, 1e300, np.nan, np.inf, -np.inf],
        ]
    )
    got = batches["trig"]([xs[:, None]], xs.size, threads=1)
    want = np.array([[math.sin(v), math.cos(v)] if np.isfinite(v) else [np.nan] * 2 for v in xs])
    fin = np.isfinite(want)
    assert np.array_equal(np.isnan(got), ~fin)
    ulp = np.spacing(np.abs(want[fin]))
    assert (np.abs(got[fin] - want[fin]) / ulp).max() <= 2.0
    beyond = np.abs(xs) > 1e5  # libm itself there
    assert np.array_equal(got[beyond & np.isfinite(xs)], want[beyond & np.isfinite(xs)])
    assert np.array_equal(np.signbit(got[:, 0][xs == 0]), np.signbit(xs[xs == 0]))  # sin(-0) = -0
    # the vector lanes, the scalar remainder and the threads give the same bits
    for threads in (2, 3):
        assert np.array_equal(
            batches["trig"]([xs[:, None]], xs.size, threads=threads), got, equal_nan=True
        )
    odd = batches["trig"]([xs[1:, None]], xs.size - 1, threads=1)
    assert np.array_equal(odd, got[1:], equal_nan=True)


def test_batch_loops_report_nonfinite_outputs(cache, monkeypatch):
    """The C loop scans its outputs for NaN and inf (any layout, any thread count), so that
    callers can skip their own scan; a non-finite entry anywhere is reported."""
    import casadi as cs

    monkeypatch.setattr(codegen, "MIN_THREAD_WORK", 1)
    x = cs.SX.sym("x", 2)
    f = cs.Function("recip", [x], [1 / x, cs.vertcat(x[0] * x[1], cs.exp(x[1]))])
    _, batches = codegen.compile_functions({"recip": f}, cache_dir=cache)
    b = batches["recip"]
    N = 3001
    X = np.linspace(1.0, 2.0, 2 * N).reshape(N, 2)
    for threads in (1, 2):
        for order in ("C", "F"):
            outs, finite = b.evaluate([X], N, threads=threads, order=order)
            assert finite
            np.testing.assert_allclose(outs[0], 1 / X, rtol=1e-15)
            for k, (i, value) in enumerate([(0, 0.0), (N - 1, 0.0), (N // 2, np.nan)]):
                bad = X.copy()
                bad[i, k % 2] = value
                outs, finite = b.evaluate([bad], N, threads=threads, order=order)
                assert not finite, (threads, order, i, value)
                assert not np.isfinite(outs[0][i, k % 2])
            huge = X.copy()
            huge[7, 1] = 800.0  # exp overflows in the second output only
            assert not b.evaluate([huge], N, threads=threads, order=order)[1]


def test_nonfinite_compiled_result_raises(panda_pair):
    robot, _, compiled = panda_pair
    q = np.zeros((50, robot.n_dof))
    qd = q.copy()
    qd[31] = 1e200  # the centrifugal terms (q̇²) overflow at sample 31
    with pytest.raises(NonFiniteResult, match="sample 31"):
        compiled.inverse_dynamics(q, qd, q)
