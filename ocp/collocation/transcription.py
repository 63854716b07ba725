"""Direct collocation: a :class:`~ocp.Problem` and a method become one parametric NLP.

One skeleton serves every method (it only asks the method for its points, tableau A and
weights b, see :mod:`ocp.collocation.methods`) and both formulations:

* mesh node k = 0..N: x_k = (q, q̇, q̈, τ [, T]) (τ: actuated joints only; T when free);
* interval k = 0..N−1: u_k = (q, q̇, q̈, τ) at its interior collocation points
  (0 < s < 1: the Hermite-Simpson midpoint, the first degree−1 Radau points), plus, for
  fatrop's stage-wise form, copies (q̈, τ) of the interval's end values;
* collocation (linear rows): q̇_j = q̇_k + h Σ_i A_ji q̈_i and q_j = q_k + h Σ_i A_ji q̇_i
  at the interior points, and the same expressions give x_{k+1}'s q, q̇ (gap closing);
* dynamics at every collocation point (mesh nodes included; Radau does not collocate t=0):
  ``inverse``: ID(q, q̇, q̈) − S τ = 0; ``forward``: q̈ − FD(q, q̇, S τ) = 0, S the
  scatter of the actuated torques (passive joints have τ = 0);
* limits are bounds on q, q̇, q̈, τ at every collocation point, and, at the *limit
  points* that mesh refinement adds (:mod:`ocp.collocation.refinement`), rows on the
  method's polynomials between the points (linear in the variables; shrunk by
  :data:`LIMIT_MARGIN` so that solver tolerances leave the samples inside the limits);
* the running cost uses the method's quadrature, node weights h_{k−1} b_end + h_k b_0
  where two intervals meet (h_k = T·mesh_k).

Only what shapes the NLP is structure (the mesh and the limit points included). The
horizon (when fixed), model parameters and
objective weights are NLP parameters; boundary states, horizon bounds, limits, waypoint and
tool targets are variable or constraint bounds: they change between solves without a
rebuild.

The NLP is an MX graph of one call per interval to a small SX Function (its collocation,
dynamics and cost) with derivative options that make CasADi use that Function's own SX
Jacobian and Lagrangian Hessian, generated once for all intervals: building takes
milliseconds and evaluation runs at SX speed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as cs
import numpy as np

from models.errors import InputError
from ocp.collocation.constraints import ToolBox, Waypoint
from ocp.collocation.custom_terms import PATH_MARGIN
from ocp.collocation.methods import Method, integrate
from ocp.collocation.problem import (
    ABS_POWER_EPS,
    ELECTRICAL_EPS,
    PER_JOINT_TERMS,
    FrameRows,
    Problem,
)
from ocp.collocation.targets import normal_basis

FORMULATIONS = ("inverse", "forward")
#: Relative inward margin of the limits at the limit points (see Transcription.bounds).
LIMIT_MARGIN = 1e-4
SOLVERS = ("ipopt", "fatrop")


def _derivative_options(f: cs.Function) -> dict:
    """Options making MX AD use ``f``'s own SX Jacobian for forward directions and its
    adjoint's SX Jacobian (the Lagrangian Hessian) for second order. CasADi switches to
    the full Jacobian when jac_penalty·nnz_in < #forward directions; the adjoint keeps
    reverse mode while jac_penalty·nnz_out >= 1."""
    jp = 1.5 / max(1, min(f.nnz_in(), f.nnz_out()))
    return {
        "jac_penalty": jp,
        "ad_weight": 0.5,
        "reverse_options": {"jac_penalty": 0},
        "jacobian_options": {"jac_penalty": 0},
    }


def _function(name: str, ins: list, outs: list, in_names: list, out_names: list) -> cs.Function:
    """An SX Function with the derivative options of :func:`_derivative_options`."""
    f = cs.Function(name, ins, outs, in_names, out_names)
    return cs.Function(name, ins, outs, in_names, out_names, _derivative_options(f))


@dataclass
class _Rows:
    """A block of constraint rows and how its bounds are set."""

    start: int
    size: int
    kind: str  # "zero" | "waypoint" | "frame" | "frame_cone" | "box" | "limit"
    index: int = -1  # constraint index (waypoint / frame / box); -2 - g: whole-path boxes
    # of the g-th boxed frame


@dataclass
class Layout:
    """Where every quantity sits in the NLP variable vector (index arrays).

    Attributes
    ----------
    n, na, N : int
        Joints, actuated joints, mesh intervals.
    interior : list of int
        Indices j of the method's interior points (0 < c_j < 1); ni = len(interior).
    staged : bool
        fatrop's stage-wise form (u_k also holds the interval's end q̈, τ).
    nx, ng : int
        Number of NLP variables and constraints.
    node : dict
        Indices at the mesh nodes: q, qd, a (N+1, n); tau (N+1, na); T (N+1,) or None.
    inner : dict
        Indices at the interior points: q, qd, a (N, ni, n); tau (N, ni, na).
    end : dict
        Staged only: a (N, n), tau (N, na) of the interval ends.
    rows : list of _Rows
        Constraint row blocks in order; ``equality`` is one bool per row.
    """

    n: int
    na: int
    N: int
    interior: list  # indices j of the interior points (0 < c_j < 1)
    staged: bool
    nx: int = 0
    node: dict = field(default_factory=dict)  # q, qd, a: (N+1, n); tau: (N+1, na); T: (N+1,)
    inner: dict = field(default_factory=dict)  # q, qd, a: (N, ni, n); tau: (N, ni, na)
    end: dict = field(default_factory=dict)  # staged only: a (N, n), tau (N, na)
    rows: list = field(default_factory=list)
    ng: int = 0
    equality: list = field(default_factory=list)


def _point_functions(problem: Problem, formulation: str) -> tuple[dict, np.ndarray]:
    """SX building blocks at one point: dynamics residual, running cost, frame positions.

    Returns ({"dynamics", "running_terms", ["running"], "position": {frame: q, p -> xyz}},
    indices of the actuated joints)."""
    dyn = problem.dyn
    n = problem.n
    act = np.flatnonzero(problem.actuated)
    na = act.size
    q, qd, a = (cs.SX.sym(s, n) for s in ("q", "qd", "qdd"))
    tau = cs.SX.sym("tau", na)
    p = cs.SX.sym("p", dyn.n_p)
    S = np.zeros((n, na))
    S[act, np.arange(na)] = 1.0
    tau_full = cs.mtimes(cs.DM(S), tau) if na else cs.SX.zeros(n)
    pargs = {"p": p} if dyn.n_p else {}
    if formulation == "inverse":
        r = dyn.call("inverse_dynamics", q, qd, a, **pargs) - tau_full
    else:
        r = a - dyn.call("forward_dynamics", q, qd, tau_full, **pargs)
    fns = {
        "dynamics": cs.Function(
            f"{formulation}_dynamics_residual",
            [q, qd, a, tau, p],
            [r],
            ["q", "qd", "qdd", "tau", "p"],
            ["r"],
        )
    }
    # running cost integrand; weights w = [torque (n) | power | abs_power |
    # electrical_energy | acceleration (n)]
    running = ("torque", "power", "abs_power", "electrical_energy", "acceleration")
    terms = [t for t in running if t in problem.objective]
    fns["running_terms"] = terms
    if terms:
        sizes = {"torque": n, "power": 1, "abs_power": 1, "electrical_energy": 1, "acceleration": n}
        w = cs.SX.sym("w", sum(sizes[t] for t in terms))
        off = 0
        ell = 0
        for t in terms:
            wt = w[off : off + sizes[t]]
            off += sizes[t]
            if t == "torque":
                ell = ell + cs.dot(wt, tau_full * tau_full)
            elif t == "power":
                pw = cs.dot(tau_full, qd)
                ell = ell + wt * pw * pw
            elif t == "abs_power":
                pj = tau_full * qd
                ell = ell + wt * cs.sum1(cs.sqrt(pj * pj + ABS_POWER_EPS**2) - ABS_POWER_EPS)
            elif t == "electrical_energy":  # losses + η̄ q̇ᵀ τ_friction (see electrical_losses)
                eta = regeneration_efficiency(dyn.robot)
                fric = cs.dot(qd, dyn.call("friction", qd, **pargs))
                ell = ell + wt * (electrical_losses(dyn.robot, tau_full, qd) + eta * fric)
            else:
                ell = ell + cs.dot(wt, a * a)
        fns["running"] = cs.Function(
            "running_cost", [q, qd, a, tau, w], [ell], ["q", "qd", "qdd", "tau", "w"], ["l"]
        )
    point = [q, qd, a, tau, cs.SX.sym("t")]
    point_names = ["q", "qd", "qdd", "tau", "t"]
    paths = problem.path_terms
    if paths:  # every path constraint's rows at one point, theta: all their parameters
        theta = cs.SX.sym("theta", sum(tr.params.size for tr in paths))
        rows, off = [], 0
        for tr in paths:
            rows.append(tr(*point[:3], tau_full, point[4], theta[off : off + tr.params.size]))
            off += tr.params.size
        fns["path"] = _function(
            "path_rows", [*point, theta], [cs.vertcat(*rows)], [*point_names, "theta"], ["y"]
        )
    for kind in ("integral", "terminal"):  # Σ w_i f_i of the custom objectives of a kind
        terms = [(i, tr) for i, (o, tr) in enumerate(problem.custom_objectives) if o.kind == kind]
        if terms:
            wc = cs.SX.sym("w_custom", len(problem.custom_objectives))
            ell = sum(wc[i] * tr(*point[:3], tau_full, point[4]) for i, tr in terms)
            fns[f"custom_{kind}"] = cs.Function(
                f"custom_{kind}", [*point, wc], [ell], [*point_names, "w_custom"], ["l"]
            )
    rms = problem.rms_limit  # the continuous ratings: (τ_m / τ_c)² per rated joint
    fns["rms_size"] = 0 if rms is None else len(rms.joints)
    if rms is not None:
        v = cs.vertcat(
            *[(k * tau_full[j] / c) ** 2 for j, k, c in zip(rms.joints, rms.scale, rms.rating)]
        )
        fns["rms"] = cs.Function("rms_integrand", [tau], [v], ["tau"], ["v"])
    fns["position"] = {}
    for _, _, what in problem._resolved:
        frame = what if isinstance(what, str) else getattr(what, "frame", None)
        if frame is not None and frame not in fns["position"]:
            Tf = dyn.frame_function(frame)(q, *([p] if dyn.n_p else []))
            name = f"position_{len(fns['position'])}"
            fns["position"][frame] = _function(name, [q, p], [Tf[:3, 3]], ["q", "p"], ["xyz"])
    return fns, act


def electrical_losses(robot, tau, qd) -> cs.SX:
    """Σ_i over actuated joints of the drive losses (SX scalar [W]), smooth in (τ, q̇).

    The electrical power of drive i is P_el,i = i²R + τ_m ω_m (:mod:`models.drives`), and
    τ_m ω_m = p/η driving (p = τ q̇ > 0), η_b p back-driven: η_b p + c p⁺ with
    c = 1/η − η_b >= 0. So Σ P_el,i = Σ [copper_i + c_i p_i⁺] + Σ η_b,i p_i. This is the
    first sum: copper (R/k_t²)(τ/r)²(σ/η² + (1 − σ)η_b²), σ = ½(1 + p/√(p² + ε²)) (1
    driving, 0 back-driven), plus c·½(p + √(p² + ε²) − ε) (ε = :data:`ELECTRICAL_EPS`);
    both are >= 0 and the copper term is strictly convex in τ. The second sum, the net
    mechanical work, is added exactly by :func:`regenerated_work` (never by quadrature of
    τ q̇, which a transcription can drive to −∞ by chattering: why ``power`` alone is
    degenerate).
    """
    out = 0
    eps = ELECTRICAL_EPS
    for i, j in enumerate(robot.joints):
        if not j.actuated:
            continue
        d = j.drive
        eta, eb = d.efficiency, d.eta_back
        p = tau[i] * qd[i]
        root = cs.sqrt(p * p + eps * eps)
        tm = tau[i] / d.gear_ratio
        copper = d.resistance / d.torque_constant**2 * tm * tm
        if (eta, eb) != (1.0, 1.0):
            sigma = 0.5 * (1 + p / root)
            copper = copper * (sigma / eta**2 + (1 - sigma) * eb**2)
        c = 1 / eta - eb
        out = out + copper + (c * 0.5 * (p + root - eps) if c else 0)
    return out


def regeneration_efficiency(robot) -> float:
    """η̄, the back-driving efficiency of the net work in the ``electrical_energy`` term:
    the smallest η_b of the actuated joints' drives (exact when they agree)."""
    return min(j.drive.eta_back for j in robot.joints if j.actuated)


