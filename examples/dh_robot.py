"""A robot from Denavit-Hartenberg parameters: derive it, check it, solve a motion with it
and print its equations of motion as LaTeX.

Two standard-DH rows (a = link length, α = d = θ = 0, a point mass at the far end of each
link, gravity along -y of the base) describe a planar 2R arm with links of 0.8 m and 0.5 m
and masses of 2 kg and 1 kg. Its torques equal the catalogue's ``models.planar_2r`` with the
same numbers, and stretched out horizontally at rest they are the static moments by hand:
τ1 = g((m1 + m2) l1 + m2 l2), τ2 = g m2 l2. Then a minimum-torque swing, and the closed-form
equations (``models.equations(robot).latex()``, as ``ocp show ... --latex`` prints them).

Run: python examples/dh_robot.py [OUT_DIR]   (default out/dh_robot)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import models
import ocp


def main(out: str | Path = "out/dh_robot") -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m1, m2, l1, l2, g = 2.0, 1.0, 0.8, 0.5, 9.81
    robot = models.from_dh(
        [{"a": l1, "mass": m1}, {"a": l2, "mass": m2}], name="dh_2r", gravity=(0.0, -g, 0.0)
    )
    dyn = models.derive(robot)
    catalogue = models.derive(models.planar_2r(m1=m1, m2=m2, l1=l1, l2=l2, g=g))
    q, qd, qdd = np.array([0.4, -0.7]), np.array([0.5, 1.2]), np.array([-1.0, 2.0])
    tau, tau_catalogue = dyn.inverse_dynamics(q, qd, qdd), catalogue.inverse_dynamics(q, qd, qdd)
    print(f"{robot.name}: {robot.n_dof} dof, joints {robot.joint_names}, frames {dyn.frame_names}")
    print(f"tau(q, qd, qdd) = {tau} N·m; models.planar_2r: {tau_catalogue} N·m")
    static = dyn.inverse_dynamics(np.zeros(2), np.zeros(2), np.zeros(2))
    by_hand = np.array([g * ((m1 + m2) * l1 + m2 * l2), g * m2 * l2])
    print(f"horizontal at rest: tau = {static} N·m, by hand {by_hand} N·m")

    sol = ocp.solve(ocp.Problem(dyn, T=1.2, q0=[-np.pi / 2, 0.0], qT=[0.3, 0.6]))
    print(f"swing: {sol.verdict.status}, J = {sol.cost:.4f} N²·m²·s, N = {sol.method.N}")

    latex = models.equations(robot).latex()
    (out / "equations.tex").write_text(latex + "\n")
    print(latex)
    print(f"wrote {out / 'equations.tex'}")
    return {
        "tau": tau,
        "tau_catalogue": tau_catalogue,
        "static": static,
        "by_hand": by_hand,
        "status": sol.verdict.status,
        "cost": sol.cost,
        "latex": latex,
    }


if __name__ == "__main__":
    main(*sys.argv[1:])
