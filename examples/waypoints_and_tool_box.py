"""A 2R arm through a joint-space waypoint, a tool position and a tool box.

The lecture's arm swings from hanging down to horizontal in 1.5 s at minimum ∫τ² dt, three
ways: free; through ``ocp.Waypoint`` q = (-1.0, 0.5) rad at half the horizon; and, in
addition, with its tool at (1.0, -1.2, 0) m at 75 % of T (``ocp.ToolPosition``) and kept in
front of the base, x >= 0 m, along the whole path (``ocp.ToolBox``). Each constraint costs
torque; the script prints the costs and how closely each target is met.

Run: python examples/waypoints_and_tool_box.py [OUT_DIR]   (default out/waypoints_and_tool_box)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import models
import ocp


def main(out: str | Path = "out/waypoints_and_tool_box") -> dict:
    out = Path(out)
    dyn = models.derive(models.planar_2r())
    T, q_mid, tool_xyz = 1.5, np.array([-1.0, 0.5]), np.array([1.0, -1.2, 0.0])
    waypoint = ocp.Waypoint(q_mid, fraction=0.5)
    constraints = {
        "free": [],
        "waypoint": [waypoint],
        "waypoint + tool": [
            waypoint,
            ocp.ToolPosition(tool_xyz, fraction=0.75),
            ocp.ToolBox([0.0, -np.inf, -np.inf], [np.inf, np.inf, np.inf]),  # x >= 0
        ],
    }
    res = {}
    for label, cons in constraints.items():
        problem = ocp.Problem(dyn, T=T, q0=[-np.pi / 2, 0.0], qT=[0.0, 0.0], constraints=cons)
        sol = ocp.solve(problem, ocp.HermiteSimpson(N=20))
        traj = sol.trajectory.resample(1000.0)
        res[label] = {
            "status": sol.verdict.status,
            "cost": sol.cost,
            "waypoint_error": float(np.abs(sol.trajectory.sample([0.5 * T]).q[0] - q_mid).max()),
            "tool_error": float(
                np.linalg.norm(
                    dyn.tool_pose(sol.trajectory.sample([0.75 * T]).q[0])[:3, 3] - tool_xyz
                )
            ),
            "min_tool_x": float(dyn.tool_pose(traj.q)[:, 0, 3].min()),
        }
        r = res[label]
        print(
            f"{label:16s} {r['status']}: J = {r['cost']:8.3f} N²·m²·s, |q(T/2) - q_w| = "
            f"{r['waypoint_error']:.1e} rad, |p(0.75 T) - p_w| = {r['tool_error']:.1e} m, "
            f"min tool x = {r['min_tool_x']:+.3f} m"
        )
        if label == "waypoint + tool":
            ocp.plot.arm(dyn, traj, out / "arm.png")
            print(f"wrote {out / 'arm.png'}")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:])
