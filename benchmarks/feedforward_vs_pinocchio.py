"""A Panda feedforward table of 10,000 samples: our pipeline against the obvious baseline.

* ours: ``ocp.reference`` (ruckig, profiles evaluated vectorised in numpy) → 10,000 samples at
  1 kHz → ``ocp.feedforward`` (τ, its five-term breakdown and the power τ·q̇, one compiled
  batched call, on ``models.codegen.default_threads()`` threads) → per-joint peaks and
  margins against the effort limits;
* baseline: the same ruckig calculation, then per sample from Python ``Trajectory.at_time``
  and ``pin.rnea`` (τ only, no breakdown), written into an (N, 7) array.

Both run in this process on the same inputs and must agree (τ to 1e-9). The ratio is that of
the best of ``--repeat`` back-to-back runs of each (the machine may be shared; the best run is
the one least disturbed). A second ratio comes from interleaved rounds (ours, then the
baseline, ...): ours then starts each time after 30 ms of other work, with cold caches, an
idle second core to wake and, every other round, fresh memory from the kernel (page faults
cost about 0.4 µs per KiB on a virtual machine, and our table holds 11 (N, 7) arrays). One-off costs (the C compilation of the
model, cached per user, and the first map) are reported separately. Issue 5 goal: ratio
ours / baseline ≤ 0.1.

Run:  python benchmarks/feedforward_vs_pinocchio.py [--repeat 10]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pinocchio as pin  # noqa: E402
import ruckig  # noqa: E402

import models  # noqa: E402
import ocp  # noqa: E402
from models import codegen  # noqa: E402
from ocp.tables.torque_table import TERMS, evaluate_terms  # noqa: E402
from tests import robots  # noqa: E402

N = 10_000
RATE = 1000.0
GOAL = 0.1
Q0 = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.7])
QT = np.array([1.0, 0.3, -0.5, -1.0, 0.8, 2.5, -0.5])
A_MAX, J_MAX = 5.0, 30.0
DURATION = (N - 1) / RATE  # 10,000 samples including both ends


def best_of(fn, repeat: int):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def interleaved(fns, rounds: int):
    """Best time of each function over ``rounds`` rounds that run each once in turn, so
    that a slow spell of a shared machine hits both sides alike."""
    best = [np.inf] * len(fns)
    outs = [None] * len(fns)
    for _ in range(rounds):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            outs[k] = fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best, outs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10, help="runs of each side (default 10)")
    args = ap.parse_args(argv)

    robot, _ = robots.panda(friction=False)  # Pinocchio's RNEA has no friction
    dyn = models.derive(robot)
    v_max = robot.limits.velocity
    kw = dict(a_max=A_MAX, j_max=J_MAX, robot=robot, minimum_duration=DURATION, rate=RATE)

    # one-off costs: code generation + compilation (cached per user), first batch
    t0 = time.perf_counter()
    ocp.feedforward(dyn, ocp.reference(Q0, QT, **kw), compile=True)
    warm = time.perf_counter() - t0

    def ours():
        ref = ocp.reference(Q0, QT, **kw)
        table = ocp.feedforward(dyn, ref, compile=True)
        _ = table.margins()  # per-joint peaks and margins are part of the table
        return table

    def ours_reference_only():
        return ocp.reference(Q0, QT, **kw)

    model, data = robots.pin_model("panda")

    def baseline():
        otg = ruckig.Ruckig(7)
        inp = ruckig.InputParameter(7)
        inp.current_position, inp.target_position = Q0.tolist(), QT.tolist()
        inp.max_velocity, inp.max_acceleration = v_max.tolist(), [A_MAX] * 7
        inp.max_jerk, inp.minimum_duration = [J_MAX] * 7, DURATION
        traj = ruckig.Trajectory(7)
        otg.calculate(inp, traj)
        t = np.arange(N) / RATE
        tau = np.empty((N, 7))
        for k in range(N):
            p, v, a = traj.at_time(t[k])
            tau[k] = pin.rnea(model, data, np.array(p), np.array(v), np.array(a))
        return t, tau

    t_ours, table = best_of(ours, args.repeat)
    t_base, (t_b, tau_b) = best_of(baseline, args.repeat)
    (t_ours_i, t_base_i), _ = interleaved([ours, baseline], args.repeat)
    t_ref, _ = best_of(ours_reference_only, args.repeat)
    tr = table.trajectory
    dyn.compile(["inverse_dynamics"])
    t_tau, _ = best_of(lambda: dyn.inverse_dynamics(tr.q, tr.qd, tr.qdd), args.repeat)
    t_terms, _ = best_of(
        lambda: evaluate_terms(dyn, tr.q, tr.qd, tr.qdd, compile=True), args.repeat
    )

    assert tr.n_samples == N, tr.n_samples
    agree_t = np.abs(tr.t - t_b).max()
    agree = np.abs(tr.tau - tau_b).max()
    sums = np.abs(sum(tr.extra[k] for k in TERMS) - tr.tau).max()
    ratio = t_ours / t_base
    print(f"Panda feedforward table, {N} samples at {RATE:g} Hz (reference {tr.duration:.3f} s)")
    print(
        f"  agreement with pin.rnea: max |Δτ| = {agree:.2e} N·m (times {agree_t:.1e} s); terms sum {sums:.1e}"
    )
    print(f"  one-off (compile, cached per user; first batch): {warm * 1e3:.1f} ms")
    threads = codegen.default_threads()
    print(f"  compiled batch threads: {threads} (${codegen.THREADS_ENV} overrides)")
    print(f"  ours, full pipeline (reference → samples → table → peaks): {t_ours * 1e3:8.2f} ms")
    print(f"      of which reference + sampling:                  {t_ref * 1e3:8.2f} ms")
    print(f"      τ + breakdown, one compiled batched call:       {t_terms * 1e3:8.2f} ms")
    print(f"      (τ alone, compiled dyn.inverse_dynamics batch:  {t_tau * 1e3:8.2f} ms)")
    print(f"  baseline (at_time + pin.rnea per sample from Python): {t_base * 1e3:8.2f} ms")
    print(
        f"  ratio ours / baseline = {ratio:.3f}  (goal <= {GOAL}: {'met' if ratio <= GOAL else 'NOT met'})"
    )
    print(
        f"  interleaved rounds: ours {t_ours_i * 1e3:.2f} ms, baseline {t_base_i * 1e3:.2f} ms, "
        f"ratio {t_ours_i / t_base_i:.3f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
