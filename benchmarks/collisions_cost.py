"""What collision avoidance costs: the UR5 move of the acceptance test (its straight
joint-space path runs through a 0.15 m ball), solved with and without ``AvoidCollisions``.

Both from the straight-line guess on Hermite-Simpson(N=20). Printed per variant: the time
to make the Problem [s] (tracing the rows), the NLP build time on N=20 [s]
(``stats["build_time"]``: transcription and IPOPT set-up) and the solve time of that one
round [s], then the refined solve (at most 4 rounds, until the dense residual and every
limit and clearance hold at 1 kHz; every round builds its own mesh's NLP): total time
[s], refinement rounds, final intervals; the constraint rows of the N=20 NLP, and the
least clearance on the 1 kHz samples [mm]. Three runs each, the median times. The last two
rows: examples/ur5_around_obstacle.py's move (tool rotation held within 2°, q(T) free)
without and with the ball and the table (and self-collision).

Run:  python benchmarks/collisions_cost.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import models
import ocp
from tests import robots

Q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
QT = np.array([2.0, -1.2, 1.5, -1.9, -1.57, 0.0])
BALL = ocp.Sphere([0.25, 0.50, 0.22], 0.15)
MARGIN = 0.01


def run(dyn, constraints, make=None) -> dict:
    from ocp.collocation import solving

    solving.clear_cache()  # every run builds its NLPs
    t0 = time.perf_counter()
    if make is not None:
        problem = make()
    else:
        problem = ocp.Problem(
            dyn, T=2.0, q0=Q0, qT=QT, constraints=constraints, objective="acceleration"
        )
    t_problem = time.perf_counter() - t0
    first = ocp.solve(problem, ocp.HermiteSimpson(N=20), max_refinements=0)
    solving.clear_cache()
    sol = ocp.solve(problem, ocp.HermiteSimpson(N=20), max_refinements=4)
    out = {
        "ok": sol.verdict.ok,
        "problem": t_problem,
        "build": first.stats["build_time"],
        "first": first.stats["solve_time"],
        "total": sol.stats["total_time"],
        "rounds": sol.stats["refinements"],
        "intervals": sol.method.N,
        "rows": first.stats["n_constraints"],
        "clearance": float("nan"),
    }
    avoid = [c for c in problem.constraints if isinstance(c, ocp.AvoidCollisions)]
    if avoid:
        d = sol.trajectory.resample(1000.0)
        tr = problem.path_terms[problem.constraints.index(avoid[0]) - len(problem.constraints)]
        out["clearance"] = 1000 * tr.evaluate(d.t, d.q, d.qd, d.qdd, d.tau).min()
    return out


def _example():
    """examples/ur5_around_obstacle.py as a module."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "ur5_around_obstacle.py"
    spec = importlib.util.spec_from_file_location("ur5_around_obstacle", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    dyn = models.derive(robots.ur5()[0])
    variants = {
        "without obstacles": [],
        "ball, no self-collision": [
            ocp.AvoidCollisions(
                BALL, self_collision=False, margin=MARGIN, geometry=robots.UR5_SPHERES
            )
        ],
        "ball + self-collision": [
            ocp.AvoidCollisions(BALL, margin=MARGIN, geometry=robots.UR5_SPHERES)
        ],
    }
    print(
        f"{'variant':26s} {'ok':>3s} {'Problem [s]':>11s} {'build [s]':>9s} {'solve [s]':>9s} "
        f"{'refined [s]':>11s} "
        f"{'rounds':>6s} {'N':>4s} {'rows':>6s} {'clearance [mm]':>14s}"
    )
    ex = _example()
    variants["example, no obstacles"] = lambda: ex.build_problem(dyn, obstacles=())
    variants["example (ball, table)"] = lambda: ex.build_problem(dyn)
    for name, cons in variants.items():
        make = cons if callable(cons) else None
        runs = [run(dyn, [] if make else cons, make) for _ in range(3)]
        med = {
            k: statistics.median(r[k] for r in runs) for k in ("problem", "build", "first", "total")
        }
        r = runs[-1]
        print(
            f"{name:26s} {'yes' if r['ok'] else 'no':>3s} {med['problem']:11.3f} "
            f"{med['build']:9.3f} {med['first']:9.3f} {med['total']:11.3f} {r['rounds']:6d} "
            f"{r['intervals']:4d} "
            f"{r['rows']:6d} {r['clearance']:14.2f}"
        )


if __name__ == "__main__":
    main()
