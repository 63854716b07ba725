"""One problem, every way of solving it: three collocation methods (Radau at two degrees),
two NLP solvers and two formulations of the dynamics.

The 2R arm's minimum-torque swing from hanging to horizontal in 1.5 s is solved by
Trapezoidal, Hermite-Simpson and Radau of degree 3 and 5; by IPOPT and by fatrop (a
structure-exploiting Riccati interior point; both ship with CasADi); with the inverse
formulation (τ = ID(q, q̇, q̈), q̈ a variable) and the forward one (q̈ = FD(q, q̇, τ)). Each
solve refines its mesh until the dynamics residual is 1e-3 and prints its verdict, cost,
final mesh, iterations and time: the same optimum, at different prices.

Run: python examples/methods_and_solvers.py [OUT_DIR]   (default out/methods_and_solvers)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import models
import ocp

METHODS = {
    "trapezoidal": lambda: ocp.Trapezoidal(N=30),
    "hermite_simpson": lambda: ocp.HermiteSimpson(N=15),
    "radau3": lambda: ocp.Radau(N=10, degree=3),
    "radau5": lambda: ocp.Radau(N=6, degree=5),
}


def main(out: str | Path = "out/methods_and_solvers") -> dict:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    dyn = models.derive(models.planar_2r())
    problem = ocp.Problem(dyn, T=1.5, q0=[-np.pi / 2, 0.0], qT=[0.0, 0.0])
    rows, csv = {}, ["method,solver,formulation,status,cost,N,iterations,time_s"]
    print(f"{'method':16s} {'solver':6s} {'form.':7s} verdict {'cost':>10s}   N  iter  time [s]")
    for name, make in METHODS.items():
        for solver in ("ipopt", "fatrop"):
            for formulation in ("inverse", "forward"):
                sol = ocp.solve(problem, make(), solver=solver, formulation=formulation)
                r = rows[name, solver, formulation] = {
                    "status": sol.verdict.status,
                    "cost": sol.cost,
                    "N": sol.method.N,
                    "iterations": sum(h.iterations for h in sol.mesh_history),
                    "time": sol.stats["total_time"],
                }
                print(
                    f"{name:16s} {solver:6s} {formulation:7s} {r['status']:7s} {r['cost']:10.4f} "
                    f"{r['N']:4d} {r['iterations']:5d} {r['time']:8.3f}"
                )
                csv.append(f"{name},{solver},{formulation},{r['status']},{r['cost']:.10g},")
                csv[-1] += f"{r['N']},{r['iterations']},{r['time']:.4f}"
    (out / "methods.csv").write_text("\n".join(csv) + "\n")
    print(f"cost in N²·m²·s; wrote {out / 'methods.csv'}")
    return rows


if __name__ == "__main__":
    main(*sys.argv[1:])
