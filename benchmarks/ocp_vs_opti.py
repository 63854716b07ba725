"""UR5 minimum-torque rest-to-rest motion: ``ocp.solve`` against what a user writes today.

Baseline: CasADi Opti, urdf2casadi's RNEA as the inverse-dynamics constraint, IPOPT with
``expand=True`` (Opti's default MX graph is ~20x slower), written the way a competent Opti
user writes it: whole-matrix constraints, the RNEA mapped over the nodes. Two transcriptions:

* trapezoidal: q, q̇, q̈ at N+1 nodes, trapezoidal collocation of q and q̇,
  τ = RNEA(q, q̇, q̈) within the effort limits, trapezoidal quadrature of τᵀτ;
* Hermite-Simpson (separated form, midpoint variables): q, q̇, q̈ at the nodes and the
  midpoints, Simpson's rule for q and q̇, the Hermite midpoint conditions, τ = RNEA at the
  2N+1 points within the effort limits, Simpson quadrature of τᵀτ.

URDF position and velocity limits hold at the baseline's points only.

Ours: ``ocp.solve`` on the Lagrange-Euler model of the same URDF (``models.from_urdf``).

Three parts:

1. fixed mesh: ours ``Trapezoidal(N)`` with ``max_refinements=0`` vs the trapezoidal
   baseline on the same N; a re-solve with new boundary states (the NLP is reused) and the
   forward-dynamics formulation. Goals: ours <= 0.5 of the baseline, a re-solve <= 0.25.
2. the reach of the issue with ``ocp.solve(problem)`` defaults: Hermite-Simpson on 25
   intervals, refined until the dense dynamics residual is <= 1e-3 of the effort limits and
   every limit holds on the 1 kHz samples.
3. the baseline at the same accuracy: its N is doubled from 25, then bisected, to the
   smallest N whose own dense residual is <= 1e-3. Goal: ours (2.) <= 0.5 of it.

The residual of a baseline solution is measured as ours is (``ocp.collocation.refinement``):
on its own interpolant, the method's polynomials of its transcription
(:class:`ocp.collocation.methods.CollocationPolynomial`; trapezoidal: q̈ and τ linear between
the nodes, q̇ the integral of q̈, q the integral of the linear interpolant of q̇, which keeps
q continuous at the nodes; Hermite-Simpson: quadratic q̈ and τ through node, midpoint, node),
at the 1 kHz samples plus 10 points per interval, max |τ(t) − ID(q(t), q̇(t), q̈(t))| divided by
each joint's effort limit. ID is our ``inverse_dynamics`` and, as a cross-check, urdf2casadi's
RNEA on the same samples (this URDF has zero damping and friction and no armature, so both are
the rigid-body inverse dynamics). The baseline's limits are checked on the same 1 kHz samples
(``ocp.limit_checks.violations``).

Timings: every run includes loading the URDF and building the model and the NLP (our NLP
cache is cleared); rounds are interleaved (each contender once per round, the order reversed
every other round); min and median over the rounds; the machine load (os.getloadavg) before
and after; a cold figure is one run in a fresh process (the min over as many fresh
processes as rounds). urdf2casadi is a benchmark-only dependency (the ``bench`` extra).

Run: python benchmarks/ocp_vs_opti.py [--N 50] [--repeat 3] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import casadi as cs
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import models  # noqa: E402
import ocp  # noqa: E402
from ocp.collocation.methods import CollocationPolynomial  # noqa: E402
from ocp.collocation.refinement import DEFAULT_RATE, POINTS_PER_INTERVAL  # noqa: E402
from ocp.collocation.solving import clear_cache  # noqa: E402
from ocp.limit_checks import violations  # noqa: E402
from ocp.trajectory import uniform_times  # noqa: E402
from tests.robots import TOOL_FRAME, ur5  # noqa: E402

T = 2.0
# part 1 (fixed mesh)
Q0 = np.array([0.0, -np.pi / 2, np.pi / 2, 0.0, np.pi / 2, 0.0])
QT = np.array([1.0, -1.0, 1.0, -0.5, 1.0, 0.5])
QT2 = np.array([-0.5, -1.2, 1.4, 0.3, 1.2, -0.4])
# parts 2 and 3 (the reach of the issue)
Q0_REACH = np.array([0.0, -1.57, 1.57, 0.0, 0.0, 0.0])
QT_REACH = np.array([1.2, -0.8, 0.9, 0.6, -0.5, 1.0])
TOLERANCE = 1e-3
SCHEMES = {"trapezoidal": ocp.Trapezoidal, "hermite_simpson": ocp.HermiteSimpson}
SCHEME_LABEL = {"trapezoidal": "trapezoidal", "hermite_simpson": "Hermite-Simpson"}


# ---------------------------------------------------------------------- baseline
def u2c_rnea(urdf: Path) -> cs.Function:
    """urdf2casadi's RNEA of the UR5 chain base_link → tool0, gravity −9.81 z."""
    from urdf2casadi.urdfparser import URDFparser
    from urdf_parser_py.xml_reflection import core

    core.on_error = lambda _message: None  # silence "Unknown attribute" chatter
    parser = URDFparser()
    parser.from_file(str(urdf))
    return parser.get_inverse_dynamics_rnea("base_link", TOOL_FRAME["ur5"], gravity=[0, 0, -9.81])


