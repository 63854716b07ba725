"""UR5 around an obstacle: a tool held at a fixed orientation carried past a ball on a
table, then its feedforward table.

1. The tool (``tool0``, pointing down) starts above the table on one side of a 0.15 m
   ball lying on it and ends at a point on the other side with the same rotation
   (``ocp.FramePose`` at the end, q(T) free: a dynamics-aware inverse kinematics). The
   joint-space straight line and the Cartesian straight line both run through the ball.
2. The whole way the tool keeps its rotation within 2° on every axis (an
   ``ocp.PathConstraint`` on vee(R R₀ᵀ − R₀ Rᵀ)/2), and ``ocp.AvoidCollisions`` keeps every
   link sphere 1 cm clear of the ball, of the table (a half-space) and of the other links.
   The UR5's URDF has collision meshes only, which are not read: the link spheres are
   given here (``GEOMETRY``), plus a small gripper sphere below the flange.
3. The clearances are checked on the 1 kHz samples by the solve's verdict (refinement
   imposes them where the first mesh broke them between its nodes) and printed.
4. The feedforward table τ = ID(q, q̇, q̈) of the solution at 1 kHz, judged against the
   UR5's limits, written as CSV, .npz and a C header, and a figure of the arm with the
   ball, the table and the link spheres at their closest approach.

The same move as a spec: ``ocp run examples/ur5_around_obstacle.toml``.

Run:  python examples/ur5_around_obstacle.py [--out DIR] [--urdf PATH]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import casadi as cs
import numpy as np

import models
import ocp
from ocp.plotting import plot_arm

HERE = Path(__file__).resolve().parent
DEFAULT_URDF = HERE / "robots" / "ur5_robot.urdf"
Q0 = np.array([-0.6, -1.3, 1.9, -2.17, -1.5708, 0.0])
GOAL = np.array([0.25, 0.49, 0.195])  # tool position at the end [m]
T = 3.0  # s
BALL = ocp.Sphere([0.50, 0.19, 0.15], 0.15)  # lies on the table
TABLE = ocp.HalfSpace([0.0, 0.0, 1.0], 0.0)  # the solid is z <= 0, the UR5's base plane
MARGIN = 0.01  # m
TILT = 2.0  # degrees: how far the tool may turn away from its start rotation
#: Link spheres (centre in the link frame [m], radius [m]); the URDF has meshes only.
GEOMETRY = {
    "shoulder_link": [([0.0, 0.0, 0.0], 0.075)],
    "upper_arm_link": [([0.0, 0.0, 0.14], 0.06), ([0.0, 0.0, 0.28], 0.06)],
    "forearm_link": [([0.0, 0.0, 0.13], 0.05), ([0.0, 0.0, 0.26], 0.05)],
    "wrist_1_link": [([0.0, 0.0, 0.0], 0.045)],
    "wrist_2_link": [([0.0, 0.0, 0.0], 0.045)],
    "wrist_3_link": [([0.0, 0.05, 0.0], 0.045), ([0.0, 0.12, 0.0], 0.03)],  # + gripper
}
RATE = 1000.0  # Hz


def tool_rotation_error(dyn: models.Dynamics, R0: np.ndarray):
    """The path function vee(R R₀ᵀ − R₀ Rᵀ)/2 = sin θ·u of the tool frame (CasADi)."""

    def error(q, qd, qdd, tau, t):
        E = cs.mtimes(dyn.frame_pose("tool", q)[:3, :3], cs.DM(R0).T)
        return 0.5 * cs.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])

    return error


def build_problem(dyn: models.Dynamics, obstacles=(BALL, TABLE)) -> ocp.Problem:
    """The move (with ``obstacles``; none: the same move without AvoidCollisions)."""
    R0 = dyn.frame_pose("tool", Q0)[:3, :3]
    s = np.sin(np.radians(TILT))
    keep = ocp.PathConstraint(
        tool_rotation_error(dyn, R0), lower=-s, upper=s, name="tool orientation"
    )
    cons = [ocp.FramePose("tool", position=GOAL, rotation=R0), keep]
    if obstacles:
        cons.append(ocp.AvoidCollisions(list(obstacles), margin=MARGIN, geometry=GEOMETRY))
    return ocp.Problem(
        dyn,
        T=T,
        q0=Q0,
        qT=None,
        constraints=cons,
        objective={"acceleration": 1.0, "torque": 1e-3},
    )


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("out/ur5_around_obstacle"),
        help="output folder (default out/ur5_around_obstacle)",
    )
    ap.add_argument("--urdf", type=Path, default=DEFAULT_URDF, help="UR5 URDF file")
    args = ap.parse_args(argv)
    if not args.urdf.is_file():
        ap.error(f"no URDF at {args.urdf}")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)

    robot = models.from_urdf(args.urdf, tip="tool0")
    dyn = models.derive(robot)
    t0 = time.perf_counter()
    problem = build_problem(dyn)
    sol = ocp.solve(problem, ocp.HermiteSimpson(N=20), max_refinements=4, rate=RATE)
    print(f"solved in {time.perf_counter() - t0:.2f} s: {sol}")
    for r in sol.mesh_history:
        print(f"  {r.intervals:4d} intervals, {r.violations} violation(s) on the 1 kHz samples")
    print(sol.verdict)
    if not sol.verdict.ok:
        raise SystemExit(f"the move does not hold: {sol.verdict.message}")

    dense = sol.trajectory.resample(RATE)
    rows = problem.path_terms[-1]  # the AvoidCollisions rows
    d = rows.evaluate(dense.t, dense.q, dense.qd, dense.qdd, dense.tau)
    worst = np.argsort(d.min(axis=0))[:3]
    print(f"least clearance on the {dense.n_samples} samples at {RATE:g} Hz (margin {MARGIN} m):")
    for i in worst:
        print(f"  {rows.rows[i]:45s} {d[:, i].min() * 1000:7.2f} mm")

    table = ocp.feedforward(dyn, dense)
    print(table.check())
    files = {
        "csv": table.to_csv(out / "ur5_around_obstacle.csv"),
        "npz": table.save(out / "ur5_around_obstacle.npz"),
        "header": table.to_c_header(out / "ur5_around_obstacle.h", "ur5_obstacle_ff"),
        "arm": out / "ur5_around_obstacle_arm.png",
    }
    plot_arm(
        dyn,
        sol.trajectory.resample(50.0),
        files["arm"],
        collisions=problem.constraints[-1],
        title="UR5 around a ball on a table",
    )
    for key, path in files.items():
        print(f"wrote {key}: {path}")
    return {
        "problem": problem,
        "solution": sol,
        "dense": dense,
        "clearance": d,
        "table": table,
        "files": files,
    }


if __name__ == "__main__":
    main()
