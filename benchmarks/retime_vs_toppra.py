"""Time-optimal retiming of a UR5 straight joint-space line: ``ocp.retime`` against toppra.

Same path (q0 → qT, a straight line), same constraints: the URDF's velocity and effort
limits, 5 rad/s² per joint, no friction; 100 grid intervals each. toppra (the test extra)
runs its TOPP-RA with Pinocchio's ``rnea`` as the inverse dynamics; ours evaluates the
path's coefficients in one batched CasADi call, solves by reachability in numpy, samples
the result at 1 kHz with τ and checks every limit on those samples. toppra's time is its
``compute_trajectory`` (the parameterisation and its spline), and separately that plus
1 kHz samples of q, q̇, q̈ (no τ, no check). Rounds are interleaved (ours, toppra, ours,
...) in this process; the ratio is ours / toppra per round, min and median reported.
Goal: ratio <= 2 against ``compute_trajectory`` without jerk. The jerk-limited case
(50 rad/s³, which toppra cannot do) is timed too.

Run:  python benchmarks/retime_vs_toppra.py [--rounds 7]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import pinocchio as pin  # noqa: E402
import toppra as ta  # noqa: E402
import toppra.algorithm as talgo  # noqa: E402
import toppra.constraint as tc  # noqa: E402

import models  # noqa: E402
import ocp  # noqa: E402
from tests import robots  # noqa: E402

Q0 = np.array([0.0, -1.57, 1.57, 0.0, 0.0, 0.0])
QT = np.array([1.2, -0.8, 0.9, 0.6, -0.5, 1.0])
N_GRID = 100
GOAL = 2.0
JERK = 50.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    ta.setup_logging("WARNING")
    print(
        f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)"
    )
    robot, _ = robots.ur5(friction=False)
    dyn = models.derive(robot)
    lim = robot.limits.replace(acceleration=5.0)
    d = QT - Q0
    line = ocp.Trajectory([0.0, 1.0], [Q0, QT], [d, d], joint_names=robot.joint_names)

    model, data = robots.pin_model("ur5")
    path = ta.SplineInterpolator([0.0, 1.0], np.array([Q0, QT]), bc_type="natural")
    grid = np.linspace(0.0, 1.0, N_GRID + 1)

    def toppra_solve():
        cons = [
            tc.JointVelocityConstraint(np.c_[-lim.velocity, lim.velocity]),
            tc.JointAccelerationConstraint(np.c_[-lim.acceleration, lim.acceleration]),
            tc.JointTorqueConstraint(
                lambda q, v, a: pin.rnea(model, data, q, v, a),
                np.c_[-lim.effort, lim.effort],
                np.zeros(6),
            ),
        ]
        return talgo.TOPPRA(cons, path, gridpoints=grid).compute_trajectory(0.0, 0.0)

    def toppra_sampled():
        jt = toppra_solve()
        ts = np.arange(0.0, jt.duration, 1e-3)
        return jt, (jt(ts), jt(ts, 1), jt(ts, 2))

    def ours():
        return ocp.retime(dyn, line, limits=lim, grid=N_GRID)

    def ours_jerk():
        return ocp.retime(dyn, line, limits=lim, grid=N_GRID, jerk=JERK)

    # warm-up: imports, first maps, the jerk NLP's build
    r0, jt0, rj = ours(), toppra_solve(), ours_jerk()
    fine = talgo.TOPPRA(
        [
            tc.JointVelocityConstraint(np.c_[-lim.velocity, lim.velocity]),
            tc.JointAccelerationConstraint(np.c_[-lim.acceleration, lim.acceleration]),
            tc.JointTorqueConstraint(
                lambda q, v, a: pin.rnea(model, data, q, v, a),
                np.c_[-lim.effort, lim.effort],
                np.zeros(6),
            ),
        ],
        path,
        gridpoints=np.linspace(0.0, 1.0, 2001),
    ).compute_trajectory(0.0, 0.0)
    print(
        f"UR5 straight line, URDF velocity/effort limits, 5 rad/s², {N_GRID} intervals\n"
        f"  duration: ours {r0.duration:.6f} s, toppra {jt0.duration:.6f} s "
        f"(2000 intervals: {fine.duration:.6f} s); ours/toppra(2000) - 1 = "
        f"{r0.duration / fine.duration - 1:+.2e}\n"
        f"  ours' verdict: {r0.meta['verdict']['status']}, refinements {r0.meta['refinements']}; "
        f"binding along s: {sorted(set(r0.meta['binding']['kind']))}"
    )
    rows = []
    for _ in range(args.rounds):
        t = time.perf_counter()
        ours()
        a = time.perf_counter() - t
        t = time.perf_counter()
        toppra_solve()
        b = time.perf_counter() - t
        t = time.perf_counter()
        toppra_sampled()
        c = time.perf_counter() - t
        t = time.perf_counter()
        ours_jerk()
        j = time.perf_counter() - t
        rows.append((a, b, c, j))
    R = np.array(rows)
    ratio = R[:, 0] / R[:, 1]
    ratio_s = R[:, 0] / R[:, 2]
    print(
        f"  {'round':>5} {'ours [ms]':>10} {'toppra [ms]':>12} {'+1 kHz [ms]':>12} {'ratio':>7} {'jerk [ms]':>10}"
    )
    for k, (a, b, c, j) in enumerate(rows):
        print(
            f"  {k + 1:5d} {1e3 * a:10.2f} {1e3 * b:12.2f} {1e3 * c:12.2f} {a / b:7.3f} {1e3 * j:10.1f}"
        )
    print(
        f"  ratio ours/toppra compute_trajectory: min {ratio.min():.3f}, median "
        f"{np.median(ratio):.3f} (goal <= {GOAL}: {'met' if np.median(ratio) <= GOAL else 'NOT met'})\n"
        f"  ratio ours/toppra with 1 kHz samples: min {ratio_s.min():.3f}, median {np.median(ratio_s):.3f}\n"
        f"  jerk-limited ({JERK:g} rad/s³, IPOPT warm-started, NLP built once): min "
        f"{1e3 * R[:, 3].min():.1f} ms, median {1e3 * np.median(R[:, 3]):.1f} ms; duration "
        f"{rj.duration:.6f} s (jerk-free {r0.duration:.6f} s), verdict {rj.meta['verdict']['status']}"
    )
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