def _opti_trapezoidal(opti: cs.Opti, rnea: cs.Function, n: int, N: int) -> tuple:
    """Trapezoidal collocation: (Q, QD, QDD, TAU, J), the columns the N+1 nodes."""
    h = T / N
    Q, QD, QDD = (opti.variable(n, N + 1) for _ in range(3))
    TAU = rnea.map(N + 1)(Q, QD, QDD)
    opti.subject_to(Q[:, 1:] == Q[:, :-1] + h / 2 * (QD[:, :-1] + QD[:, 1:]))
    opti.subject_to(QD[:, 1:] == QD[:, :-1] + h / 2 * (QDD[:, :-1] + QDD[:, 1:]))
    sq = cs.sum1(TAU**2)
    J = h / 2 * (cs.sum2(sq[:, :-1]) + cs.sum2(sq[:, 1:]))
    return Q, QD, QDD, TAU, J


def _opti_hermite_simpson(opti: cs.Opti, rnea: cs.Function, n: int, N: int) -> tuple:
    """Separated Hermite-Simpson: (Q, QD, QDD, TAU, J), the columns nodes (even) and
    midpoints (odd), 2N+1 in all."""
    h = T / N
    Q, QD, QDD = (opti.variable(n, 2 * N + 1) for _ in range(3))
    TAU = rnea.map(2 * N + 1)(Q, QD, QDD)
    for x, xd in ((Q, QD), (QD, QDD)):
        a, m, b = x[:, 0:-1:2], x[:, 1::2], x[:, 2::2]
        da, dm, db = xd[:, 0:-1:2], xd[:, 1::2], xd[:, 2::2]
        opti.subject_to(b == a + h / 6 * (da + 4 * dm + db))  # Simpson
        opti.subject_to(m == (a + b) / 2 + h / 8 * (da - db))  # Hermite midpoint
    sq = cs.sum1(TAU**2)
    J = h / 6 * (cs.sum2(sq[:, 0:-1:2]) + 4 * cs.sum2(sq[:, 1::2]) + cs.sum2(sq[:, 2::2]))
    return Q, QD, QDD, TAU, J


