"""Mesh refinement to a tolerance and limits on the dense samples: what makes a solve's
result one that a controller can run.

After each solve, :func:`assess` measures on the method's own polynomials (those that
``solution.trajectory.sample``/``resample`` use):

* the dynamics residual r(t) = ID(q(t), q̇(t), q̈(t)) − τ(t), on the samples at the
  output rate and on :data:`POINTS_PER_INTERVAL` points inside every interval. It is taken
  relative to each joint's *scale*: its effort limit, or, when the joint has none, its peak
  |τ| on the samples; a joint whose scale is still 0 (a passive joint, a joint at rest)
  takes the largest scale of the others (1 when all are 0);
* every limit of the problem (q, q̇, q̈, jerk, τ) on the samples at the output rate
  (:func:`ocp.limit_checks.violations`), and every path constraint
  (:class:`ocp.PathConstraint`, :func:`ocp.limit_checks.bound_violations`; its violations
  are named by the constraint and count as broken limits in the verdict).

:func:`refine` then splits each interval whose residual exceeds the tolerance into
⌈(r_k / tol)^(1/m)⌉ parts (2 to 4; m the method's points per interval, about the order of
the residual), and each interval whose acceleration changes so fast that its velocity
may be misplaced (:data:`MAX_VARIATION`). Every run of samples beyond a limit adds its
worst sample as a *limit point*, where the re-solve bounds that quantity on the
polynomials (:meth:`ocp.collocation.transcription.Transcription.bounds`), and so do the
midpoints between the collocation points of that interval (where a polynomial pinned at
its points bulges next); a broken path constraint does the same (its rows follow the
limit rows), also at :data:`RUN_POINTS` samples spread over each run that broke it, and
splits the intervals where it broke. Once a limit is broken, samples within :data:`NEAR_LIMIT` of a
bound get a limit point too, one per interval and quantity.

Why the variation rule: the residual measures consistency, not whether the mesh resolves
the optimum. On the Panda's minimum-torque move the light wrist joints ride their
velocity limits with fast transitions between; on a mesh with a small residual the 1 kHz
velocities still differed from a 4x finer mesh's by 15 % of the limit there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ocp.collocation.custom_terms import row_names
from ocp.collocation.methods import Method
from ocp.limit_checks import (
    bound_peaks,
    bound_violations,
    peak_samples,
    rms_violations,
    violations,
)
from ocp.trajectory import Trajectory
from ocp.verdict import Check, Verdict

#: Residual samples inside each mesh interval (besides the output-rate samples).
POINTS_PER_INTERVAL = 10
#: An interval k is split when h_k · (range of q̈_j in it) exceeds this fraction of a
#: joint's velocity limit (its peak |q̇| when unlimited): a fast transition (a limit arc's
#: start, a near bang-bang switch) gets enough intervals for its velocity to be that of a
#: finer mesh (the Panda move of the tests: within 2 % of the limits of a 4x finer mesh).
MAX_VARIATION = 0.2
#: Refinement never makes a mesh of more intervals than this.
MAX_INTERVALS = 2000
#: When a limit is broken, samples this close to a bound (relative, · max(1, |bound|)) get
#: limit points too, one per interval and quantity: the re-solve would push them over.
NEAR_LIMIT = 1e-2
#: Default rate of the dense samples on which limits must hold [Hz].
DEFAULT_RATE = 1000.0

__all__ = [
    "DEFAULT_RATE",
    "MAX_INTERVALS",
    "POINTS_PER_INTERVAL",
    "Assessment",
    "Round",
    "assess",
    "default_intervals",
    "refine",
    "verdict",
]


def default_intervals(T: float) -> int:
    """Intervals of the default starting mesh for a horizon T [s]: ⌈12.5 T⌉, 10 to 400
    (25 for T = 2 s)."""
    return int(np.clip(math.ceil(12.5 * float(T) - 1e-9), 10, 400))


@dataclass(frozen=True)
class Round:
    """One solve of the refinement (an entry of :attr:`ocp.Solution.mesh_history`).

    Attributes
    ----------
    intervals : int
        Mesh intervals N of this round.
    residual : float
        Max relative dynamics residual on the dense samples (NaN when not measured).
    cost : float
        Objective value.
    iterations : int
        Solver iterations.
    time : float
        Build and solve time of the round [s].
    limit_points : int
        Points between the nodes where the limits were imposed.
    violations : int
        (kind, joint) pairs beyond a limit on the dense samples.
    success : bool
        Whether the solver converged.
    cached : bool
        Whether the round's NLP came from the cache (no rebuild).
    """

    intervals: int
    residual: float
    cost: float
    iterations: int
    time: float
    limit_points: int
    violations: int
    success: bool
    cached: bool = False

    def as_dict(self) -> dict:
        """The round as a JSON-ready dict."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass
