"""Time-optimal retiming of a trajectory along its own path: :func:`retime`.

Given a path q(s) (that of any Trajectory, see :mod:`ocp.references.paths`), find the
fastest time law s(t) with, per joint, |q̇| ≤ v, |q̈| ≤ a, |τ| ≤ effort where τ =
ID(q, q̇, q̈) is the model's full inverse dynamics (armature and friction included), and
|d³q/dt³| ≤ jerk when a jerk limit is given. With q̇ = q' ṡ, q̈ = q' s̈ + q'' ṡ²,

    τ = A(s) s̈ + B(s) ṡ² + C(s) + b_v q' ṡ + f_c tanh(q' ṡ / ε),

A = M q', B = M q'' + C(q, q') q', C = g: the coefficients are evaluated for all grid
nodes in one batched CasADi call.

Method, and why
---------------
* Without friction and jerk the problem is convex in b = ṡ² and a = s̈ (Verscheure et al.,
  IEEE TAC 2009): every bound is linear in (a, b). We solve it by TOPP-RA's reachability
  analysis (Pham & Pham, T-RO 2018; :mod:`ocp.references.reachability`): a backward pass
  of controllable sets and a greedy forward pass, one tiny two-variable projection per
  grid interval, exact by Fourier-Motzkin elimination, in numpy. It needs no solver,
  nothing to build, and every limit is an argument, so a sweep over limits re-solves at
  the cost of a few milliseconds. It is the method toppra uses (we match its durations).
  Our discretisation keeps s̈ constant on each interval, so b is exactly linear in s and
  s(t) piecewise quadratic in t, and bounds each interval's acceleration at both of its
  ends (TOPP-RA's "collocation" checks only the start), which leaves only the O(Δ²)
  variation of the path's coefficients between nodes.
* Friction depends on ṡ alone (viscous ∝ √b, Coulomb tanh), which makes the set
  non-convex. For a fixed b it is a known torque offset, so we iterate: freeze the
  friction at the previous solution's b, solve the convex problem again, until the
  friction changes by < 1e-6 of the effort limits (a fixed point, typically 3-6 passes;
  the dense check below certifies the result whatever happens).
* A jerk limit needs s̈ to be continuous: then s⃛ is the pseudo-jerk, piecewise constant
  in time, s(t) piecewise cubic, and d³q/dt³ = q''' ṡ³ + 3 q'' ṡ s̈ + q' s⃛. This is
  non-convex, so (the standard route) the convex solution above warm-starts an NLP in
  (ṡ, s̈ at the nodes, s⃛ and the duration of each interval) solved by IPOPT through
  CasADi (:mod:`ocp.references.jerk_retiming`), friction exact at the nodes. The NLP is
  built once per (number of joints, grid size) and takes the path's coefficients and the
  limits as parameters, so new limits or a new path of the same grid re-solve it without
  rebuilding. With a jerk limit the motion starts and ends with s̈ = 0.

Dense guarantee: the result is sampled at ``rate`` (default 1 kHz) exactly (the path's
own interpolation at s(t)), τ is evaluated there, and the samples are checked by
:func:`ocp.limit_checks.violations`. Where a sample exceeds a bound between nodes, the
bound is tightened at that interval's nodes by the excess (and 1e-4) and the problem
solved again (a few passes at most); the final check is the result's verdict
(``meta["verdict"]``).

Degenerate paths: where q'(s) = 0 (a path that stops mid-way, or a rest-to-rest
reference at its ends) nothing bounds ṡ from the velocity limits, and the accelerations
bound it through q''; the retimed motion stops there only if it must (a corner: q'' ≠ 0
and a reversal). A path that dwells (q constant over an interval of s) is crossed at the
largest path speed considered, ṡ = 10⁶ (:data:`~ocp.references.reachability.B_MAX`), so
the dwell takes no time.
"""

from __future__ import annotations

import weakref
from typing import Any

import casadi as cs
import numpy as np
from numpy.typing import ArrayLike

from models.description import Limits
from models.drives import joint_side_bounds
from models.dynamics import Dynamics
from models.errors import InputError, RobotOcpError
from models.validation import joint_vector, positive
from ocp.limit_checks import violations
from ocp.references.paths import GeometricPath
from ocp.references.reachability import (
    B_MAX,
    Infeasible,
    max_path_speed_squared,
    solve_reachability,
    stage_constraints,
)
from ocp.references.retiming_nlp import solve_friction, solve_jerk
from ocp.trajectory import (
    Trajectory,
    check_sample_count,
    provenance,
    uniform_times,
)
from ocp.verdict import Check, Verdict

__all__ = ["RetimeInfeasible", "TimeLaw", "retime"]

