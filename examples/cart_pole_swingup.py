"""Cart-pole swing-up (Kelly 2017): minimum ∫u² dt, then a sweep over the horizon that
re-solves from its refined mesh, an open-loop check and plots.

Run: python examples/cart_pole_swingup.py [OUT_DIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import models
import ocp
from ocp.plotting import plot_arm, plot_trajectory


def main(out: str | Path = "out/cart_pole") -> dict:
    out = Path(out)
    dyn = models.derive(models.cart_pole(m_cart=1.0, m_pole=0.3, l=0.5))
    # the cart moves 1 m while the pole swings from hanging (θ = 0) to upright (θ = π)
    problem = ocp.Problem(
        dyn,
        T=2.0,
        q0=[0.0, 0.0],
        qT=[1.0, np.pi],
        objective="torque",
        limits={"effort": [20.0, np.inf], "q_lower": [-2.0, -np.inf], "q_upper": [2.0, np.inf]},
    )
    sol = ocp.solve(problem, method=ocp.HermiteSimpson(N=40))
    print(
        f"{sol.verdict.status}: J = {sol.cost:.4f} N²·s, {len(sol.mesh_history)} round(s) of "
        f"mesh refinement to N = {sol.method.N}, {sol.stats['total_time']:.3f} s"
    )
    check = sol.verify()
    print(f"open-loop re-simulation: max deviation {check.max_deviation:.2e} (rad or m)")

    # re-solved for other horizons, starting from the refined mesh (its NLP is built once)
    costs = {}
    for T in (1.6, 1.8, 2.2, 2.5):
        s = sol.resolve(T=T)
        costs[T] = s.cost if s.verdict.ok else None
        print(
            f"  T = {T:.1f} s: {s.verdict.status}, J = {s.cost:.4f}, "
            f"{len(s.mesh_history)} round(s), the first on a cached NLP: {s.mesh_history[0].cached}"
        )

    traj = sol.trajectory.resample(100.0)
    plot_trajectory(traj, out / "cart_pole_trajectory.png", robot=dyn.robot, limits=problem.limits)
    plot_arm(dyn, traj, out / "cart_pole_strobe.png")
    sol.trajectory.save(out / "cart_pole_solution.npz")
    print(f"wrote {out}/cart_pole_trajectory.png, cart_pole_strobe.png, cart_pole_solution.npz")
    return {
        "cost": sol.cost,
        "success": sol.success,
        "deviation": check.max_deviation,
        "costs": costs,
    }


if __name__ == "__main__":
    main(*sys.argv[1:])
