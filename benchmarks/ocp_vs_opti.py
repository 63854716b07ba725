"""UR5 minimum-torque rest-to-rest motion: ``ocp.solve`` against what a user writes today.

Baseline: CasADi Opti, urdf2casadi's RNEA as the inverse-dynamics constraint, the same
trapezoidal transcription (q, q̇, q̈ at N+1 nodes, trapezoidal collocation of q and q̇,
τ = RNEA(q, q̇, q̈) within the effort limits, trapezoidal quadrature of τᵀτ), URDF position
and velocity limits, IPOPT with ``expand=True`` (Opti's default MX graph is ~20x slower).

Ours: ``ocp.solve(Problem(dyn, T=2, ...), Trapezoidal(50))`` on the Lagrange-Euler model
of the same URDF (``models.from_urdf``), then a re-solve with new boundary states (the NLP
is reused) and the forward-dynamics formulation for comparison.

Goal: ours <= 0.5 of the baseline's build+solve time, a re-solve <= 0.25 of it.
urdf2casadi is a benchmark-only dependency (the ``bench`` extra).

Run: python benchmarks/ocp_vs_opti.py [--N 50] [--repeat 3]
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

import casadi as cs
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import models  # noqa: E402
import ocp  # noqa: E402
from tests.robots import TOOL_FRAME, ur5  # noqa: E402

Q0 = np.array([0.0, -np.pi / 2, np.pi / 2, 0.0, np.pi / 2, 0.0])
QT = np.array([1.0, -1.0, 1.0, -0.5, 1.0, 0.5])
QT2 = np.array([-0.5, -1.2, 1.4, 0.3, 1.2, -0.4])
T = 2.0


def baseline(urdf: Path, robot, N: int, q0, qT) -> dict:
    """Opti + urdf2casadi RNEA + trapezoidal collocation + IPOPT(expand=True)."""
    from urdf2casadi.urdfparser import URDFparser

    t0 = time.perf_counter()
    parser = URDFparser()
    parser.from_file(str(urdf))
    rnea = parser.get_inverse_dynamics_rnea("base_link", TOOL_FRAME["ur5"], gravity=[0, 0, -9.81])
    n = robot.n_dof
    h = T / N
    opti = cs.Opti()
    Q = opti.variable(n, N + 1)
    QD = opti.variable(n, N + 1)
    QDD = opti.variable(n, N + 1)
    tau = [rnea(Q[:, k], QD[:, k], QDD[:, k]) for k in range(N + 1)]
    J = 0
    for k in range(N):
        opti.subject_to(Q[:, k + 1] == Q[:, k] + h / 2 * (QD[:, k] + QD[:, k + 1]))
        opti.subject_to(QD[:, k + 1] == QD[:, k] + h / 2 * (QDD[:, k] + QDD[:, k + 1]))
        J += h / 2 * (cs.sumsqr(tau[k]) + cs.sumsqr(tau[k + 1]))
    eff, vel = robot.limits.effort, robot.limits.velocity
    for k in range(N + 1):
        opti.subject_to(opti.bounded(-eff, tau[k], eff))
        opti.subject_to(opti.bounded(-vel, QD[:, k], vel))
        opti.subject_to(opti.bounded(robot.limits.q_lower, Q[:, k], robot.limits.q_upper))
    opti.subject_to(Q[:, 0] == q0)
    opti.subject_to(Q[:, N] == qT)
    opti.subject_to(QD[:, 0] == 0)
    opti.subject_to(QD[:, N] == 0)
    opti.minimize(J)
    s = np.linspace(0, 1, N + 1)
    opti.set_initial(Q, (q0[:, None] + (qT - q0)[:, None] * s[None, :]))
    opti.set_initial(QD, np.tile(((qT - q0) / T)[:, None], (1, N + 1)))
    opti.solver("ipopt", {"expand": True, "print_time": False}, {"print_level": 0, "sb": "yes"})
    try:
        sol = opti.solve()
        stats, cost, ok = sol.stats(), float(sol.value(J)), True
    except RuntimeError:
        stats, cost, ok = opti.stats(), float("nan"), False
    total = time.perf_counter() - t0
    return {"total": total, "iterations": stats["iter_count"], "cost": cost, "success": ok}


def ours(urdf: Path, N: int, q0, qT, formulation="inverse") -> tuple[dict, ocp.Solution]:
    """URDF → model → Problem → solve, all timed (nothing cached from earlier runs)."""
    importlib.import_module("ocp.collocation.solving").clear_cache()
    t0 = time.perf_counter()
    dyn = models.derive(models.from_urdf(urdf, tip=TOOL_FRAME["ur5"]))
    pr = ocp.Problem(dyn, T=T, q0=q0, qT=qT, objective="torque")
    sol = ocp.solve(pr, ocp.Trapezoidal(N), formulation=formulation)
    total = time.perf_counter() - t0
    st = sol.stats
    return {
        "total": total,
        "build": st["build_time"],
        "solve": st["solve_time"],
        "eval": st["eval_time"],
        "iterations": sol.iterations,
        "cost": sol.cost,
        "success": sol.success,
    }, sol


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each; the best is reported")
    args = ap.parse_args(argv)
    robot, urdf = ur5()

    def best(runs):
        return min(runs, key=lambda r: r["total"])

    base = best([baseline(urdf, robot, args.N, Q0, QT) for _ in range(args.repeat)])
    runs = [ours(urdf, args.N, Q0, QT) for _ in range(args.repeat)]
    inv, sol = min(runs, key=lambda rs: rs[0]["total"])

    def resolve(guess):
        t1 = time.perf_counter()
        again = sol.resolve(qT=QT2, initial_guess=guess)
        return {
            "total": time.perf_counter() - t1,
            "iterations": again.iterations,
            "cost": again.cost,
            "success": again.success,
            "cached": again.stats["cached"],
        }

    re = best([resolve("auto") for _ in range(args.repeat)])
    re_warm = best([resolve("previous") for _ in range(args.repeat)])
    fwd = best([ours(urdf, args.N, Q0, QT, "forward")[0] for _ in range(args.repeat)])
    base2 = best([baseline(urdf, robot, args.N, Q0, QT2) for _ in range(args.repeat)])

    print(
        f"UR5, rest to rest, T = {T} s, trapezoidal N = {args.N}, min ∫τᵀτ, URDF limits "
        f"(best of {args.repeat}; totals include loading the URDF and building the model)"
    )
    rows = [
        ("baseline Opti+urdf2casadi (expand)", base, ""),
        (
            "ours, inverse (build+solve)",
            inv,
            f"build {inv['build']:.3f}, solve {inv['solve']:.3f} (evaluations {inv['eval']:.3f})",
        ),
        ("ours, re-solve new qT", re, f"NLP reused: {re['cached']}, straight-line guess"),
        ("ours, re-solve new qT, warm start", re_warm, "guess: the previous solution"),
        ("baseline, new qT from scratch", base2, ""),
        (
            "ours, forward (build+solve)",
            fwd,
            f"build {fwd['build']:.3f}, solve {fwd['solve']:.3f} (evaluations {fwd['eval']:.3f})",
        ),
    ]
    print(f"{'':36} {'total [s]':>10} {'iters':>6} {'cost':>12}")
    for name, r, note in rows:
        print(f"{name:36} {r['total']:10.3f} {r['iterations']:6d} {r['cost']:12.4f}   {note}")
    ratio = inv["total"] / base["total"]
    ratio_re = re["total"] / base["total"]
    print(f"ratio ours/baseline: {ratio:.3f} (goal <= 0.5: {'met' if ratio <= 0.5 else 'NOT met'})")
    print(
        f"ratio re-solve/baseline: {ratio_re:.3f} (goal <= 0.25: "
        f"{'met' if ratio_re <= 0.25 else 'NOT met'}); warm start {re_warm['total'] / base['total']:.3f}"
    )
    print(
        f"inverse vs forward: {inv['iterations']} vs {fwd['iterations']} iterations, "
        f"{inv['total']:.3f} vs {fwd['total']:.3f} s"
    )
    return {
        "baseline": base,
        "ours": inv,
        "resolve": re,
        "resolve_warm": re_warm,
        "forward": fwd,
        "ratio": ratio,
        "ratio_resolve": ratio_re,
    }


if __name__ == "__main__":
    main()