#: Grid intervals when ``grid`` is not given.
DEFAULT_GRID = 100
#: How much further than the excess a bound is tightened in a refinement pass.
REFINE_MARGIN = 1e-4


class RetimeInfeasible(RobotOcpError, ValueError):
    """No time law on this path meets the limits (e.g. gravity alone needs more than the
    effort limit somewhere); ``s`` is where it fails [path parameter, s of the input]."""

    def __init__(self, message: str, s: float):
        super().__init__(message)
        self.s = s


# ---------------------------------------------------------------------------- coefficients
_COEFFS: dict[int, tuple[Any, cs.Function]] = {}
_MAPS: dict[tuple[int, int], cs.Function] = {}


def _coefficient_function(dyn: Dynamics) -> cs.Function:
    """(q, q', q''[, p]) → [A; B; C] (3n,): τ = A s̈ + B ṡ² + C + friction(q' ṡ), built
    once per model from its inverse dynamics and friction."""
    hit = _COEFFS.get(id(dyn))
    if hit is not None and hit[0]() is dyn:
        return hit[1]
    n = dyn.n_dof
    q, dq, ddq = (cs.SX.sym(k, n) for k in ("q", "dq", "ddq"))
    p = cs.SX.sym("p", dyn.n_p)
    pk = {"p": p} if dyn.n_p else {}
    zero = cs.SX.zeros(n)
    C = dyn.call("inverse_dynamics", q, zero, zero, **pk)
    A = dyn.call("inverse_dynamics", q, zero, dq, **pk) - C
    B = dyn.call("inverse_dynamics", q, dq, ddq, **pk) - C - dyn.call("friction", dq, **pk)
    ins = [q, dq, ddq] + ([p] if dyn.n_p else [])
    f = cs.Function("retime_coefficients", ins, [cs.vertcat(A, B, C)])
    if len(_COEFFS) > 16:
        _COEFFS.clear()
    _COEFFS[id(dyn)] = (weakref.ref(dyn), f)
    return f


def path_coefficients(
    dyn: Dynamics, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, p: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C), each (M, n) [N·m or N per (s-unit)²], of τ = A s̈ + B ṡ² + C + friction
    at M path points, in one batched (``map``) call."""
    f = _coefficient_function(dyn)
    M, n = q.shape
    key = (id(f), M)
    fm = _MAPS.get(key)
    if fm is None:
        if len(_MAPS) > 32:
            _MAPS.clear()
        fm = _MAPS[key] = f.map(M)
    args = [q.T, dq.T, ddq.T] + ([np.tile(p[:, None], (1, M))] if dyn.n_p else [])
    out = np.asarray(fm(*args)).T  # (M, 3n)
    return out[:, :n], out[:, n : 2 * n], out[:, 2 * n :]


# ---------------------------------------------------------------------------- the time law
class TimeLaw:
    """s(t) on the grid: node times ``T`` (N+1,) [s from the start], path parameters ``s``
    (N+1,), path speeds ``sd`` (N+1,) [s-units/s], and per interval the path acceleration
    at its start ``sdd`` (N,) and the constant path jerk ``sddd`` (N,) (zero without a
    jerk limit: then s̈ is constant on each interval)."""

    def __init__(self, s, sd, sdd, sddd, dt):
        self.s = np.asarray(s, dtype=float)
        self.sd = np.asarray(sd, dtype=float)
        self.sdd = np.asarray(sdd, dtype=float)
        self.sddd = np.asarray(sddd, dtype=float)
        self.dt = np.asarray(dt, dtype=float)
        self.T = np.concatenate([[0.0], np.cumsum(self.dt)])

    @property
    def duration(self) -> float:
        return float(self.T[-1])

    @classmethod
    def from_b_a(cls, s: np.ndarray, b: np.ndarray, a: np.ndarray) -> TimeLaw:
        """The law of constant s̈ = a_i on each interval, b = ṡ² at the nodes."""
        sd = np.sqrt(np.maximum(b, 0.0))
        den = sd[:-1] + sd[1:]
        if np.any(den <= 0):
            i = int(np.flatnonzero(den <= 0)[0])
            raise RetimeInfeasible(
                f"retime: the path speed is zero at both ends of grid interval {i} "
                f"(s in [{s[i]:.6g}, {s[i + 1]:.6g}]): the limits do not let the motion pass",
                float(s[i]),
            )
        dt = 2.0 * np.diff(s) / den
        return cls(s, sd, a, np.zeros_like(a), dt)

    def slowed(self, k: float) -> TimeLaw:
        """The same law slower by ``k`` (t → k t): ṡ/k, s̈/k², s⃛/k³."""
        return TimeLaw(self.s, self.sd / k, self.sdd / k**2, self.sddd / k**3, self.dt * k)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """(s, ṡ, s̈, s⃛) at times ``t`` (M,) [s from the start], each (M,)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.T, t, side="right") - 1, 0, self.dt.size - 1)
        u = t - self.T[k]
        sd0, a0, j = self.sd[k], self.sdd[k], self.sddd[k]
        s = self.s[k] + u * (sd0 + u * (0.5 * a0 + u * j / 6.0))
        sd = sd0 + u * (a0 + 0.5 * j * u)
        sdd = a0 + j * u
        s = np.clip(s, self.s[0], self.s[-1])
        return s, np.maximum(sd, 0.0), sdd, j

    def as_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("s", "sd", "sdd", "sddd", "dt", "T")}