class Assessment:
    """What :func:`assess` measured on one solution.

    Attributes
    ----------
    residual : float
        Max relative dynamics residual (see the module docstring).
    residual_per_joint : ndarray, shape (n,)
        Max |ID − τ| per joint [N·m or N].
    interval_residual : ndarray, shape (N,)
        Max relative residual in each mesh interval.
    interval_variation : ndarray, shape (N,)
        Max over the joints of h_k · (range of q̈ in interval k) relative to the joint's
        velocity limit (its peak |q̇| when unlimited): how much velocity an interval's
        acceleration change could misplace.
    scale : ndarray, shape (n,)
        What the residual is relative to, per joint [N·m or N].
    violations : list of ocp.limit_checks.Violation
        Limits and path constraints broken on the dense samples.
    new_points : list of (float, int)
        Limit points to add: (time as a fraction of T, row), see :func:`_limit_points`.
    ratios : dict
        Peak / limit on the dense samples: "effort", "velocity" (max over the limited
        joints; NaN when no joint is limited).
    samples : Trajectory
        The dense samples at the rate.
    t_nodes : ndarray, shape (N+1,)
        The mesh node times [s].
    path_broken : ndarray of bool, shape (N,)
        The intervals with a dense sample beyond a path constraint (refine splits them).
    path_margin : float
        Min over the path constraints' rows and the dense samples of the distance to the
        nearest bound (negative when broken; inf without path constraints) [their unit].
    """

    residual: float
    residual_per_joint: np.ndarray
    interval_residual: np.ndarray
    interval_variation: np.ndarray
    scale: np.ndarray
    violations: list
    new_points: list
    ratios: dict
    samples: Trajectory = field(repr=False)
    t_nodes: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    path_broken: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0, bool))
    path_margin: float = math.inf


def _scale(tau_peak: np.ndarray, effort: np.ndarray) -> np.ndarray:
    """(n,) residual scale: effort limit, else peak |τ|, else the largest other, else 1."""
    scale = np.where(np.isfinite(effort) & (effort > 0), effort, tau_peak)
    if np.any(scale > 0):
        scale = np.where(scale > 0, scale, scale.max())
    else:
        scale = np.ones_like(scale)
    return scale


def _peak_ratio(peak: np.ndarray, limit: np.ndarray) -> float:
    ok = np.isfinite(limit) & (limit > 0)
    return float(np.max(peak[ok] / limit[ok])) if ok.any() else float("nan")