def baseline(urdf: Path, robot, N: int, q0, qT, scheme: str = "trapezoidal") -> dict:
    """Opti + urdf2casadi RNEA + IPOPT(expand=True), timed from loading the URDF. The
    result holds the solution's interpolant under "poly" (None when the solve failed)."""
    t0 = time.perf_counter()
    rnea = u2c_rnea(urdf)
    n = robot.n_dof
    opti = cs.Opti()
    build = _opti_trapezoidal if scheme == "trapezoidal" else _opti_hermite_simpson
    Q, QD, QDD, TAU, J = build(opti, rnea, n, N)
    eff, vel, lim = robot.limits.effort, robot.limits.velocity, robot.limits
    opti.subject_to(opti.bounded(-eff, TAU, eff))
    opti.subject_to(opti.bounded(-vel, QD, vel))
    opti.subject_to(opti.bounded(lim.q_lower, Q, lim.q_upper))
    opti.subject_to(Q[:, 0] == q0)
    opti.subject_to(Q[:, -1] == qT)
    opti.subject_to(QD[:, 0] == 0)
    opti.subject_to(QD[:, -1] == 0)
    opti.minimize(J)
    s = np.linspace(0, 1, Q.shape[1])
    opti.set_initial(Q, q0[:, None] + (qT - q0)[:, None] * s[None, :])
    opti.set_initial(QD, np.tile(((qT - q0) / T)[:, None], (1, Q.shape[1])))
    opti.solver("ipopt", {"expand": True, "print_time": False}, {"print_level": 0, "sb": "yes"})
    try:
        sol = opti.solve()
        stats, cost, ok = sol.stats(), float(sol.value(J)), True
        values = [np.asarray(sol.value(v)).T for v in (Q, QD, QDD, TAU)]
        poly = baseline_poly(scheme, N, *values)
    except RuntimeError:
        stats, cost, ok, poly = opti.stats(), float("nan"), False, None
    total = time.perf_counter() - t0
    return {
        "total": total,
        "iterations": stats["iter_count"],
        "cost": cost,
        "success": ok,
        "N": N,
        "poly": poly,
    }


def baseline_poly(scheme: str, N: int, q, qd, qdd, tau) -> CollocationPolynomial:
    """The interpolant of a baseline solution (arrays (points, n) in column order): the
    polynomials of the same method in our toolkit, which the baseline's equations are."""
    t_nodes = np.linspace(0.0, T, N + 1)
    step = 1 if scheme == "trapezoidal" else 2
    m = step + 1
    idx = np.arange(N)[:, None] * step + np.arange(m)[None, :]  # (N, m) points of interval k
    return CollocationPolynomial(
        SCHEMES[scheme](N), t_nodes, q[::step], qd[::step], qd[idx], qdd[idx], tau[idx]
    )


# ---------------------------------------------------------------------- dense check
def dense_check(poly: CollocationPolynomial, dyn, rnea: cs.Function, robot) -> dict:
    """Residual and limits of an interpolant on the samples of ``refinement.assess``: the
    1 kHz samples plus 10 points per interval (residual), the 1 kHz samples (limits)."""
    t_rate = np.minimum(uniform_times(T, DEFAULT_RATE), T)
    s = (np.arange(POINTS_PER_INTERVAL) + 0.5) / POINTS_PER_INTERVAL
    t_in = (poly.t_nodes[:-1, None] + s[None, :] * poly.h[:, None]).reshape(-1)
    x = poly(np.concatenate([t_rate, t_in]))
    eff = robot.limits.effort
    ours_id = dyn.inverse_dynamics(x["q"], x["qd"], x["qdd"])
    u2c_id = np.asarray(rnea.map(len(x["q"]))(x["q"].T, x["qd"].T, x["qdd"].T)).T
    rate = poly(t_rate)
    found = violations(robot.limits, t_rate, q=rate["q"], qd=rate["qd"], tau=rate["tau"])
    return {
        "residual": float(np.max(np.abs(x["tau"] - ours_id) / eff)),
        "residual_u2c": float(np.max(np.abs(x["tau"] - u2c_id) / eff)),
        "velocity_ratio": float(np.max(np.abs(rate["qd"]) / robot.limits.velocity)),
        "effort_ratio": float(np.max(np.abs(rate["tau"]) / eff)),
        "violations": found,
    }


def accurate_N(urdf, robot, dyn, rnea, scheme: str, tolerance: float) -> tuple[int, list]:
    """Smallest N whose baseline residual is <= tolerance: doubling from 25, then a
    bisection to 5% of N. Returns (N, [(N, residual, seconds), ...] of every try)."""
    tries = {}

    def residual(N: int) -> float:
        run = baseline(urdf, robot, N, Q0_REACH, QT_REACH, scheme)
        r = dense_check(run["poly"], dyn, rnea, robot)["residual"] if run["success"] else np.inf
        tries[N] = (N, r, run["total"])
        return r

    lo, hi = 0, 25
    while residual(hi) > tolerance:
        lo, hi = hi, 2 * hi
        if hi > 6400:
            raise RuntimeError(f"{scheme} baseline never reaches {tolerance:g}")
    while hi - lo > max(1, 0.05 * hi):
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if residual(mid) <= tolerance else (mid, hi)
    return hi, [tries[k] for k in sorted(tries)]