class Retimed:
    """The interpolation of a retimed trajectory: exact values at any times (the path's
    own interpolation at s(t)), τ by the model's inverse dynamics."""

    def __init__(self, path: GeometricPath, law: TimeLaw, dyn: Dynamics, p, t0: float):
        self.path, self.law, self.dyn, self.p, self.t0 = path, law, dyn, p, t0

    def __call__(self, t: ArrayLike) -> dict[str, np.ndarray]:
        t = np.asarray(t, dtype=float).reshape(-1)
        s, sd, sdd, sddd = self.law.evaluate(t - self.t0)
        q, dq, ddq, dddq = self.path(s)
        sd_, sdd_, j_ = sd[:, None], sdd[:, None], sddd[:, None]
        qd = dq * sd_
        qdd = dq * sdd_ + ddq * sd_**2
        jerk = dddq * sd_**3 + 3.0 * ddq * sd_ * sdd_ + dq * j_
        tau = self.dyn.inverse_dynamics(q, qd, qdd, p=self.p)
        return {"q": q, "qd": qd, "qdd": qdd, "tau": tau, "jerk": jerk, "s": s, "sd": sd}


# ---------------------------------------------------------------------------- the problem
class _Nodes:
    """Everything the solvers need at the grid nodes (arrays (N+1, n) unless noted)."""

    def __init__(self, dyn, path, s, p, limits, jerk):
        q, dq, ddq, dddq = path(s)
        A, B, C = path_coefficients(dyn, q, dq, ddq, p)
        self.s, self.delta = s, np.diff(s)
        self.q, self.dq, self.ddq, self.dddq = q, dq, ddq, dddq
        #: d³q/ds³ on the side of each node's next interval and of its previous one
        self.dddq_right, self.dddq_left = path.third_sides(s)
        self.A, self.B, self.C = A, B, C
        joints = dyn.robot.joints
        self.viscous = np.array([j.viscous for j in joints], dtype=float)
        self.coulomb = np.array([j.coulomb for j in joints], dtype=float)
        self.eps = float(dyn.coulomb_smoothing)
        self.friction = bool(np.any(self.viscous) or np.any(self.coulomb))
        act = dyn.robot.actuated
        self.base = {
            "velocity": np.asarray(limits.velocity, dtype=float),
            "acceleration": np.asarray(limits.acceleration, dtype=float),
            "effort": np.where(act, limits.effort, np.inf),
            "jerk": np.asarray(jerk, dtype=float),
        }
        self.scale = {k: np.ones_like(q) for k in self.base}
        self.jerk_scale = 1.0  # T⁴/S² of the jerk NLP's regularisation (set once solved)
        self._dyn, self._path, self._p = dyn, path, p
        self.mid: dict | None = None  # the path at the intervals' middles in time (jerk NLP)

    def set_midpoints(self, law: TimeLaw) -> None:
        """The path's coefficients where ``law`` is at the middle (in time) of each
        interval, for the jerk NLP's midpoint bounds."""
        sm = law.evaluate(law.T[:-1] + 0.5 * law.dt)[0]
        sm = np.clip(sm, self.s[:-1], self.s[1:])
        q, dq, ddq, dddq = self._path(sm)
        A, B, C = path_coefficients(self._dyn, q, dq, ddq, self._p)
        self.mid = {"dq": dq, "ddq": ddq, "dddq": dddq, "A": A, "B": B, "C": C}

    def limit(self, kind: str) -> np.ndarray:
        """(N+1, n) bounds of ``kind`` at the nodes, tightened by the refinement passes."""
        return self.base[kind] * self.scale[kind]

    def friction_at(self, sd: np.ndarray) -> np.ndarray:
        """(N+1, n) friction torque at path speeds ``sd`` (N+1,)."""
        v = self.dq * sd[:, None]
        return self.viscous * v + self.coulomb * np.tanh(v / self.eps)

    def bmax(self) -> np.ndarray:
        vel = self.limit("velocity")
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.abs(self.dq) > 0, (vel / np.abs(self.dq)) ** 2, np.inf)
        return np.minimum(np.min(r, axis=1), B_MAX)