class Transcription:
    """The NLP of one problem structure, method, formulation and solver (built once).

    Parameters
    ----------
    problem : Problem
        Any problem of the structure to build (its values only seed nothing: bounds and
        parameters are set per solve by :meth:`bounds` and :meth:`parameters`).
    method : Method
        :class:`~ocp.Trapezoidal`, :class:`~ocp.HermiteSimpson` or :class:`~ocp.Radau`.
    formulation : str
        ``"inverse"`` or ``"forward"`` (see :data:`FORMULATIONS`).
    solver : str
        ``"ipopt"`` or ``"fatrop"`` (see :data:`SOLVERS`); fatrop gets the stage-wise layout.
    options : dict or None
        Plugin options of the solver (e.g. ``{"max_iter": 200}``).

    Attributes
    ----------
    solver : casadi.Function
        The CasADi nlpsol Function.
    layout : Layout
        Where every quantity sits in the NLP vectors.
    n_par : int
        Length of the NLP parameter vector.
    build_time : float
        Seconds spent building [s].

    :meth:`bounds`, :meth:`parameters`, :meth:`pack` and :meth:`unpack` translate any
    Problem of the same structure to and from the NLP's vectors.
    """

    def __init__(
        self,
        problem: Problem,
        method: Method,
        formulation: str,
        solver: str,
        options: dict | None = None,
        limit_points: tuple = (),
    ):
        """See the class docstring; ``limit_points`` are (fraction of T, row) pairs, row
        an index into [q; q̇; q̈; jerk; τ_actuated] at that time (see :meth:`bounds`)."""
        t0 = time.perf_counter()
        self.method = method
        self.limit_points = tuple(limit_points)
        self._frac = method.mesh
        self._t_frac = method.nodes
        self.formulation = formulation
        self.solver_name = solver
        self._dimensions(problem, method, formulation, solver)
        P = self._nlp_parameters(problem)
        self._terminal = self._terminal_function()
        X, U, w_all = self._decision_variables()
        self._w_all = w_all
        J, g_parts = self._constraints_and_cost(problem, X, U, P)
        nlp = {"x": cs.vertcat(*w_all), "p": P, "f": J, "g": cs.vertcat(*g_parts)}
        self.solver = self._make_solver(nlp, solver, options or {}, self.layout)
        self.build_time = time.perf_counter() - t0

    # ------------------------------------------------------------------ building blocks
    def _dimensions(self, problem: Problem, method: Method, formulation: str, solver: str):
        """Sizes of the stages, the point functions and the (still empty) layout."""
        dyn = problem.dyn
        self.n = n = problem.n
        self._fns, act = _point_functions(problem, formulation)
        self.act = act
        self._na = na = act.size
        self._N = method.N
        self._m = method.points.size
        self._lob = method.lobatto
        self._free_T = problem.free_T
        self._jerk = "jerk" in problem.objective
        self._staged = staged = solver == "fatrop"
        c = method.points
        self._interior = interior = [j for j in range(self._m) if 0.0 < c[j] < 1.0]
        self._ni = ni = len(interior)
        self.layout = Layout(n=n, na=na, N=self._N, interior=interior, staged=staged)
        self._boxes: dict[str, list] = {}  # whole-path boxes per frame, frames in order
        for ci, (c, f, frame) in enumerate(problem._resolved):
            if f is None and isinstance(c, ToolBox):
                self._boxes.setdefault(frame, []).append(ci)
        self._paths = problem.path_terms
        self._path_size = sum(tr.size for tr in self._paths)
        self._rms_dwell = 0.0 if problem.rms_limit is None else problem.rms_limit.dwell
        if problem.rms_limit is not None and staged:
            raise InputError(
                "solve: the continuous (RMS) rating of ocp.DriveLimits couples every stage; "
                "use solver='ipopt' (or DriveLimits(rms=False) with fatrop)",
                field="solve: solver",
                value="fatrop",
                rule="ipopt with an RMS rating",
            )
        self._n_custom = len(problem.custom_objectives)
        self._limit_base = 4 * n + na  # limit-point rows >= this are path-constraint rows
        self._box_frames = list(self._boxes)
        self._n_p = dyn.n_p
        # stage sizes: x_k (q, q̇, q̈, τ [, T]), one collocation point, u_k
        self._nxk = 3 * n + na + (1 if problem.free_T else 0)
        self._iT = 3 * n + na
        self._npt = 3 * n + na
        self._nu = ni * self._npt + ((n + na) if staged else 0)
        self._interval_functions: dict[tuple[bool, bool], tuple] = {}

    def _nlp_parameters(self, problem: Problem) -> cs.MX:
        """The NLP parameter vector P = [T] [p_model] [weights] and its slices."""
        n = self.n
        self._p_T = None
        off = 0
        if not problem.free_T:
            self._p_T, off = 0, 1
        self._p_model = slice(off, off + problem.dyn.n_p)
        off += problem.dyn.n_p
        self._p_w = {}
        for t in problem.objective:
            size = n if t in PER_JOINT_TERMS else 1
            self._p_w[t] = slice(off, off + size)
            off += size
        self._p_target: dict[int, slice] = {}  # frame targets: R_t (9) or a, [e1; e2; d] (12)
        for ci, (_, _, what) in enumerate(problem._resolved):
            if isinstance(what, FrameRows) and (what.turning or what.pointing):
                size = 9 if what.turning else 12
                self._p_target[ci] = slice(off, off + size)
                off += size
        self._p_custom = slice(off, off + len(problem.custom_objectives))
        off += len(problem.custom_objectives)
        n_theta = sum(tr.params.size for tr in problem.path_terms)
        self._p_path = slice(off, off + n_theta)  # the path constraints' own parameters
        off += n_theta
        self.n_par = off
        P = cs.MX.sym("p", off)
        run_terms = self._fns["running_terms"]
        self._run_w = (
            cs.vertcat(*[P[self._p_w[t]] for t in run_terms]) if run_terms else cs.MX(0, 1)
        )
        self._jerk_w = P[self._p_w["jerk"]] if self._jerk else cs.MX(0, 1)
        self._theta = P[self._p_path]
        return P

    def _split_point(self, v, off: int) -> tuple:
        """(q, q̇, q̈, τ) of the point stored at ``v[off:]``."""
        n, na = self.n, self._na
        return (
            v[off : off + n],
            v[off + n : off + 2 * n],
            v[off + 2 * n : off + 3 * n],
            v[off + 3 * n : off + 3 * n + na],
        )

    def _interval_values(self, xk, uk, xn, T, frac) -> tuple:
        """Values at the m points of an interval; its end values q_e, q̇_e explicit.

        Returns (h, node, inner, a_all, qd_all, q_e, qd_e, a_e, tau_e): h = T·frac, the
        interval's length; node and inner are (q, q̇, q̈, τ) of the mesh node and the
        interior points; a_all, qd_all the q̈, q̇ at every collocation point (the end point
        last).
        """
        n, na, ni, npt, m = self.n, self._na, self._ni, self._npt, self._m
        A = self.method.A
        h = T * frac
        node = self._split_point(xk, 0)
        inner = [self._split_point(uk, i * npt) for i in range(ni)]
        if self._staged:
            a_e = uk[ni * npt : ni * npt + n]
            tau_e = uk[ni * npt + n : ni * npt + n + na]
        else:
            a_e, tau_e = xn[2 * n : 3 * n], xn[3 * n : 3 * n + na]
        pts = ([node] if self._lob else []) + inner
        a_all = [pt[2] for pt in pts] + [a_e]
        qd_e = integrate(A[m - 1], h, node[1], a_all)
        qd_all = [pt[1] for pt in pts] + [qd_e]
        q_e = integrate(A[m - 1], h, node[0], qd_all)
        return h, node, inner, a_all, qd_all, q_e, qd_e, a_e, tau_e

    def _running_cost(self, pt: tuple, wr, t=None, wc=None):
        """The running-cost integrand at one point at time t (0 without running terms):
        the named terms and the custom integral objectives."""
        fns = self._fns
        ell = fns["running"](pt[0], pt[1], pt[2], pt[3], wr) if fns["running_terms"] else 0
        if "custom_integral" in fns:
            ell = ell + fns["custom_integral"](*pt, t, wc)
        return ell

    def _point_rows(self, rows: list, pt: tuple, t, p, theta) -> None:
        """Append the rows that hold at every collocation point: whole-path boxes and path
        constraints (parameters theta) of the point ``pt`` = (q, q̇, q̈, τ) at time t."""
        for g, frame in enumerate(self._box_frames):
            rows.append(("box", False, self._fns["position"][frame](pt[0], p), -2 - g))
        if self._paths:
            rows.append(("path", False, self._fns["path"](*pt, t, theta), -1))

    def _defect_constraints(self, xn, T, values: tuple) -> list:
        """Rows of gap closing (x_{k+1} = the interval's end) and of collocation at the
        interior points (q̇_j = q̇_k + h Σ A_ji q̈_i, q_j = q_k + h Σ A_ji q̇_i)."""
        n, na, A = self.n, self._na, self.method.A
        h, node, inner, a_all, qd_all, q_e, qd_e, a_e, tau_e = values
        gap = [xn[:n] - q_e, xn[n : 2 * n] - qd_e]
        if self._staged:
            gap += [xn[2 * n : 3 * n] - a_e, xn[3 * n : 3 * n + na] - tau_e]
        if self._free_T:
            gap.append(xn[self._iT] - T)
        rows = [("zero", True, cs.vertcat(*gap))]
        for i, j in enumerate(self._interior):
            qd_j = integrate(A[j], h, node[1], a_all)
            q_j = integrate(A[j], h, node[0], qd_all)
            rows.append(("zero", True, cs.vertcat(inner[i][1] - qd_j, inner[i][0] - q_j)))
        return rows

    def _add_jerk_cost(self, cost, values: tuple, wj, jerk_node: bool):
        """``cost`` plus Σ |Δq̈|²/Δt over consecutive collocation points of one interval
        (W = diag(wj)), added term by term."""
        c = self.method.points
        h, node, inner, _, _, _, _, a_e, _ = values
        first = self._lob or jerk_node
        c_seq = ([0.0] if first else []) + [c[j] for j in self._interior] + [1.0]
        a_seq = ([node[2]] if first else []) + [pt[2] for pt in inner] + [a_e]
        for i in range(len(c_seq) - 1):
            da = a_seq[i + 1] - a_seq[i]
            cost = cost + cs.dot(wj, da * da) / (h * (c_seq[i + 1] - c_seq[i]))
        return cost

    def _interval_function(self, node_dyn: bool, jerk_node: bool) -> tuple:
        """(SX Function, row spec) of one kind of interval, shared by all of that kind:
        defects, dynamics at its collocation points, whole-path boxes, quadrature cost."""
        key = (node_dyn, jerk_node)
        if key in self._interval_functions:
            return self._interval_functions[key]
        fns, b = self._fns, self.method.b
        xk, xn = cs.SX.sym("x", self._nxk), cs.SX.sym("x_next", self._nxk)
        uk = cs.SX.sym("u", self._nu)
        T = cs.SX.sym("T")
        frac = cs.SX.sym("frac")
        p = cs.SX.sym("p", self._n_p)
        wr = cs.SX.sym("w_run", self._run_w.shape[0])
        wj = cs.SX.sym("w_jerk", self._jerk_w.shape[0])
        wn = cs.SX.sym("w_node")
        t0 = cs.SX.sym("t0")  # the interval's start time [s]
        wc = cs.SX.sym("w_custom", self._n_custom)
        th = cs.SX.sym("theta", self._p_path.stop - self._p_path.start)
        values = self._interval_values(xk, uk, xn, T, frac)
        h, node, inner = values[:3]
        c = self.method.points
        rows = self._defect_constraints(xn, T, values)
        # dynamics and cost at the node and the interior points
        cost = 0
        acc = cs.SX.zeros(fns["rms_size"])  # ∫ (τ_m/τ_c)² dt by the cost's quadrature
        if node_dyn:
            rows.append(("zero", True, fns["dynamics"](*node, p)))
            cost = cost + T * wn * self._running_cost(node, wr, t0, wc)
            if fns["rms_size"]:
                acc = acc + T * wn * fns["rms"](node[3])
        for i, j in enumerate(self._interior):
            rows.append(("zero", True, fns["dynamics"](*inner[i], p)))
            t_j = t0 + float(c[j]) * h
            cost = cost + (h * float(b[j])) * self._running_cost(inner[i], wr, t_j, wc)
            if fns["rms_size"]:
                acc = acc + (h * float(b[j])) * fns["rms"](inner[i][3])
        if self._jerk:
            cost = self._add_jerk_cost(cost, values, wj, jerk_node)
        # whole-path boxes at every point, path constraints at the collocated ones
        for g, frame in enumerate(self._box_frames):
            position = fns["position"][frame]
            for q_pt in [node[0]] + [pt[0] for pt in inner]:
                rows.append(("box", False, position(q_pt, p), -2 - g))
        if self._paths:
            if node_dyn:
                rows.append(("path", False, fns["path"](*node, t0, th), -1))
            for i, j in enumerate(self._interior):
                t_j = t0 + float(c[j]) * h
                rows.append(("path", False, fns["path"](*inner[i], t_j, th), -1))
        f = _function(
            "interval",
            [xk, uk, xn, T, frac, p, wr, wj, wn, t0, wc, th],
            [cs.vertcat(*[r[2] for r in rows]), cost, acc],
            [
                *("x", "u", "x_next", "T", "frac", "p", "w_run", "w_jerk", "w_node", "t0"),
                *("w_custom", "theta"),
            ],
            ["g", "l", "rms"],
        )
        out = f, _spec(rows)
        self._interval_functions[key] = out
        return out

    def _limit_function(self) -> cs.Function:
        """SX Function of the limited quantities at one point inside an interval.

        Inputs x, u, x_next, T, frac and the basis values L̃(s), ℓ(s), dℓ/ds (m,) at the
        point's local time s; output [q; q̇; q̈; d q̈/dt; τ_actuated] there, on the method's
        polynomials (what :class:`~ocp.collocation.methods.CollocationPolynomial` samples).
        """
        if getattr(self, "_limit_fn", None) is not None:
            return self._limit_fn
        m = self._m
        xk, xn = cs.SX.sym("x", self._nxk), cs.SX.sym("x_next", self._nxk)
        uk = cs.SX.sym("u", self._nu)
        T, frac = cs.SX.sym("T"), cs.SX.sym("frac")
        L, ell, dell = (cs.SX.sym(k, m) for k in ("L", "ell", "dell"))
        h, node, inner, a_all, qd_all, _, _, _, tau_e = self._interval_values(xk, uk, xn, T, frac)
        tau_all = ([node[3]] if self._lob else []) + [pt[3] for pt in inner] + [tau_e]

        def combine(w, values):
            return sum((w[i] * v for i, v in enumerate(values)), cs.SX.zeros(values[0].shape))

        q = node[0] + h * combine(L, qd_all)
        qd = node[1] + h * combine(L, a_all)
        out = [q, qd, combine(ell, a_all), combine(dell, a_all) / h]
        if self._na:
            out.append(combine(ell, tau_all))
        self._limit_fn = _function(
            "limit_point",
            [xk, uk, xn, T, frac, L, ell, dell],
            [cs.vertcat(*out)],
            ["x", "u", "x_next", "T", "frac", "L", "ell", "dell"],
            ["y"],
        )
        return self._limit_fn

    def _limit_position(self, fraction: float) -> tuple[int, float]:
        """(k, s ∈ [0, 1]) of the time fraction·T in the right-closed intervals that
        :class:`~ocp.collocation.methods.CollocationPolynomial` samples."""
        nodes, frac = self._t_frac, self._frac
        inner = nodes[1:-1] + 1e-9 * frac[1:]
        k = int(np.searchsorted(inner, fraction, side="left"))
        return k, float(np.clip((fraction - nodes[k]) / frac[k], 0.0, 1.0))

    def _limit_groups(self) -> list:
        """[(fraction, rows)]: the limit points grouped by time (rows: (R,) indices into
        the point's [q; q̇; q̈; jerk; τ_actuated])."""
        groups: dict[float, list] = {}
        for fraction, row in self.limit_points:
            groups.setdefault(float(fraction), []).append(int(row))
        return [(f, np.array(sorted(set(r)), dtype=int)) for f, r in sorted(groups.items())]

    def _limit_arguments(self, fraction: float, X: list, U: list, P) -> tuple[int, list]:
        """(k, the limit function's inputs) at the time fraction·T."""
        k, s = self._limit_position(fraction)
        Tk = X[k][self._iT] if self._free_T else P[self._p_T]
        meth = self.method
        args = [X[k], U[k], X[k + 1], Tk, float(self._frac[k])]
        args += [v(np.array([s]))[0] for v in (meth.integrated_basis, meth.basis, meth.basis_rate)]
        return k, args

    def _limit_rows(self, g_parts: list, X: list, U: list, P) -> None:
        """Rows of the limit points (see :meth:`bounds`): for fatrop one call per point in
        its interval's stage (call per stage k, in order); for IPOPT one mapped call."""
        base = self._limit_base
        both = self._limit_groups()
        lin = [(f, r[r < base]) for f, r in both if (r < base).any()]
        path = [(f, r[r >= base]) for f, r in both if (r >= base).any()]
        groups = lin + path
        self._limit_sel = [rows for _, rows in groups]
        if not groups:
            return
        if self._staged:
            by_stage: dict[int, list] = {}
            for gi, (fraction, rows) in enumerate(groups):
                k, args = self._limit_arguments(fraction, X, U, P)
                by_stage.setdefault(k, []).append((gi, fraction, rows, args))
            self._staged_limits = by_stage
            return
        for gi, (fraction, rows) in enumerate(path, start=len(lin)):
            _, args = self._limit_arguments(fraction, X, U, P)
            g_parts.append(self._limit_point_rows(fraction, rows, args))
            self._add_rows(g_parts, "limit", False, rows.size, gi)
        if not lin:
            return
        groups = lin
        A = self._limit_matrices(groups)
        x = cs.vertcat(*self._w_all)
        T = X[0][self._iT] if self._free_T else P[self._p_T]
        y = cs.mtimes(cs.DM(A[0]), x) + T * cs.mtimes(cs.DM(A[1]), x)
        if A[2].nnz():
            y = y + cs.mtimes(cs.DM(A[2]), x) / T
        g_parts.append(y)
        for gi, (_, rows) in enumerate(groups):
            self._add_rows(g_parts, "limit", False, rows.size, gi)

    def _limit_matrices(self, groups: list) -> tuple:
        """(A0, A1, A2): sparse (R, nx) matrices with rows = A0 x + T·A1 x + A2 x / T, the
        limit rows of ``groups`` on the method's polynomials, linear in the variables x:
        q(s) = q_k + h Σ L̃_i(s) q̇_i, q̇(s) = q̇_k + h Σ L̃_i(s) q̈_i, q̈(s) = Σ ℓ_i(s) q̈_i,
        jerk(s) = Σ ℓ'_i(s) q̈_i / h and τ(s) = Σ ℓ_i(s) τ_i, h = T·frac_k (the point
        values: node k, the interior points, node k+1)."""
        lay, meth, n = self.layout, self.method, self.n
        c = meth.points
        inner_pos = {j: ii for ii, j in enumerate(self._interior)}
        trip: list[list] = [[], [], []]  # per matrix: (row, col, value)
        r0 = 0
        for fraction, rows in groups:
            k, s = self._limit_position(fraction)
            frac = float(self._frac[k])
            L, ell, dell = (
                v(np.array([s]))[0] for v in (meth.integrated_basis, meth.basis, meth.basis_rate)
            )

            def at(key: str, i: int, k: int = k) -> np.ndarray:
                if c[i] == 0.0:
                    return lay.node[key][k]
                if c[i] == 1.0:
                    return lay.node[key][k + 1]
                return lay.inner[key][k, inner_pos[i]]

            for r_i, row in enumerate(rows):
                r = r0 + r_i
                block, j = divmod(int(row), n) if row < 4 * n else (4, int(row) - 4 * n)
                if block == 0:  # q
                    trip[0].append((r, lay.node["q"][k][j], 1.0))
                    trip[1] += [(r, at("qd", i)[j], frac * L[i]) for i in range(c.size)]
                elif block == 1:  # q̇
                    trip[0].append((r, lay.node["qd"][k][j], 1.0))
                    trip[1] += [(r, at("a", i)[j], frac * L[i]) for i in range(c.size)]
                elif block == 2:  # q̈
                    trip[0] += [(r, at("a", i)[j], ell[i]) for i in range(c.size)]
                elif block == 3:  # jerk
                    trip[2] += [(r, at("a", i)[j], dell[i] / frac) for i in range(c.size)]
                else:  # τ of actuated joint j
                    trip[0] += [(r, at("tau", i)[j], ell[i]) for i in range(c.size)]
            r0 += rows.size
        out = []
        for t in trip:
            t = [e for e in t if e[2] != 0.0]
            rr = [int(e[0]) for e in t]
            cc = [int(e[1]) for e in t]
            out.append(cs.DM.triplet(rr, cc, cs.DM([float(e[2]) for e in t]), r0, lay.nx))
        return tuple(out)

    def _staged_limit_rows(self, g_parts: list, k: int) -> None:
        """fatrop: the rows of the limit points in interval k, in its stage."""
        f = self._limit_function()
        for gi, fraction, rows, args in getattr(self, "_staged_limits", {}).get(k, []):
            if rows[0] >= self._limit_base:
                y = self._limit_point_rows(fraction, rows, args)
            else:
                y = f(*args)[[int(r) for r in rows]]
            self._add_rows(g_parts, "limit", False, rows.size, gi, y)

    def _limit_point_rows(self, fraction: float, rows: np.ndarray, args: list):
        """Path-constraint rows (indices >= the limit base) at a limit point: the path
        functions of q, q̇, q̈, τ on the method's polynomials at t = fraction·T."""
        n, na = self.n, self._na
        y = self._limit_function()(*args)
        t = args[3] * float(fraction)
        tau = y[4 * n : 4 * n + na] if na else cs.MX(0, 1)
        values = self._fns["path"](y[:n], y[n : 2 * n], y[2 * n : 3 * n], tau, t, self._theta)
        return values[[int(r) - self._limit_base for r in rows]]

    def _terminal_function(self) -> tuple:
        """(SX Function, row spec) of the last mesh node: dynamics, boxes, its cost share."""
        fns = self._fns
        xk = cs.SX.sym("x", self._nxk)
        T = cs.SX.sym("T")
        p = cs.SX.sym("p", self._n_p)
        wr = cs.SX.sym("w_run", self._run_w.shape[0])
        wn = cs.SX.sym("w_node")
        wc = cs.SX.sym("w_custom", self._n_custom)
        th = cs.SX.sym("theta", self._p_path.stop - self._p_path.start)
        node = self._split_point(xk, 0)
        rows = [("zero", True, fns["dynamics"](*node, p))]
        self._point_rows(rows, node, T, p, th)
        cost = T * wn * self._running_cost(node, wr, T, wc)
        if "custom_terminal" in fns:
            cost = cost + fns["custom_terminal"](*node, T, wc)
        acc = cs.SX.zeros(fns["rms_size"])
        if fns["rms_size"]:  # its quadrature share, and the dwell holding the final τ
            v = fns["rms"](node[3])
            acc = T * wn * v + self._rms_dwell * v
        f = _function(
            "terminal",
            [xk, T, p, wr, wn, wc, th],
            [cs.vertcat(*[r[2] for r in rows]), cost, acc],
            ["x", "T", "p", "w_run", "w_node", "w_custom", "theta"],
            ["g", "l", "rms"],
        )
        return f, _spec(rows)

    def _node_weight(self, k: int) -> float:
        """Quadrature weight of mesh node k (over T): b_0·frac_k + b_end·frac_{k−1} where
        two intervals meet.

        Node k is collocated by every Lobatto method; Radau collocates nodes 1..N."""
        b, m, N, frac = self.method.b, self._m, self._N, self._frac
        right = b[0] * frac[k] if (self._lob and k < N) else 0.0
        left = b[m - 1] * frac[k - 1] if k > 0 else 0.0
        return float(right + left)

    def _decision_variables(self) -> tuple[list, list, list]:
        """(X, U, w) in stage order x_0, u_0, x_1, ..., x_N (fatrop's layout); fills the
        layout's index arrays."""
        n, na, N, ni, npt = self.n, self._na, self._N, self._ni, self._npt
        nxk, nu = self._nxk, self._nu
        lay = self.layout
        X = [cs.MX.sym(f"x{k}", nxk) for k in range(N + 1)]
        U = [cs.MX.sym(f"u{k}", nu) for k in range(N)]
        w_all, x_off, u_off, pos = [], [], [], 0
        for k in range(N + 1):
            w_all.append(X[k])
            x_off.append(pos)
            pos += nxk
            if k < N:
                w_all.append(U[k])
                u_off.append(pos)
                pos += nu
        lay.nx = pos
        xo = np.array(x_off)[:, None]
        lay.node = {
            "q": xo + np.arange(n),
            "qd": xo + n + np.arange(n),
            "a": xo + 2 * n + np.arange(n),
            "tau": xo + 3 * n + np.arange(na),
            "T": (xo[:, 0] + self._iT) if self._free_T else None,
        }
        uo = np.array(u_off)[:, None, None] + npt * np.arange(ni)[None, :, None]
        lay.inner = {
            "q": uo + np.arange(n),
            "qd": uo + n + np.arange(n),
            "a": uo + 2 * n + np.arange(n),
            "tau": uo + 3 * n + np.arange(na),
        }
        if self._staged:
            ue = np.array(u_off)[:, None] + ni * npt
            lay.end = {"a": ue + np.arange(n), "tau": ue + n + np.arange(na)}
        return X, U, w_all

    def _add_rows(self, g_parts: list, kind: str, equality: bool, size: int, index=-1, expr=None):
        """Append a block of ``size`` constraint rows (and its expression, if given)."""
        if size == 0:
            return
        if expr is not None:
            g_parts.append(expr)
        lay = self.layout
        lay.rows.append(_Rows(lay.ng, size, kind, index))
        lay.equality.extend([equality] * size)
        lay.ng += size

    def _constraint_times(self, problem: Problem) -> tuple[dict, dict]:
        """Where each timed path constraint sits: {node k: [ci]} for those at a mesh node,
        {interval k: [(ci, s)]} for those inside interval k at local time s."""
        at_node: dict[int, list] = {}
        in_interval: dict[int, list] = {}
        for ci, (_, fraction, _) in enumerate(problem._resolved):
            if fraction is None:
                continue
            k, s = self._mesh_position(fraction)
            if s is None:
                at_node.setdefault(k, []).append(ci)
            else:
                in_interval.setdefault(k, []).append((ci, s))
        return at_node, in_interval

    def _mesh_position(self, fraction: float) -> tuple[int, float | None]:
        """(k, s) of the time fraction·T: node k (s None) when it is one, else interval k
        at local time s ∈ (0, 1)."""
        nodes, frac = self._t_frac, self._frac
        k = int(np.clip(np.searchsorted(nodes, fraction, side="right") - 1, 0, self._N))
        if k < self._N:
            s = (fraction - nodes[k]) / frac[k]
            if s > 1.0 - 1e-9:
                return k + 1, None
            if s >= 1e-9:
                return k, float(s)
        return k, None

    def _path_constraint(self, problem: Problem, g_parts: list, ci: int, q_expr, P):
        """Rows of timed constraint ``ci`` on the joint positions ``q_expr`` at its time."""
        con, _, what = problem._resolved[ci]
        p_model = P[self._p_model]
        if isinstance(con, Waypoint):
            self._add_rows(g_parts, "waypoint", True, len(what), ci, q_expr[list(what)])
        elif isinstance(what, FrameRows):
            self._frame_target_rows(problem, g_parts, ci, what, q_expr, P)
        else:
            position = self._fns["position"][what]
            self._add_rows(g_parts, "box", False, 3, ci, position(q_expr, p_model))

    def _frame_target_rows(self, problem, g_parts: list, ci: int, rows: FrameRows, q, P):
        """Rows of a frame target (see :mod:`ocp.collocation.targets`): position on the
        moving axes, rotation error on the turning axes or the axis rows (equalities), then
        the cone row tr(R R_tᵀ) >= 1 or d·(R a) >= 0."""
        dyn = problem.dyn
        pose = dyn.frame_function(rows.frame)(q, *([P[self._p_model]] if dyn.n_p else []))
        R = pose[:3, :3]
        eq, cone = [], []
        if rows.axes:
            eq.append(pose[list(rows.axes), 3])
        par = P[self._p_target[ci]] if ci in self._p_target else None
        if rows.turning:
            E = cs.mtimes(R, cs.reshape(par[0:9], 3, 3).T)  # R R_tᵀ
            e = 0.5 * cs.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
            eq.append(e[list(rows.turning)])
            cone.append(E[0, 0] + E[1, 1] + E[2, 2])
        if rows.pointing:
            w = cs.mtimes(cs.reshape(par[3:12], 3, 3), cs.mtimes(R, par[0:3]))  # [e1; e2; d]·v
            eq.append(w[0:2])
            cone.append(w[2])
        if eq:
            e_all = cs.vertcat(*eq)
            self._add_rows(g_parts, "frame", True, int(e_all.shape[0]), ci, e_all)
        if cone:
            self._add_rows(g_parts, "frame_cone", False, len(cone), ci, cs.vertcat(*cone))

    def _constraints_and_cost(self, problem: Problem, X: list, U: list, P) -> tuple:
        """(J, g_parts): every stage's interval (or terminal) call, the time term and the
        timed path constraints, in stage order; fills the layout's rows."""
        n, N, iT = self.n, self._N, self._iT
        p_model = P[self._p_model]
        run_w, jerk_w = self._run_w, self._jerk_w
        at_node, in_interval = self._constraint_times(problem)
        self._staged_limits: dict[int, list] = {}
        if self._staged:
            self._limit_rows([], X, U, P)
        g_parts: list = []
        J = 0
        rms_acc = 0
        for k in range(N + 1):
            Tk = X[k][iT] if self._free_T else P[self._p_T]
            if k < N:
                f, spec = self._interval_function(self._lob or k > 0, (not self._lob) and k > 0)
                g_k, l_k, a_k = f(
                    X[k],
                    U[k],
                    X[k + 1],
                    Tk,
                    float(self._frac[k]),
                    p_model,
                    run_w,
                    jerk_w,
                    self._node_weight(k),
                    Tk * float(self._t_frac[k]),
                    P[self._p_custom],
                    self._theta,
                )
            else:
                f, spec = self._terminal
                g_k, l_k, a_k = f(
                    X[k], Tk, p_model, run_w, self._node_weight(k), P[self._p_custom], self._theta
                )
            g_parts.append(g_k)
            for kind, eq, size, index in spec:
                self._add_rows(g_parts, kind, eq, size, index)
            J = J + l_k
            if self._fns["rms_size"]:
                rms_acc = rms_acc + a_k
            if k == 0 and "time" in problem.objective:
                J = J + P[self._p_w["time"]] * Tk
            if k in (0, N) and "electrical_energy" in problem.objective:
                # η̄ (H(x_N) − H(x_0)): with the friction work in the integrand, the exact
                # net mechanical work η̄ Σ ∫ τ q̇ dt (H = K + P, the model's energy)
                q_k, qd_k = self._split_point(X[k], 0)[:2]
                pk = {"p": p_model} if problem.dyn.n_p else {}
                H = problem.dyn.call("kinetic_energy", q_k, qd_k, **pk) + problem.dyn.call(
                    "potential_energy", q_k, **pk
                )
                eta = regeneration_efficiency(problem.dyn.robot)
                J = J + (1 if k == N else -1) * eta * P[self._p_w["electrical_energy"]] * H
            for ci in at_node.get(k, []):
                self._path_constraint(problem, g_parts, ci, X[k][:n], P)
            for ci, s in in_interval.get(k, []):
                h, node, _, _, qd_all, _, _, _, _ = self._interval_values(
                    X[k], U[k], X[k + 1], Tk, self._frac[k]
                )
                q_s = integrate(self.method.integrated_basis([s])[0], h, node[0], qd_all)
                self._path_constraint(problem, g_parts, ci, q_s, P)
            if k < N and self._staged:
                self._staged_limit_rows(g_parts, k)
        if not self._staged:
            self._limit_rows(g_parts, X, U, P)
        if self._fns["rms_size"]:  # ∫ (τ_m/τ_c)² dt + dwell (τ_m(T)/τ_c)² <= T + dwell
            T_end = X[N][iT] if self._free_T else P[self._p_T]
            size = self._fns["rms_size"]
            self._add_rows(g_parts, "rms", False, size, -1, rms_acc - (T_end + self._rms_dwell))
        return J, g_parts

    # ------------------------------------------------------------------ solver
    @staticmethod
    def _make_solver(nlp: dict, solver: str, options: dict, lay: Layout) -> cs.Function:
        """The nlpsol Function (fatrop gets the equality flags of every row)."""
        if solver == "ipopt":
            plugin = {"print_level": 0, "sb": "yes", "max_iter": 1000, **options}
            return cs.nlpsol("ocp", "ipopt", nlp, {"print_time": False, "ipopt": plugin})
        plugin = {"print_level": 0, "max_iter": 1000, **options}
        opts = {
            "print_time": False,
            "structure_detection": "auto",
            "equality": [bool(e) for e in lay.equality],
            "fatrop": plugin,
        }
        return cs.nlpsol("ocp", "fatrop", nlp, opts)

    # ------------------------------------------------------------------ numbers in, numbers out
    def parameters(self, problem: Problem) -> np.ndarray:
        """The NLP parameter vector (n_par,) of ``problem``: [T [s]] [p] [weights]."""
        p = np.zeros(self.n_par)
        if self._p_T is not None:
            p[self._p_T] = problem.T
        p[self._p_model] = problem.p
        for t, sl in self._p_w.items():
            p[sl] = problem.objective[t]
        p[self._p_custom] = [o.weight for o, _ in problem.custom_objectives]
        if problem.path_terms:
            p[self._p_path] = np.concatenate([tr.params for tr in problem.path_terms])
        for ci, sl in self._p_target.items():
            con = problem._resolved[ci][0]
            if con.rotation is not None:
                p[sl] = con.rotation.flatten(order="F")  # cs.reshape is column-major
            else:
                p[sl] = np.concatenate([con.axis, normal_basis(con.direction).flatten(order="F")])
        return p

    def bounds(self, problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lbx, ubx, lbg, ubg) of ``problem`` (same structure as the built one).

        lbx, ubx are (nx,): limits on q, q̇, τ at every point, boundary states, the horizon
        bounds; lbg, ubg are (ng,): zero for the equations, the waypoint and tool targets
        and the box corners [m] for the path constraints.
        """
        lay = self.layout
        lim = problem.limits
        eff = lim.effort[self.act]
        lbx = np.full(lay.nx, -np.inf)
        ubx = np.full(lay.nx, np.inf)
        for group in (lay.node, lay.inner):
            lbx[group["q"]] = lim.q_lower
            ubx[group["q"]] = lim.q_upper
            lbx[group["qd"]] = -lim.velocity
            ubx[group["qd"]] = lim.velocity
            lbx[group["a"]] = -lim.acceleration
            ubx[group["a"]] = lim.acceleration
            lbx[group["tau"]] = -eff
            ubx[group["tau"]] = eff
        if lay.end:
            lbx[lay.end["a"]] = -lim.acceleration
            ubx[lay.end["a"]] = lim.acceleration
            lbx[lay.end["tau"]] = -eff
            ubx[lay.end["tau"]] = eff
        node = lay.node
        for idx, val in (
            (node["q"][0], problem.q0),
            (node["q"][-1], problem.qT),
            (node["qd"][0], problem.qd0),
            (node["qd"][-1], problem.qdT),
        ):
            fixed = ~np.isnan(val)
            lbx[idx[fixed]] = ubx[idx[fixed]] = val[fixed]
        if not self.method.lobatto:  # Radau: t = 0 is no collocation point
            lbx[node["a"][0]] = ubx[node["a"][0]] = 0.0
            lbx[node["tau"][0]] = ubx[node["tau"][0]] = 0.0
        if node["T"] is not None:
            lbx[node["T"]] = problem.T_bounds[0]
            ubx[node["T"]] = problem.T_bounds[1]
        lbg = np.zeros(lay.ng)
        ubg = np.zeros(lay.ng)
        for r in lay.rows:
            sl = slice(r.start, r.start + r.size)
            if r.kind == "waypoint":
                lbg[sl] = ubg[sl] = problem._resolved[r.index][0].q
            elif r.kind == "frame":
                con, _, rows = problem._resolved[r.index]
                values = np.zeros(r.size)
                values[: len(rows.axes)] = con.position[list(rows.axes)] if rows.axes else []
                lbg[sl] = ubg[sl] = values
            elif r.kind == "frame_cone":  # tr(R R_tᵀ) >= 1 or d·(R a) >= 0
                lbg[sl] = 1.0 if problem._resolved[r.index][2].turning else 0.0
                ubg[sl] = np.inf
            elif r.kind == "path":  # every path constraint's rows at one point
                lo, up = self._path_bounds(problem, PATH_MARGIN)
                lbg[sl], ubg[sl] = np.tile(lo, r.size // lo.size), np.tile(up, r.size // up.size)
            elif r.kind == "rms":  # the continuous ratings, LIMIT_MARGIN inside
                lbg[sl] = -np.inf
                ubg[sl] = -LIMIT_MARGIN
            elif r.kind == "limit":
                lo, up = self._limit_bounds(problem)
                rows = self._limit_sel[r.index]
                lbg[sl], ubg[sl] = lo[rows], up[rows]
            elif r.kind == "box":
                if r.index >= 0:
                    con = problem._resolved[r.index][0]
                    lo, up = con.lower, con.upper
                else:  # whole-path boxes of one frame: their intersection, at every point
                    lo, up = self._box_bounds(problem, self._box_frames[-2 - r.index])
                lbg[sl] = np.tile(lo, r.size // 3)
                ubg[sl] = np.tile(up, r.size // 3)
        return lbx, ubx, lbg, ubg

    def _limit_bounds(self, problem: Problem) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of one limit point's rows [q; q̇; q̈; jerk; τ_actuated], each finite bound
        moved inwards by :data:`LIMIT_MARGIN` · max(1, |bound|) so that the solver's own
        tolerances leave the sampled motion inside the true limits."""
        lim = problem.limits
        eff = lim.effort[self.act]
        up = np.concatenate([lim.q_upper, lim.velocity, lim.acceleration, lim.jerk, eff])
        lo = np.concatenate([lim.q_lower, -lim.velocity, -lim.acceleration, -lim.jerk, -eff])
        fin_up, fin_lo = np.isfinite(up), np.isfinite(lo)
        up[fin_up] -= LIMIT_MARGIN * np.maximum(1.0, np.abs(up[fin_up]))
        lo[fin_lo] += LIMIT_MARGIN * np.maximum(1.0, np.abs(lo[fin_lo]))
        path_lo, path_up = self._path_bounds(problem, LIMIT_MARGIN)
        return np.concatenate([lo, path_lo]), np.concatenate([up, path_up])

    @staticmethod
    def _path_bounds(problem: Problem, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """(K,) bounds of every path constraint's rows, each finite bound moved inwards by
        ``margin`` · max(1, |bound|) (never past the middle of a narrower gap)."""
        paths = problem.path_terms
        lo = np.concatenate([tr.lower for tr in paths]) if paths else np.zeros(0)
        up = np.concatenate([tr.upper for tr in paths]) if paths else np.zeros(0)
        both = np.isfinite(lo) & np.isfinite(up)
        mid = np.where(both, 0.5 * (lo + up), 0.0)
        fin = np.isfinite(lo)
        lo[fin] += margin * np.maximum(1.0, np.abs(lo[fin]))
        fin = np.isfinite(up)
        up[fin] -= margin * np.maximum(1.0, np.abs(up[fin]))
        lo = np.where(both, np.minimum(lo, mid), lo)
        up = np.where(both, np.maximum(up, mid), up)
        return lo, up

    def _box_bounds(self, problem: Problem, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """(3,) lower and upper corners of the intersection of the whole-path boxes of
        ``frame`` [m]."""
        lo = np.full(3, -np.inf)
        up = np.full(3, np.inf)
        for ci in self._boxes[frame]:
            con = problem._resolved[ci][0]
            lo = np.maximum(lo, con.lower)
            up = np.minimum(up, con.upper)
        return lo, up

    def pack(self, T: float, nodes: dict, points: dict) -> np.ndarray:
        """Initial-guess vector (nx,) from values at the mesh nodes and collocation points.

        Parameters
        ----------
        T : float
            Horizon [s] (used when it is free).
        nodes : dict
            q, qd, qdd, tau of all joints at the mesh nodes, (N+1, n) arrays.
        points : dict
            The same at the collocation points, (N, m, n) arrays.
        """
        lay = self.layout
        act = self.act
        x = np.zeros(lay.nx)
        for key, src in (("q", "q"), ("qd", "qd"), ("a", "qdd")):
            x[lay.node[key]] = nodes[src]
            x[lay.inner[key]] = points[src][:, lay.interior]
        x[lay.node["tau"]] = nodes["tau"][:, act]
        x[lay.inner["tau"]] = points["tau"][:, lay.interior][..., act]
        if lay.end:
            x[lay.end["a"]] = nodes["qdd"][1:]
            x[lay.end["tau"]] = nodes["tau"][1:, act]
        if lay.node["T"] is not None:
            x[lay.node["T"]] = T
        return x

    def unpack(self, x: np.ndarray, problem: Problem) -> dict:
        """The values of an NLP vector ``x`` (nx,), τ = 0 on passive joints.

        Returns
        -------
        dict
            T [s]; h (N,) interval lengths and t_nodes (N+1,) node times [s]; q_nodes,
            qd_nodes (N+1, n); q, qd, qdd, tau (N, m, n) at the collocation points.
        """
        lay = self.layout
        N, n = lay.N, lay.n
        m = self.method.points.size
        lob = self.method.lobatto
        T = float(x[lay.node["T"][0]]) if lay.node["T"] is not None else float(problem.T)

        def full_tau(idx):
            out = np.zeros(idx.shape[:-1] + (n,))
            out[..., self.act] = x[idx]
            return out

        nodes = {k: x[lay.node[k]] for k in ("q", "qd", "a")}
        nodes["tau"] = full_tau(lay.node["tau"])
        pts = {}
        for key in ("q", "qd", "a", "tau"):
            v = np.zeros((N, m, n))
            node_v = nodes[key]
            if lob:
                v[:, 0] = node_v[:-1]
            v[:, m - 1] = node_v[1:]
            v[:, lay.interior] = full_tau(lay.inner["tau"]) if key == "tau" else x[lay.inner[key]]
            pts[key] = v
        return {
            "T": T,
            "h": T * self._frac,
            "t_nodes": T * self._t_frac,
            "q_nodes": nodes["q"],
            "qd_nodes": nodes["qd"],
            "q": pts["q"],
            "qd": pts["qd"],
            "qdd": pts["a"],
            "tau": pts["tau"],
        }


def _spec(rows: list) -> list:
    """(kind, equality, size, index) of each row block (kind, equality, expr[, index])."""
    return [(r[0], r[1], int(r[2].shape[0]), r[3] if len(r) > 3 else -1) for r in rows]


def structure_key(
    problem: Problem,
    method: Method,
    formulation: str,
    solver: str,
    options: dict | None,
    limit_points: tuple = (),
) -> tuple:
    """Cache key: everything that shapes the built NLP (hashable).

    The problem's :meth:`~ocp.Problem.structure`, the method's key (its mesh included), the
    formulation, the solver, the options (frozen into nested tuples) and the limit points.
    """

    def freeze(v: Any) -> Any:
        if isinstance(v, dict):
            return tuple(sorted((k, freeze(x)) for k, x in v.items()))
        if isinstance(v, (list, tuple)):
            return tuple(freeze(x) for x in v)
        return v

    return (
        problem.structure(),
        method.key(),
        formulation,
        solver,
        freeze(options or {}),
        tuple(limit_points),
    )


__all__ = ["FORMULATIONS", "SOLVERS", "Layout", "Transcription", "structure_key"]