# ---------------------------------------------------------------------- ours
def ours_fixed(urdf: Path, N: int, q0, qT, formulation="inverse") -> tuple[dict, ocp.Solution]:
    """URDF → model → Problem → one solve on Trapezoidal(N) (max_refinements=0), all timed
    (our NLP cache cleared first)."""
    clear_cache()
    t0 = time.perf_counter()
    dyn = models.derive(models.from_urdf(urdf, tip=TOOL_FRAME["ur5"]))
    pr = ocp.Problem(dyn, T=T, q0=q0, qT=qT, objective="torque")
    sol = ocp.solve(pr, ocp.Trapezoidal(N), formulation=formulation, max_refinements=0)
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


def ours_refining(urdf: Path) -> tuple[dict, ocp.Solution]:
    """URDF → model → Problem → ``ocp.solve(problem)`` with its defaults, all timed (our
    NLP cache cleared first)."""
    clear_cache()
    t0 = time.perf_counter()
    dyn = models.derive(models.from_urdf(urdf, tip=TOOL_FRAME["ur5"]))
    pr = ocp.Problem(dyn, T=T, q0=Q0_REACH, qT=QT_REACH, objective="torque")
    sol = ocp.solve(pr)
    total = time.perf_counter() - t0
    return {
        "total": total,
        "iterations": sum(r.iterations for r in sol.mesh_history),
        "cost": sol.cost,
        "success": sol.success,
        "N": sol.method.N,
        "rounds": len(sol.mesh_history),
        "residual": sol.residual,
        "verdict": sol.verdict.status,
    }, sol


# ---------------------------------------------------------------------- timing
def interleaved(contenders: dict, repeat: int) -> dict:
    """{name: [result, ...]}: ``repeat`` rounds, each contender once per round, the order
    reversed every other round. A contender is a function returning a dict with "total"."""
    runs = {name: [] for name in contenders}
    names = list(contenders)
    for k in range(repeat):
        for name in names if k % 2 == 0 else names[::-1]:
            runs[name].append(contenders[name]())
    return runs


def summary(results: list) -> dict:
    """The fastest result with "min" and "median" of the totals [s]."""
    totals = [r["total"] for r in results]
    fastest = dict(min(results, key=lambda r: r["total"]))
    return {**fastest, "min": min(totals), "median": statistics.median(totals)}