def _convex(nodes: _Nodes, sd0: float, sdT: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the convex problem (no friction, no jerk) by reachability."""
    acc, eff, bmax = nodes.limit("acceleration"), nodes.limit("effort"), nodes.bmax()
    zero = np.zeros_like(nodes.C)
    sc = stage_constraints(
        nodes.delta,
        [nodes.dq, nodes.A],
        [nodes.ddq, nodes.B],
        [zero, nodes.C],
        [acc, eff],
        bmax,
    )
    try:
        return solve_reachability(sc, sd0**2, sdT**2)[:2]
    except Infeasible as e:
        i = e.stage
        raise RetimeInfeasible(
            f"retime: no time law meets the limits near s = {nodes.s[i]:.6g} (grid "
            f"interval {i}): {e}; e.g. gravity alone needs more than the effort limit, "
            "or the boundary path velocities are too high",
            float(nodes.s[i]),
        ) from None


def _solve(nodes: _Nodes, s, sd0: float, sdT: float, jerk_limited: bool, warm):
    """(law, warm start for the next pass, NLP stats) with the nodes' current bounds."""
    b, a = _convex(nodes, sd0, sdT)
    if jerk_limited:
        if warm is None:  # the regularisation's scale T⁴/S² from the jerk-free law
            free = TimeLaw.from_b_a(s, b, a)
            T = free.duration
            nodes.jerk_scale = T**4 / max(float(s[-1] - s[0]), 1e-300) ** 2
        top = float(np.abs(nodes.dq).max(initial=0.0))
        rest = [
            sd == 0.0 and bool(np.all(np.abs(nodes.dq[k]) <= 1e-9 * top))
            for k, sd in ((0, sd0), (-1, sdT))
        ]
        warm = solve_jerk(nodes, b, a, sd0, sdT, warm=warm, free=tuple(rest))
        sd, sdd = warm[0], warm[1]
        law = _integrated(s, float(sd[0]), float(sdd[0]), warm[2], warm[3])
        nodes.set_midpoints(law)  # bounded in the next pass, if there is one
        return law, warm, warm[-1]
    if nodes.friction:
        sd, a, stats = solve_friction(nodes, b, a, sd0, sdT)
        b = sd**2
        return TimeLaw.from_b_a(s, b, np.diff(b) / (2.0 * nodes.delta)), None, stats
    return TimeLaw.from_b_a(s, b, a), None, {}


def _integrated(s: np.ndarray, sd0: float, sdd0: float, jk: np.ndarray, dt: np.ndarray) -> TimeLaw:
    """The jerk-limited law: the node states integrated forward from (s_0, ṡ_0, s̈_0)
    with the pieces' s⃛ and Δt, so that s, ṡ and s̈ are exactly continuous (the nodes'
    s then differ from the grid by the solver's tolerance)."""
    N = dt.size
    S, SD, SDD = np.empty(N + 1), np.empty(N + 1), np.empty(N + 1)
    S[0], SD[0], SDD[0] = s[0], sd0, sdd0
    for i in range(N):
        h, j = dt[i], jk[i]
        S[i + 1] = S[i] + h * (SD[i] + h * (SDD[i] / 2 + h * j / 6))
        SD[i + 1] = SD[i] + h * (SDD[i] + h * j / 2)
        SDD[i + 1] = SDD[i] + h * j
    return TimeLaw(S, np.maximum(SD, 0.0), SDD[:-1], jk, dt)


# ---------------------------------------------------------------------------- checks
def _ratios(traj_vals: dict, nodes: _Nodes, kinds: tuple[str, ...]) -> dict[str, np.ndarray]:
    """|x| / bound per sample and joint for each kind (0 where unbounded)."""
    key = {"velocity": "qd", "acceleration": "qdd", "effort": "tau", "jerk": "jerk"}
    out = {}
    for kind in kinds:
        lim = nodes.base[kind]
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.isfinite(lim), np.abs(traj_vals[key[kind]]) / lim, 0.0)
        out[kind] = r
    return out


def _node_values(nodes: _Nodes, law: TimeLaw) -> dict[str, np.ndarray]:
    """q̇, q̈, τ and d³q/dt³ at the nodes (N+1, n) under ``law`` (the nodes' s̈ and s⃛ are
    those of the interval that starts there; the last node's, of the last interval)."""
    sd = law.sd
    sdd = np.append(law.sdd, law.sdd[-1] + law.sddd[-1] * law.dt[-1])
    j = np.append(law.sddd, law.sddd[-1])
    dq, ddq = nodes.dq, nodes.ddq
    return {
        "qd": dq * sd[:, None],
        "qdd": dq * sdd[:, None] + ddq * sd[:, None] ** 2,
        "tau": nodes.A * sdd[:, None]
        + nodes.B * sd[:, None] ** 2
        + nodes.C
        + nodes.friction_at(sd),
        "jerk": np.vstack([nodes.dddq_right[:-1], nodes.dddq_left[-1:]]) * sd[:, None] ** 3
        + 3 * ddq * (sd * sdd)[:, None]
        + dq * j[:, None],
    }