def assess(problem, trajectory: Trajectory, rate: float) -> Assessment:
    """Residual and limits of a solution's ``trajectory`` on its dense samples.

    Parameters
    ----------
    problem : ocp.Problem
        The problem solved (its model, parameters, limits and actuated joints).
    trajectory : Trajectory
        A solution's trajectory (its interpolation a
        :class:`~ocp.collocation.methods.CollocationPolynomial`).
    rate : float
        Rate of the dense samples [Hz].

    Returns
    -------
    Assessment
    """
    poly = trajectory.interpolation
    dyn = problem.dyn
    pkw = {"p": problem.p} if dyn.n_p else {}
    dense = trajectory.resample(rate)
    s = (np.arange(POINTS_PER_INTERVAL) + 0.5) / POINTS_PER_INTERVAL
    t_in = (poly.t_nodes[:-1, None] + s[None, :] * poly.h[:, None]).reshape(-1)
    inner = poly(t_in)
    t_all = np.concatenate([dense.t, t_in])
    stack = {k: np.vstack([getattr(dense, k), inner[k]]) for k in ("q", "qd", "qdd", "tau")}
    r = np.abs(dyn.inverse_dynamics(stack["q"], stack["qd"], stack["qdd"], **pkw) - stack["tau"])
    lim = problem.limits
    tau_peak = np.max(np.abs(stack["tau"]), axis=0)
    scale = _scale(tau_peak, np.where(problem.actuated, lim.effort, np.inf))
    rel = np.max(r / scale, axis=1)
    k, _ = poly.locate(t_all)
    per_interval = np.zeros(poly.N)
    np.maximum.at(per_interval, k, rel)
    hi = np.full((poly.N, problem.n), -np.inf)
    lo = np.full((poly.N, problem.n), np.inf)
    np.maximum.at(hi, k, stack["qdd"])
    np.minimum.at(lo, k, stack["qdd"])
    v_scale = np.where(np.isfinite(lim.velocity), lim.velocity, np.max(np.abs(stack["qd"]), axis=0))
    v_scale = np.where(v_scale > 0, v_scale, 1.0)
    variation = np.max(poly.h[:, None] * (hi - lo) / v_scale, axis=1)
    jerk = poly.jerk(dense.t)
    quantities = dict(q=dense.q, qd=dense.qd, qdd=dense.qdd, jerk=jerk, tau=dense.tau)
    found = violations(lim, dense.t, actuated=problem.actuated, **quantities)
    T = float(trajectory.t[-1] - trajectory.t[0])
    peaks = peak_samples(
        lim,
        dense.t,
        actuated=problem.actuated,
        near=NEAR_LIMIT if found else 0.0,
        breaks=poly.t_nodes,
        **quantities,
    )
    act_eff = np.where(problem.actuated, lim.effort, np.inf)
    ratios = {
        "effort": _peak_ratio(np.max(np.abs(dense.tau), axis=0), act_eff),
        "velocity": _peak_ratio(np.max(np.abs(dense.qd), axis=0), lim.velocity),
    }
    path = _path_checks(problem, dense, poly, bool(found))
    found += path["violations"]
    found += _rms_checks(problem, dense)
    peaks += path["peaks"]
    new = _limit_points(problem, poly, peaks, float(trajectory.t[0]), T)
    return Assessment(
        residual=float(rel.max()),
        residual_per_joint=np.max(r, axis=0),
        interval_residual=per_interval,
        interval_variation=variation,
        scale=scale,
        violations=found,
        new_points=new,
        ratios=ratios,
        samples=dense,
        t_nodes=poly.t_nodes.copy(),
        path_broken=path["broken"],
        path_margin=path["margin"],
    )


def _rms_checks(problem, dense: Trajectory) -> list:
    """The continuous ratings of an ``ocp.DriveLimits`` on the dense samples (τ_m taken
    as τ/(r·η), as the constraint does): ``motor_rms`` violations."""
    rms = problem.rms_limit
    if rms is None:
        return []
    cols = list(rms.joints)
    x = dense.tau[:, cols] * np.asarray(rms.scale)
    names = [problem.robot.joint_names[j] for j in cols]
    return rms_violations(names, dense.t, x, np.asarray(rms.rating), dwell=rms.dwell)


