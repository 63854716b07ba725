"""One move, four objectives: minimum torque, and torque plus squared power, absolute
power (energy) or jerk, compared on what each of them adds.

The 2R arm swings from hanging to horizontal in 1.5 s. Each solution is sampled at 1 kHz and
scored by four physical measures: ∫ τᵀτ dt, ∫ (τᵀq̇)² dt, the mechanical work spent
∫ Σ|τ_i q̇_i| dt and ∫ |d q̈/dt|² dt. Each extra term carries a torque weight, which keeps
the NLP regular (IPOPT struggles with "abs_power", a smoothed |τ_i q̇_i|, when the torque
weight is much smaller). Optimality alone says what the table shows: the minimum-torque
motion has the least ∫τ²dt, and each added term lowers its own measure below that motion's.

Run: python examples/objectives_compared.py [OUT_DIR]   (default out/objectives_compared)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import models
import ocp

OBJECTIVES = {
    "torque": {"torque": 1.0},
    "power": {"torque": 1.0, "power": 0.1},
    "abs_power": {"torque": 1.0, "abs_power": 1.0},
    "jerk": {"torque": 1.0, "jerk": 1e-3},
}

COLUMNS = ("tau2", "power2", "work", "jerk2")


def measures(traj: ocp.Trajectory) -> dict:
    """∫τᵀτ dt [N²·m²·s], ∫(τᵀq̇)² dt [W²·s], ∫Σ|τ_i q̇_i| dt [J] and ∫|dq̈/dt|² dt
    [rad²/s⁵] of samples (q̈ differentiated numerically)."""
    t, tau, qd, qdd = traj.t, traj.tau, traj.qd, traj.qdd
    jerk = np.gradient(qdd, t, axis=0)
    return {
        "tau2": float(np.trapezoid(np.sum(tau**2, axis=1), t)),
        "power2": float(np.trapezoid(np.sum(tau * qd, axis=1) ** 2, t)),
        "work": float(np.trapezoid(np.sum(np.abs(tau * qd), axis=1), t)),
        "jerk2": float(np.trapezoid(np.sum(jerk**2, axis=1), t)),
    }


def main(out: str | Path = "out/objectives_compared") -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    dyn = models.derive(models.planar_2r())
    rows = {}
    print(
        f"{'objective':10s} {'status':7s} {'cost':>8s}  " + "  ".join(f"{c:>10s}" for c in COLUMNS)
    )
    for name, objective in OBJECTIVES.items():
        problem = ocp.Problem(dyn, T=1.5, q0=[-np.pi / 2, 0.0], qT=[0.0, 0.0], objective=objective)
        sol = ocp.solve(problem, ocp.HermiteSimpson(N=20))
        r = rows[name] = {"status": sol.verdict.status, "cost": sol.cost}
        r.update(measures(sol.trajectory.resample(1000.0)))
        figures = "  ".join(f"{r[c]:10.4g}" for c in COLUMNS)
        print(f"{name:10s} {r['status']:7s} {r['cost']:8.2f}  {figures}")
    lines = [",".join(["objective", "status", "cost", *COLUMNS])]
    for name, r in rows.items():
        lines.append(",".join([name, r["status"], *(f"{r[c]:.9g}" for c in ("cost", *COLUMNS))]))
    (out / "objectives.csv").write_text("\n".join(lines) + "\n")
    print(
        f"units: tau2 N²·m²·s, power2 W²·s, work J, jerk2 rad²/s⁵; wrote {out / 'objectives.csv'}"
    )
    return rows


if __name__ == "__main__":
    main(*sys.argv[1:])