def cold(kind: str, N: int = 0) -> dict:
    """{"total": [s]} of one run in a fresh process ("ours_refining" or a baseline scheme)."""
    cmd = [sys.executable, __file__, "--cold", kind, "--N", str(N)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _cold_main(kind: str, N: int) -> None:
    import urdf2casadi.urdfparser  # noqa: F401  (module imports are not timed, as ours)

    robot, urdf = ur5()
    if kind == "ours_refining":
        run = ours_refining(urdf)[0]
    else:
        run = baseline(urdf, robot, N, Q0_REACH, QT_REACH, kind)
    print(json.dumps({"total": run["total"]}))


# ---------------------------------------------------------------------- parts
def part_fixed(urdf, robot, N: int, repeat: int) -> dict:
    """Part 1: the fixed-mesh comparison."""
    first = interleaved(
        {
            "base": lambda: baseline(urdf, robot, N, Q0, QT),
            "inv": lambda: ours_fixed(urdf, N, Q0, QT)[0],
            "fwd": lambda: ours_fixed(urdf, N, Q0, QT, "forward")[0],
            "base2": lambda: baseline(urdf, robot, N, Q0, QT2),
        },
        repeat,
    )
    _, sol = ours_fixed(urdf, N, Q0, QT)  # its NLP back in the (cleared) cache, untimed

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

    second = interleaved(
        {"re": lambda: resolve("auto"), "warm": lambda: resolve("previous")}, repeat
    )
    s = {k: summary(v) for k, v in {**first, **second}.items()}
    print(
        f"1. fixed mesh: T = {T} s, trapezoidal N = {N}, max_refinements=0, min ∫τᵀτ, URDF "
        f"limits at the nodes ({repeat} rounds; totals include loading the URDF and building)"
    )
    inv, fwd = s["inv"], s["fwd"]
    rows = [
        ("baseline Opti+urdf2casadi (expand)", s["base"], ""),
        ("ours, inverse (build+solve)", inv, _split(inv)),
        ("ours, re-solve new qT", s["re"], f"NLP reused: {s['re']['cached']}, straight line"),
        ("ours, re-solve new qT, warm start", s["warm"], "guess: the previous solution"),
        ("baseline, new qT from scratch", s["base2"], ""),
        ("ours, forward (build+solve)", fwd, _split(fwd)),
    ]
    _table(rows)
    ratio = inv["min"] / s["base"]["min"]
    ratio_re = s["re"]["min"] / s["base"]["min"]
    print(f"   ratio ours/baseline (min): {ratio:.3f} (goal <= 0.5: {_met(ratio <= 0.5)})")
    print(
        f"   ratio re-solve/baseline (min): {ratio_re:.3f} (goal <= 0.25: {_met(ratio_re <= 0.25)}); "
        f"warm start {s['warm']['min'] / s['base']['min']:.3f}"
    )
    return {"summary": s, "ratio": ratio, "ratio_resolve": ratio_re}


def part_accuracy(urdf, robot, repeat: int, schemes: list, with_cold: bool) -> dict:
    """Parts 2 and 3: ours refining vs the baseline at the same dense residual."""
    dyn = models.derive(robot)
    rnea = u2c_rnea(urdf)
    found = {sc: accurate_N(urdf, robot, dyn, rnea, sc, TOLERANCE) for sc in schemes}
    keep = {}

    def ours_run():
        result, keep["sol"] = ours_refining(urdf)
        return result

    def base_run(sc):
        return lambda: baseline(urdf, robot, found[sc][0], Q0_REACH, QT_REACH, sc)

    runs = interleaved({"ours": ours_run, **{sc: base_run(sc) for sc in schemes}}, repeat)
    s = {k: summary(v) for k, v in runs.items()}
    checks = {sc: dense_check(s[sc]["poly"], dyn, rnea, robot) for sc in schemes}
    sol = keep["sol"]
    checks["ours"] = dense_check(sol.trajectory.interpolation, dyn, rnea, robot)
    colds = {}
    if with_cold:  # fresh processes, interleaved like the warm rounds; the min of each
        fresh = {"ours": lambda: cold("ours_refining")}
        fresh.update({sc: (lambda sc=sc: cold(sc, found[sc][0])) for sc in schemes})
        colds = {k: min(r["total"] for r in v) for k, v in interleaved(fresh, repeat).items()}
    _print_accuracy(s, checks, found, colds, sol, schemes, repeat)
    best = min(schemes, key=lambda sc: s[sc]["min"])
    ratio = s["ours"]["min"] / s[best]["min"]
    ratio_med = s["ours"]["median"] / s[best]["median"]
    print(
        f"   ratio ours_refining/baseline at the same accuracy ({SCHEME_LABEL[best]}, the faster): "
        f"{ratio:.3f} min, {ratio_med:.3f} median (goal <= 0.5: {_met(ratio <= 0.5)})"
    )
    for sc in schemes:
        r = s["ours"]["min"] / s[sc]["min"]
        c = f", cold {colds['ours'] / colds[sc]:.3f}" if colds else ""
        print(f"     vs {SCHEME_LABEL[sc]:16}: {r:.3f} min{c}")
    return {"summary": s, "checks": checks, "found": found, "cold": colds, "ratio": ratio}


def _print_accuracy(s, checks, found, colds, sol, schemes, repeat) -> None:
    print(
        f"\n2./3. reach q0 = {Q0_REACH.tolist()} → qT = {QT_REACH.tolist()}, T = {T} s, min ∫τᵀτ, "
        f"URDF limits; dense residual tolerance {TOLERANCE:g} of the effort limits ({repeat} rounds)"
    )
    for sc in schemes:
        tries = ", ".join(f"N={n}: {r:.2e} ({t:.2f} s)" for n, r, t in found[sc][1])
        print(f"   {SCHEME_LABEL[sc]} baseline search (residual, time): {tries}")
    head = (
        f"   {'':42} {'N':>5} {'rounds':>6} {'min [s]':>8} {'med [s]':>8} {'cold [s]':>8} "
        f"{'iters':>6} {'cost':>10} {'residual':>9} {'(u2c)':>9} {'|q̇|/lim':>8}  limits on 1 kHz"
    )
    print(head)
    o = s["ours"]
    labels = {"ours": "ours, ocp.solve(problem) defaults"}
    labels.update({sc: f"baseline {SCHEME_LABEL[sc]} at same accuracy" for sc in schemes})
    for key in ["ours", *schemes]:
        r, c = s[key], checks[key]
        rounds = o["rounds"] if key == "ours" else 1
        cold_s = f"{colds[key]:8.3f}" if colds else f"{'-':>8}"
        lim = "hold" if not c["violations"] else _violations(c["violations"])
        print(
            f"   {labels[key]:42} {r['N']:5d} {rounds:6d} {r['min']:8.3f} {r['median']:8.3f} "
            f"{cold_s} {r['iterations']:6d} {r['cost']:10.4f} {c['residual']:9.2e} "
            f"{c['residual_u2c']:9.2e} {c['velocity_ratio']:8.4f}  {lim}"
        )
    print(
        f"   ours: verdict {o['verdict']!r}, residual (assess) {o['residual']:.3e}, "
        f"final mesh {sol.method!r}; rounds:"
    )
    for k, rd in enumerate(sol.mesh_history):
        print(
            f"     round {k}: N={rd.intervals:3d}  {rd.time:6.3f} s  {rd.iterations:3d} iters  "
            f"limit points {rd.limit_points:4d}  residual {rd.residual:.2e}  "
            f"violations {rd.violations}  cached {rd.cached}"
        )


# ---------------------------------------------------------------------- printing
def _split(r: dict) -> str:
    return f"build {r['build']:.3f}, solve {r['solve']:.3f} (evaluations {r['eval']:.3f})"


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _violations(found: list) -> str:
    """k broken (kinds): the worst two with how far beyond their limit (relative)."""
    kinds = sorted({v.kind for v in found})
    worst = sorted(found, key=lambda v: -v.excess_ratio)[:2]
    return f"{len(found)} broken ({', '.join(kinds)}): " + "; ".join(
        f"{v.joint} +{v.excess_ratio:.1e}" for v in worst
    )


def _table(rows: list) -> None:
    print(f"   {'':36} {'min [s]':>8} {'med [s]':>8} {'iters':>6} {'cost':>12}")
    for name, r, note in rows:
        print(
            f"   {name:36} {r['min']:8.3f} {r['median']:8.3f} {r['iterations']:6d} "
            f"{r['cost']:12.4f}   {note}"
        )


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=50, help="intervals of the fixed-mesh part")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved rounds of each part")
    ap.add_argument(
        "--quick", action="store_true", help="1 round, Hermite-Simpson baseline only, no cold runs"
    )
    ap.add_argument("--cold", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.cold:
        _cold_main(args.cold, args.N)
        return {}
    repeat = 1 if args.quick else args.repeat
    schemes = ["hermite_simpson"] if args.quick else list(SCHEMES)
    robot, urdf = ur5()
    load0 = os.getloadavg()
    print(
        f"load average before: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} ({os.cpu_count()} cores)"
    )
    fixed = part_fixed(urdf, robot, args.N, repeat)
    accuracy = part_accuracy(urdf, robot, repeat, schemes, with_cold=not args.quick)
    load1 = os.getloadavg()
    print(f"load average after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    return {"fixed": fixed, "accuracy": accuracy, "load": (load0, load1)}


if __name__ == "__main__":
    main()
