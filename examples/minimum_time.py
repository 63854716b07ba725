"""Minimum time under torque limits: the 2R arm's swing from hanging to horizontal, as fast
as |τ| <= 30 N·m allows.

The horizon is free, T = (T_min, T_max), and the objective is "time" plus a small "torque"
weight (it picks one of the many bang-bang-like optima and keeps the NLP regular). The
script compares it with the minimum-torque solve at a fixed 1.5 s, checks the torque limits
on the 1 kHz samples, and tries a fixed horizon 5 % shorter than the optimum, which no
torque within the limits can achieve.

Run: python examples/minimum_time.py [OUT_DIR]   (default out/minimum_time)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import models
import ocp


def main(out: str | Path = "out/minimum_time") -> dict:
    out = Path(out)
    dyn = models.derive(models.planar_2r())
    effort = 30.0  # N·m, both joints
    move = dict(q0=[-np.pi / 2, 0.0], qT=[0.0, 0.0], limits={"effort": effort})
    fixed = ocp.solve(ocp.Problem(dyn, T=1.5, **move), ocp.HermiteSimpson(N=20))
    fast = ocp.solve(
        ocp.Problem(dyn, T=(0.2, 5.0), objective={"time": 1.0, "torque": 1e-4}, **move),
        ocp.HermiteSimpson(N=30),
    )
    T_star = fast.trajectory.duration
    dense = fast.trajectory.resample(1000.0)  # what a 1 kHz controller would play
    peak = float(np.abs(dense.tau).max())
    print(f"fixed T = 1.5 s, min torque: {fixed.verdict.status}, J = {fixed.cost:.3f} N²·m²·s")
    print(
        f"minimum time: {fast.verdict.status}, T = {T_star:.4f} s, peak |τ| at 1 kHz = "
        f"{peak:.3f} N·m (limit {effort:g}), {len(fast.mesh_history)} round(s), "
        f"N = {fast.method.N}"
    )
    shorter = ocp.solve(
        ocp.Problem(dyn, T=0.95 * T_star, **move), ocp.HermiteSimpson(N=30), max_refinements=0
    )
    verdict = "solved" if shorter.success else "no solution"
    print(f"fixed T = 0.95 T* = {0.95 * T_star:.4f} s: {verdict} ({shorter.status})")
    ocp.plot.trajectory(
        dense, out / "minimum_time.png", robot=dyn.robot, limits=fast.problem.limits
    )
    print(f"wrote {out / 'minimum_time.png'}")
    return {
        "status": fast.verdict.status,
        "T": T_star,
        "peak_torque": peak,
        "effort": effort,
        "fixed_T": fixed.trajectory.duration,
        "fixed_status": fixed.verdict.status,
        "shorter_success": shorter.success,
    }


if __name__ == "__main__":
    main(*sys.argv[1:])