def _path_checks(problem, dense: Trajectory, poly, limits_broken: bool) -> dict:
    """The path constraints on the dense samples: violations (Violation records named by
    the constraint), peaks (t, kind, row) for limit points, the intervals broken and the
    smallest margin to a bound."""
    paths = problem.path_terms
    out = {"violations": [], "peaks": [], "broken": np.zeros(poly.N, bool), "margin": math.inf}
    if not paths:
        return out
    values = np.hstack(
        [tr.evaluate(dense.t, dense.q, dense.qd, dense.qdd, dense.tau) for tr in paths]
    )
    lower = np.concatenate([tr.lower for tr in paths])
    upper = np.concatenate([tr.upper for tr in paths])
    names = [name for tr in paths for name in row_names(tr)]
    found = bound_violations(names, dense.t, values, lower, upper)
    with np.errstate(invalid="ignore"):
        out["margin"] = float(np.nanmin(np.minimum(values - lower, upper - values)))
    broken = bound_peaks(dense.t, values, lower, upper, breaks=poly.t_nodes)
    if broken:
        out["broken"][poly.locate(np.array([b[0] for b in broken]))[0]] = True
    near = NEAR_LIMIT if (found or limits_broken) else 0.0
    out["peaks"] = bound_peaks(dense.t, values, lower, upper, near=near, breaks=poly.t_nodes)
    out["peaks"] += _run_samples(dense.t, values, lower, upper)
    out["violations"] = found
    return out


#: A run of samples beyond a path-constraint bound gets limit points at this many samples
#: spread over it (its worst one is imposed too): a bound that is active along an arc
#: (a clearance while the arm swings past an obstacle) is then held along the arc, not
#: chased from one worst sample to its neighbour round after round.
RUN_POINTS = 5


def _run_samples(t: np.ndarray, values: np.ndarray, lower, upper) -> list:
    """(t [s], kind, row) of :data:`RUN_POINTS` samples spread over every run of samples
    beyond a bound of a path-constraint row."""
    out = []
    for kind, bad_of in (
        ("path_lower", lambda v, b: v < b),
        ("path_upper", lambda v, b: v > b),
    ):
        bounds = lower if kind == "path_lower" else upper
        for j in np.flatnonzero(np.isfinite(bounds)):
            bad = bad_of(values[:, j], bounds[j])
            if not bad.any():
                continue
            edges = np.flatnonzero(np.diff(np.concatenate([[0], bad.view(np.int8), [0]])))
            for a, b in zip(edges[::2], edges[1::2]):
                idx = np.unique(np.linspace(a, b - 1, min(RUN_POINTS, b - a)).round().astype(int))
                out += [(float(t[i]), kind, int(j)) for i in idx]
    return out


def _row(problem, kind: str, j: int) -> int:
    """Row of (kind, joint j) in a limit point's [q; q̇; q̈; jerk; τ_actuated]."""
    n = problem.n
    if kind in ("path_lower", "path_upper"):
        return 4 * n + int(np.count_nonzero(problem.actuated)) + j
    if kind == "effort":
        return 4 * n + int(np.flatnonzero(np.flatnonzero(problem.actuated) == j)[0])
    offset = {"position_lower": 0, "position_upper": 0, "velocity": n, "acceleration": 2 * n}
    return offset.get(kind, 3 * n) + j


def _limit_points(problem, poly, peaks: list, t0: float, T: float) -> list:
    """(fraction of T, row) of each peak sample, and of the midpoints between the
    collocation points of its interval (where the polynomial bulges next)."""
    if not peaks:
        return []
    c = np.concatenate([[0.0], poly.method.points])
    mid = 0.5 * (c[:-1] + c[1:])
    out = set()
    t = np.array([p[0] for p in peaks])
    ks = poly.locate(t)[0]
    for (tp, kind, j), k in zip(peaks, ks):
        row = _row(problem, kind, j)
        out.add((round((tp - t0) / T, 12), row))
        for s in mid:
            out.add((round((poly.t_nodes[k] + s * poly.h[k] - t0) / T, 12), row))
    return sorted(out)


def refine(method: Method, found: Assessment, tolerance: float, rate: float) -> Method | None:
    """The method on a mesh whose intervals over ``tolerance`` (residual) or over
    :data:`MAX_VARIATION` (q̈ variation; only intervals longer than two sample periods
    1/rate: a jump in q̈, bang-bang, is not resolved by ever shorter intervals) are split
    (None when none is over, or when the split mesh would exceed :data:`MAX_INTERVALS`)."""
    res, var = found.interval_residual, found.interval_variation
    h = np.diff(found.t_nodes)
    long = h > 2.0 / rate
    broken = found.path_broken if found.path_broken.size == h.size else np.zeros(h.size, bool)
    over = (res > tolerance) | ((var > MAX_VARIATION) & long) | (broken & long)
    if not over.any():
        return None
    m = method.points.size
    with np.errstate(divide="ignore"):
        parts = np.maximum(np.ceil((res / tolerance) ** (1.0 / m)), np.ceil(var / MAX_VARIATION))
    pieces = np.where(over, np.clip(parts, 2, 4), 1).astype(int)
    if pieces.sum() > MAX_INTERVALS:
        return None
    return method.split(pieces)