def _tighten(nodes: _Nodes, law: TimeLaw, t: np.ndarray, ratios: dict) -> None:
    """Tighten the bounds at both nodes of every interval where a sample at times ``t``
    [s from the start] exceeds one, by the excess (and :data:`REFINE_MARGIN`): the node's
    bound becomes at most its current value there (at least half its bound) over the
    excess, so that the nodes' values, and with them the peak between, come down."""
    k = np.clip(np.searchsorted(law.T, t, side="right") - 1, 0, law.dt.size - 1)
    at = _node_values(nodes, law)
    key = {"velocity": "qd", "acceleration": "qdd", "effort": "tau", "jerk": "jerk"}
    for kind, r in ratios.items():
        over = r > 1.0 + 1e-9
        if not over.any():
            continue
        i, j = np.nonzero(over)
        f = (1.0 - REFINE_MARGIN) / r[i, j]
        base = nodes.base[kind]
        for side in (0, 1):
            rows = k[i] + side
            bound = base[j] * nodes.scale[kind][rows, j]
            value = np.abs(at[key[kind]][rows, j])
            new = np.minimum(bound, np.maximum(value, 0.5 * bound)) * f
            np.minimum.at(nodes.scale[kind], (rows, j), new / base[j])


def _binding(nodes: _Nodes, law: TimeLaw, names, kinds) -> dict:
    """The constraint closest to its bound at every node: kind, joint and ratio."""
    vals = _node_values(nodes, law)
    dq = nodes.dq
    r = _ratios(vals, nodes, kinds)
    stack = np.stack([r[k] for k in kinds])  # (K, N+1, n)
    flat = stack.transpose(1, 0, 2).reshape(stack.shape[1], -1)
    best = np.argmax(flat, axis=1)
    n = dq.shape[1]
    return {
        "s": nodes.s.tolist(),
        "kind": [kinds[i // n] for i in best],
        "joint": [names[i % n] for i in best],
        "ratio": flat[np.arange(flat.shape[0]), best].tolist(),
    }


def _limit_curves(nodes: _Nodes) -> dict:
    """The largest path speed ṡ at every node that the velocity limits allow, and that
    the acceleration and rigid-body torque limits allow (friction and jerk aside)."""
    dyn_b = max_path_speed_squared(
        [nodes.dq, nodes.A],
        [nodes.ddq, nodes.B],
        [np.zeros_like(nodes.C), nodes.C],
        [nodes.base["acceleration"], nodes.base["effort"]],
    )
    vel = nodes.base["velocity"]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(np.abs(nodes.dq) > 0, vel / np.abs(nodes.dq), np.inf)
    cap = float(np.sqrt(B_MAX))
    return {
        "s": nodes.s.tolist(),
        "velocity": np.minimum(np.min(r, axis=1), cap).tolist(),
        "dynamics": np.minimum(np.sqrt(dyn_b), cap).tolist(),
    }


# ---------------------------------------------------------------------------- entry point
def _with_breaks(s: np.ndarray, breaks: np.ndarray) -> np.ndarray:
    """The grid ``s`` with the path's ``breaks`` (where d³q/ds³ jumps) as nodes, so that
    the jerk's coefficients are smooth inside every interval; a node of ``s`` closer to a
    break than a quarter of its spacing gives way to the break."""
    if breaks.size == 0:
        return s
    i = np.clip(np.searchsorted(s, breaks), 1, s.size - 1)
    h = s[i] - s[i - 1]
    near = np.zeros(s.size, dtype=bool)
    for side in (i - 1, i):
        close = np.abs(s[side] - breaks) < 0.25 * h
        near[side[close]] = True
    near[[0, -1]] = False
    return np.union1d(s[~near], breaks)


def _check_inputs(dyn, traj, limits, jerk, rate, grid, sd0, sdT):
    if not isinstance(dyn, Dynamics):
        raise InputError.not_dynamics("retime: dyn", dyn, rule="a models.Dynamics")
    path = GeometricPath(traj, field="retime: traj")
    n = dyn.n_dof
    if traj.n_dof != n:
        raise InputError(
            f"retime: traj has {traj.n_dof} joints, model '{dyn.name}' has {n}",
            field="retime: traj",
            value=traj.n_dof,
            rule=f"{n} joints, as the model",
        )
    if limits is None:
        limits = dyn.robot.limits
    if not isinstance(limits, Limits):
        raise InputError.wrong_type(
            "retime: limits", limits, "a models.Limits", rule="a models.Limits"
        )
    if limits.n_dof != n:
        raise InputError(
            f"retime: limits has {limits.n_dof} joints, model '{dyn.name}' has {n}",
            field="retime: limits",
            value=limits.n_dof,
            rule=f"{n} joints, as the model",
        )
    bounded = [
        np.isfinite(limits.velocity).any(),
        np.isfinite(limits.acceleration).any(),
        np.isfinite(limits.effort).any(),
    ]
    if not any(bounded):  # the path could be run in no time: no timing is the fastest
        raise InputError(
            "retime: limits bound no velocity, acceleration or effort (all infinite), so no "
            "timing is the fastest; give some, e.g. limits=robot.limits.replace("
            "velocity=2.0, acceleration=5.0)",
            field="retime: limits",
            value="all infinite",
            rule="a finite velocity, acceleration or effort bound on some joint",
        )
    if jerk is not None:
        jv = joint_vector("retime: jerk", jerk, n, names=dyn.robot.joint_names, allow_inf=True)
        bad = ~(jv > 0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"retime: jerk must be > 0 [rad/s³ or m/s³], got {jv[i]:g} at joint "
                f"'{dyn.robot.joint_names[i]}'",
                field=f"retime: jerk at joint '{dyn.robot.joint_names[i]}'",
                value=float(jv[i]),
                rule="> 0",
            )
        limits = limits.replace(jerk=jv)
    rate = positive("retime: rate", rate)
    if grid is None:
        grid = DEFAULT_GRID
    if isinstance(grid, (bool, np.bool_)) or not isinstance(grid, (int, np.integer)):
        s = np.asarray(grid, dtype=float) if not isinstance(grid, (bool, str)) else None
        if s is None or s.ndim != 1 or s.size < 2 or not np.all(np.isfinite(s)):
            raise InputError.broken(
                "retime: grid",
                grid,
                "must be a number of intervals (>= 2) or (N+1,) path parameters",
            )
        if not (
            np.all(np.diff(s) > 0)
            and abs(s[0]) <= 1e-12
            and abs(s[-1] - path.length) <= 1e-9 * max(1.0, path.length)
        ):
            raise InputError.broken(
                "retime: grid",
                "(array)",
                f"must increase strictly from 0 to the path length {path.length:g} (the input's duration)",
                got=f"[{s[0]:g} .. {s[-1]:g}]",
            )
        s = s.copy()
        s[0], s[-1] = 0.0, path.length
    else:
        if grid < 2:
            raise InputError.broken("retime: grid", grid, "must be >= 2 intervals", got=grid)
        s = np.linspace(0.0, path.length, int(grid) + 1)
    sd0 = positive("retime: sd0", sd0, allow_zero=True)
    sdT = positive("retime: sdT", sdT, allow_zero=True)
    return path, limits, rate, s, sd0, sdT


def retime(
    dyn: Dynamics,
    traj: Trajectory,
    *,
    limits: Limits | None = None,
    jerk: ArrayLike | None = None,
    rate: float = 1000.0,
    grid: int | ArrayLike | None = None,
    sd0: float = 0.0,
    sdT: float = 0.0,
    p: ArrayLike | dict | None = None,
    max_refinements: int = 8,
    discrete: bool = False,
    drives: bool = True,
) -> Trajectory:
    """The fastest timing of ``traj``'s path that meets the limits.

    Parameters
    ----------
    dyn : the model, a :class:`models.Dynamics` with n joints (τ = its inverse dynamics,
        armature and friction included).
    traj : the path, a :class:`Trajectory` with at least 2 samples: a ruckig reference, a
        collocation solution, a chain through waypoints, or samples of q and q̇ with
        Hermite interpolation. Its timing is discarded; its geometry q(s) is kept (s is
        its time from the start, see :mod:`ocp.references.paths`).
    limits : a :class:`models.Limits`; velocity [rad/s], acceleration [rad/s²] and effort
        [N·m] (actuated joints) bound the result, per joint, and its jerk [rad/s³] if
        finite (the robot's limits by default: no acceleration or jerk bounds in a URDF).
        Position limits are the path's business, not checked.
    jerk : (n,) or scalar jerk bound [rad/s³ or m/s³] (> 0), overriding ``limits.jerk``.
    rate : sampling rate [Hz] of the result (> 0); the limits are checked on these samples.
    grid : number of grid intervals in s (>= 2, default 100), or the (N+1,) grid itself,
        increasing from 0 to ``traj.duration``.
    sd0, sdT : path speeds ṡ >= 0 at the start and the end (default 0: from rest to rest;
        ṡ = 1 is the input's own speed).
    p : model parameters (``dyn.parameter_names``), as for :func:`ocp.feedforward`.
    max_refinements : passes that tighten the bounds where a dense sample exceeds one.
    discrete : round the duration up to a whole number of periods 1/rate (the law slowed
        uniformly by less than one period), so that every sample is on the uniform grid.
    drives : when the robot has drives (:class:`models.Drive`), also hold each motor's
        peak torque and maximum speed, as the joint-side bounds |τ| <= r·η·τ_peak and
        |q̇| <= ω_max/r folded into ``limits`` (:func:`models.drives.joint_side_bounds`).
        The torque-speed envelope and the RMS rating depend on the whole timing and are
        not retime's constraints: :meth:`ocp.TorqueTable.fit_to_limits` stretches the
        retimed timing until they hold.

    Returns
    -------
    Trajectory
        t (M,) [s] at ``rate`` from ``traj.t[0]``, q, qd, qdd, tau (M, n), extra ``jerk``
        (M, n), ``s`` and ``sd`` (M,); exact at any time (its interpolation evaluates the
        path at s(t)). ``meta``: ``source`` "retime", ``duration`` [s], ``grid`` (the
        nodes' s and times), ``binding`` (the constraint closest to its bound at every
        node: kind, joint, ratio), ``limit_curves`` (the largest ṡ at every node that
        the velocity limits allow, and the acceleration and torque limits), ``limits``
        (those met; they travel to
        :func:`ocp.feedforward`), ``verdict`` (the dense check of the samples),
        ``refinements``, ``method``, ``nlp`` (IPOPT status and iterations, when used) and
        ``solve_time`` [s].

    Raises
    ------
    models.errors.InputError
        (a ValueError) for a bad model, trajectory (one sample, an interpolation with
        corners), limits, jerk, rate or grid, naming the field.
    RetimeInfeasible
        (a ValueError) when no time law meets the limits (e.g. gravity alone exceeds an
        effort limit), with the path parameter where it fails.

    Examples
    --------
    >>> ref = ocp.reference(q0, qT, v_max=1.0, a_max=2.0, j_max=10.0, robot=robot)
    >>> fast = ocp.retime(dyn, ref, limits=robot.limits.replace(acceleration=5.0))
    >>> fast.meta["duration"], fast.meta["verdict"]["ok"]
    """
    import time

    t_start = time.perf_counter()
    path, limits, rate, s, sd0, sdT = _check_inputs(dyn, traj, limits, jerk, rate, grid, sd0, sdT)
    if not isinstance(drives, (bool, np.bool_)):
        raise InputError.wrong_type("retime: drives", drives, "True or False")
    if drives and dyn.robot.has_drives:  # the motors' peak torque and speed, joint side
        eff, vel = joint_side_bounds(dyn.robot.drives)
        limits = limits.replace(
            effort=np.minimum(limits.effort, eff), velocity=np.minimum(limits.velocity, vel)
        )
    max_refinements = int(positive("retime: max_refinements", max_refinements, allow_zero=True))
    pv = dyn.parameters_of("retime", p)
    jerk_limited = bool(np.any(np.isfinite(limits.jerk)))
    nodes = _Nodes(dyn, path, s, pv, limits, limits.jerk)
    if jerk_limited and (grid is None or isinstance(grid, (int, np.integer))):
        # nodes equally spaced in the time of the jerk-free solution: fine where the
        # motion is slow (the start from rest with s̈ = 0 costs ~ √Δ_0)
        b, a = _convex(nodes, sd0, sdT)
        free = TimeLaw.from_b_a(s, b, a)
        graded = free.evaluate(np.linspace(0.0, free.duration, s.size))[0]
        graded[0], graded[-1] = 0.0, path.length
        graded = _with_breaks(graded, path.breaks())
        if np.all(np.diff(graded) > 1e-9 * path.length):
            s = graded
            nodes = _Nodes(dyn, path, s, pv, limits, limits.jerk)
    kinds = ("velocity", "acceleration", "effort") + (("jerk",) if jerk_limited else ())
    t0 = float(traj.t[0])
    names = list(traj.joint_names)
    warm = None
    refinements = 0
    nlp_stats: dict = {}
    last = None
    while True:
        try:
            law, warm, nlp_stats = _solve(nodes, s, sd0, sdT, jerk_limited, warm)
        except RetimeInfeasible:
            if last is None:
                raise
            # the tightened bounds leave no timing: keep the last one, its verdict says
            law, vals, times, interp, ratios, worst, nlp_stats = last
            break
        if discrete:  # a whole number of sample periods: slower by k - 1 < 1/(rate T)
            steps = np.ceil(law.duration * rate - 1e-9)
            law = law.slowed(steps / (rate * law.duration))
        check_sample_count("retime: rate", rate, law.duration)
        times = uniform_times(law.duration, rate, start=t0)
        interp = Retimed(path, law, dyn, pv, t0)
        vals = interp(np.minimum(times, t0 + law.duration))
        ratios = _ratios(vals, nodes, kinds)
        worst = max(float(r.max(initial=0.0)) for r in ratios.values())
        if worst <= 1.0 + 1e-9 or refinements >= max_refinements:
            break
        last = (law, vals, times, interp, ratios, worst, nlp_stats)
        refinements += 1
        _tighten(nodes, law, times - t0, ratios)

    found = violations(
        limits,
        times,
        qd=vals["qd"],
        qdd=vals["qdd"],
        jerk=vals["jerk"] if jerk_limited else None,
        tau=vals["tau"],
        actuated=dyn.robot.actuated,
    )
    checked = ", ".join(kinds)
    if found:
        v = max(found, key=lambda v: v.excess_ratio)
        msg = (
            f"{len(found)} limit(s) exceeded on the {rate:g} Hz samples after {refinements} "
            f"refinement passes; worst {v.kind} of joint '{v.joint}' by {100 * v.excess_ratio:.3g} % "
            f"at t = {v.t_worst:.4g} s (a finer grid helps)"
        )
    else:
        msg = f"every limit held on the {rate:g} Hz samples ({checked}); peak ratio {worst:.6f}"
    checks = [Check("limits", not found, worst, 1.0, msg)]
    if nlp_stats:
        checks.append(
            Check(
                "converged",
                nlp_stats["success"],
                message=f"IPOPT: {nlp_stats['status']} after {nlp_stats['iterations']} "
                "iterations"
                + ("" if nlp_stats["success"] else " (the timing may be slower than optimal)"),
            )
        )
    slower = _slower_than_the_input(dyn, traj, pv, limits, rate, law.duration, jerk_limited)
    if slower is not None:
        checks.append(slower)
    verdict = Verdict(tuple(checks))
    meta = provenance(
        "retime",
        dyn.robot,
        path_source=traj.meta.get("source", ""),
        duration=law.duration,
        rate=rate,
        method="reachability"
        + (" + ipopt (jerk)" if jerk_limited else " + ipopt (friction)" if nodes.friction else ""),
        grid={"N": int(s.size - 1), "s": s.tolist(), "t": (t0 + law.T).tolist()},
        binding=_binding(nodes, law, names, kinds),
        limit_curves=_limit_curves(nodes),
        limits=limits.as_dict(),
        boundary_path_speeds=[sd0, sdT],
        verdict=verdict.as_dict(),
        violations=[v.as_dict() for v in found],
        refinements=refinements,
        solve_time=time.perf_counter() - t_start,
        **({"nlp": nlp_stats} if nlp_stats else {}),
    )
    extra = {"jerk": vals["jerk"], "s": vals["s"], "sd": vals["sd"]}
    return Trajectory(
        times,
        vals["q"],
        vals["qd"],
        vals["qdd"],
        vals["tau"],
        joint_names=names,
        joint_units=traj.joint_units,
        interpolation=interp,
        extra=extra,
        meta=meta,
    )


def _slower_than_the_input(dyn, traj, pv, limits, rate, duration, jerk_limited):
    """A failing "faster" check when the retimed path is slower than the input's own timing
    although that timing holds the same limits on its samples (the optimiser stopped short:
    use the input, or a finer or coarser grid); None when the result is not slower or the
    input's timing breaks a limit."""
    if not duration > traj.duration * (1.0 + 1e-6) or traj.q is None or traj.qd is None:
        return None
    ref = traj.resample(rate) if traj.duration > 0 else traj
    if ref.qdd is None:
        return None
    tau = (
        dyn.inverse_dynamics(ref.q, ref.qd, ref.qdd, p=pv)
        if pv is not None
        else (dyn.inverse_dynamics(ref.q, ref.qd, ref.qdd))
    )
    jerk = None
    if jerk_limited:
        jerk = ref.extra.get("jerk")
        if jerk is None and ref.n_samples >= 3:
            jerk = np.gradient(ref.qdd, ref.t, axis=0)
    broken = violations(
        limits, ref.t, qd=ref.qd, qdd=ref.qdd, jerk=jerk, tau=tau, actuated=dyn.robot.actuated
    )
    if broken:
        return None
    return Check(
        "faster",
        False,
        duration,
        traj.duration,
        f"the retimed path takes {duration:.4g} s, but its own timing ({traj.duration:.4g} s) "
        "already holds these limits: the optimiser stopped short (try another grid, or keep "
        "the input)",
    )