def merge_points(points: tuple, new) -> tuple:
    """``points`` with ``new`` ones added: (fraction of T, row) pairs, fractions clipped
    to [0, 1] and rounded to 1e-12, sorted and unique."""
    both = [*points, *new]
    return tuple(sorted({(round(min(max(float(f), 0.0), 1.0), 12), int(r)) for f, r in both}))


def _limits_check(found: list) -> Check:
    if not found:
        return Check(
            "limits", True, 0.0, 0.0, "every limit and path constraint holds on the dense samples"
        )
    worst = max(found, key=lambda v: v.excess_ratio)
    parts = [
        (
            f"path constraint '{v.joint}' {v.worst:.4g} "
            f"{'below' if v.kind == 'path_lower' else 'above'} {v.limit:.4g} at t = {v.t_worst:.4g} s"
            if v.kind.startswith("path_")
            else f"{v.joint} {v.kind} {v.worst:.4g} beyond {v.limit:.4g} at t = {v.t_worst:.4g} s"
        )
        for v in sorted(found, key=lambda v: -v.excess_ratio)[:3]
    ]
    more = f" and {len(found) - 3} more" if len(found) > 3 else ""
    return Check(
        "limits",
        False,
        float(worst.excess_ratio),
        0.0,
        f"{len(found)} limit(s) broken on the dense samples: " + "; ".join(parts) + more,
    )


def _T_check(problem, T: float) -> Check:
    lo, up = problem.T_bounds
    gap = 1e-6 * max(1.0, T)
    lim = problem.limits
    if T - lo <= gap:
        missing = [
            name
            for name, v in (
                ("effort", np.where(problem.actuated, lim.effort, 0.0)),
                ("velocity", lim.velocity),
                ("acceleration", lim.acceleration),
            )
            if not np.all(np.isfinite(v))
        ]
        why = (
            f"nothing bounds how fast the motion may be: no {' or '.join(missing)} limit on "
            "some joints; give limits (Problem(limits=...)) or raise T_min"
            if missing
            else "the limits allow a faster motion than T_min; lower T_min"
        )
        return Check("T at bound", False, T, lo, f"T = {T:.6g} s sits at its lower bound: {why}")
    if up - T <= gap:
        return Check(
            "T at bound",
            False,
            T,
            up,
            f"T = {T:.6g} s sits at its upper bound: the objective wants a longer motion; "
            "raise T_max or weight time more",
        )
    return Check("T at bound", True, T, math.nan, f"T = {T:.6g} s lies inside [{lo:g}, {up:g}] s")


def verdict(
    problem,
    success: bool,
    message: str,
    assessment: Assessment | None,
    tolerance: float,
    rounds: int,
    T: float,
) -> Verdict:
    """The :class:`~ocp.verdict.Verdict` of a solve after ``rounds`` refinements."""
    checks = [Check("converged", bool(success), math.nan, math.nan, message)]
    if assessment is not None:
        r = assessment.residual
        ok = r <= tolerance
        text = (
            f"dynamics residual {r:.3g} of the effort scale (tolerance {tolerance:.3g}) "
            f"on the dense samples, after {rounds} refinement(s)"
        )
        if not ok:
            text += "; allow more refinements (max_refinements) or start on a finer mesh"
        checks.append(Check("residual", ok, r, float(tolerance), text))
        checks.append(_limits_check(assessment.violations))
        if problem.free_T:
            checks.append(_T_check(problem, T))
    return Verdict(tuple(checks))
