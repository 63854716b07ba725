"""Solving: ``ocp.solve(problem, method, ...) -> Solution`` (after scipy's ``solve_ivp``).

The NLP of a problem *structure* is built once and cached (per process, keyed by the
robot, the method, the formulation, the solver and what shapes the NLP; see
:meth:`ocp.Problem.structure`). Re-solving with other boundary states, horizon, limits,
weights or model parameters (:meth:`Solution.resolve`, parameter sweeps) reuses it.

A solve that fails (infeasible, not converged, ...) returns ``success=False`` with the
solver's status and a plain message; it never raises. Inputs that cannot form a problem
raise :class:`~models.errors.InputError` (a ValueError) before anything is built.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from models.errors import InputError
from models.validation import positive
from ocp.collocation.custom_terms import check_finite
from ocp.collocation.diagnosis import _message, diagnose
from ocp.collocation.guesses import _check_guess, _guess_values
from ocp.collocation.methods import CollocationPolynomial, HermiteSimpson, Method
from ocp.collocation.problem import Problem
from ocp.collocation.refinement import (
    DEFAULT_RATE,
    Assessment,
    Round,
    assess,
    default_intervals,
    merge_points,
    refine,
    verdict,
)
from ocp.collocation.transcription import FORMULATIONS, SOLVERS, Transcription, structure_key
from ocp.trajectory import Trajectory, joint_units_of, provenance
from ocp.verdict import Verdict

_CACHE: OrderedDict = OrderedDict()
CACHE_SIZE = 32
#: IPOPT's initial barrier parameter in refinement rounds (started from the last round's
#: solution): about half the iterations of the default 0.1. Round 0 of a solve or a
#: re-solve uses the given options, so that re-solves find their NLP in the cache.
WARM_MU_INIT = 1e-4


def clear_cache() -> None:
    """Forget every built NLP (they are rebuilt on the next solve)."""
    _CACHE.clear()


@dataclass(frozen=True)
class Verification:
    """Open-loop re-simulation of a solution and its dynamics residual between the nodes.

    Made by :meth:`Solution.verify`.

    Attributes
    ----------
    max_deviation : float
        max |q_sim − q_ocp| over the run [rad or m] (inf when the simulation failed).
    deviation : list of float, length n
        The same per joint [rad or m].
    max_velocity_deviation : float
        max |q̇_sim − q̇_ocp| [rad/s or m/s].
    residual : float
        max |ID(q, q̇, q̈) − τ| at the midpoints between collocation points, on the method's
        polynomials [N·m or N].
    residual_per_joint : list of float, length n
        The same per joint [N·m or N].
    kinematic_residual : float
        max |d/dt q(t) − q̇(t)| of the polynomials at those midpoints [rad/s or m/s].
    note : str
        Why a simulation stopped early, if one did ('' otherwise).
    tracking_error : float
        Closed-loop replay: max |q_r − q| [rad or m] when computed torque on the same
        model (Kp = 400 1/s², Kd = 40 1/s) tracks the solution, as :func:`ocp.track`
        tracks a table (NaN for a robot with passive joints, inf when it failed).
    tracking_error_per_joint : list of float, length n
        The same per joint.
    simulated : Trajectory or None
        (property) The open-loop simulated :class:`~ocp.Trajectory`.

    The open-loop deviation is information, not a verdict: open loop, an unstable arm
    drifts from any torque table however exact; the closed-loop replay is what a
    controller does with it.
    """

    max_deviation: float
    deviation: list
    max_velocity_deviation: float
    residual: float
    residual_per_joint: list
    kinematic_residual: float
    note: str = ""
    tracking_error: float = float("nan")
    tracking_error_per_joint: list = field(default_factory=list)
    _simulated: Any = field(default=None, repr=False, compare=False)

    @property
    def simulated(self) -> Trajectory | None:
        """The open-loop simulated trajectory (None when the simulation failed)."""
        return self._simulated


@dataclass(eq=False, repr=False, kw_only=True)
class Solution:
    """Result of :func:`solve` (true in a boolean context when the solve succeeded).

    Attributes
    ----------
    success : bool
        Whether the solver converged. Whether the *result* can be trusted is
        :attr:`verdict` ``.ok``: converged, dynamics residual within the tolerance, every
        limit held on the dense samples and, when T is free, T inside its bounds.
    verdict : ocp.verdict.Verdict
        The named checks (converged, residual, limits[, T at bound]) with their values,
        limits and messages; ``verdict.ok`` and ``verdict.status`` ("ok" or the failed
        checks' names).
    mesh_history : tuple of ocp.collocation.refinement.Round
        One record per solve of the refinement: intervals, residual, cost, iterations,
        time [s], limit points, violations.
    limit_points : tuple of (float, int)
        Where limits were imposed between the nodes: (time as a fraction of T, row of
        [q; q̇; q̈; jerk; τ_actuated]) pairs.
    refinement : dict
        tolerance, max_refinements and rate [Hz] of the solve.
    status : str
        The solver's return status (e.g. ``"Solve_Succeeded"``).
    message : str
        What happened, in plain words (with likely causes when the solve failed).
    cost : float
        Objective value at the returned point (NaN when there is none).
    iterations : int
        Solver iterations.
    stats : dict
        build_time [s] (0 when the NLP came from the cache), cached, solve_time [s],
        eval_time [s] (in function evaluations), solver_time [s] (inside the solver),
        n_variables, n_constraints, and the solver's own t_wall_* timings [s].
    trajectory : Trajectory or None
        :class:`~ocp.Trajectory` at the collocation points (t [s], q, q̇, q̈, τ, each (M, n);
        τ = 0 on passive joints) whose ``sample`` uses the method's polynomials
        (:class:`ocp.collocation.methods.CollocationPolynomial`); meta has model, method,
        cost, model_digest, source="ocp". Radau does not collocate t = 0: q̈ and τ there are
        the first interval's polynomials extrapolated (they may exceed the limits when the
        torque jumps, e.g. bang-bang). Also set for a failed solve (the last iterate), or
        None if the solver returned nothing usable.
    x : ndarray or None
        The NLP variable vector returned by the solver.
    problem, method, formulation, solver, options
        What was solved, and how.

    Examples
    --------
    >>> sol = ocp.solve(problem, ocp.Trapezoidal(N=50))
    >>> longer = sol.resolve(T=3.0)  # same NLP, no rebuild: longer.stats["cached"] is True
    >>> sol.verify().max_deviation  # open-loop re-simulation of the optimal torques [rad or m]
    """

    problem: Problem
    method: Method
    formulation: str
    solver: str
    options: dict
    success: bool
    status: str
    message: str
    cost: float
    iterations: int
    stats: dict
    trajectory: Trajectory | None
    x: np.ndarray | None = None
    mesh_history: tuple = ()
    limit_points: tuple = ()
    refinement: dict = field(default_factory=dict)
    verdict: Verdict = field(default_factory=Verdict)
    _assessment: Assessment | None = None
    _start: tuple | None = None

    def __post_init__(self) -> None:
        self.success = bool(self.success)
        self.mesh_history = tuple(self.mesh_history)
        self.limit_points = tuple(self.limit_points)

    def __repr__(self) -> str:
        return (
            f"Solution(success={self.success}, status={self.status!r}, cost={self.cost:.6g}, "
            f"iterations={self.iterations}, method={self.method!r}, formulation={self.formulation!r})"
        )

    def __bool__(self) -> bool:
        return self.success

    @property
    def residual(self) -> float:
        """Max relative dynamics residual on the dense samples (NaN when not measured; see
        :mod:`ocp.collocation.refinement`)."""
        return float("nan") if self._assessment is None else self._assessment.residual

    @property
    def peak_ratios(self) -> dict:
        """{"effort", "velocity"}: max over the limited joints of peak |τ| / effort limit
        and peak |q̇| / velocity limit on the dense samples (NaN when not measured or no
        joint is limited)."""
        if self._assessment is None:
            return {"effort": float("nan"), "velocity": float("nan")}
        return dict(self._assessment.ratios)

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> Path:
        """Write the solution to ``path`` (.npz, atomically): its trajectory with the
        method's own polynomials (so the loaded one samples exactly as this one), and the
        method and mesh, limit points, verdict, cost, status, message, iterations, stats,
        refinement settings and mesh history. :meth:`load` reads it back; re-solving from
        it is ``ocp.solve(problem, method=s.method, initial_guess=s.trajectory,
        limit_points=s.limit_points)`` (:meth:`warm_start`)."""
        if self.trajectory is None:
            raise InputError.broken(
                "Solution.save", "no trajectory", "needs a solution with a trajectory"
            )
        record = {
            "method": self.method.describe(),
            "formulation": self.formulation,
            "solver": self.solver,
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "cost": self.cost,
            "iterations": self.iterations,
            "stats": {k: v for k, v in self.stats.items() if isinstance(v, (int, float, str))},
            "limit_points": [list(p) for p in self.limit_points],
            "refinement": self.refinement,
            "verdict": self.verdict.as_dict(),
            "mesh_history": [dataclasses.asdict(r) for r in self.mesh_history],
        }
        meta = {**self.trajectory.meta, "solution": record}
        return self.trajectory.replace(meta=meta).save(path)

    @classmethod
    def load(cls, path: str | os.PathLike, problem: Problem | None = None) -> Solution:
        """The Solution :meth:`save` wrote. ``problem`` (the one it solved, or None) is
        needed only to re-solve; the trajectory samples exactly without it."""
        try:
            traj = Trajectory.load(path)
        except FileNotFoundError:
            raise InputError.broken(
                "Solution.load: path", str(path), "must be a file written by Solution.save"
            ) from None
        except InputError as e:  # a damaged or foreign file: say who read it
            raise InputError(
                str(e).replace("Trajectory.load", "Solution.load", 1),
                field=e.field.replace("Trajectory.load", "Solution.load", 1),
                value=e.value,
                rule=e.rule,
            ) from None
        record = traj.meta.get("solution")
        if not isinstance(record, dict):
            raise InputError.broken(
                "Solution.load: path", str(path), "must be a file written by Solution.save"
            )
        if problem is not None and not isinstance(problem, Problem):
            raise InputError.broken("Solution.load: problem", problem, "must be an ocp.Problem")
        from ocp.collocation.methods import method_from

        meta = {k: v for k, v in traj.meta.items() if k != "solution"}
        return cls(
            problem=problem,
            method=method_from(record["method"]),
            formulation=record["formulation"],
            solver=record["solver"],
            options={},
            success=record["success"],
            status=record["status"],
            message=record["message"],
            cost=float("nan") if record["cost"] is None else record["cost"],
            iterations=record["iterations"],
            stats=record["stats"],
            trajectory=traj.replace(meta=meta),
            mesh_history=[Round(**r) for r in record["mesh_history"]],
            limit_points=[tuple(p) for p in record["limit_points"]],
            refinement=record["refinement"],
            verdict=Verdict.from_dict(record["verdict"]),
        )

    def warm_start(self, problem: Problem | None = None, **kw: Any) -> Solution:
        """Solve ``problem`` (default: this solution's) again starting from this solution:
        its final mesh, limit points and trajectory as the initial guess. ``kw`` go to
        :func:`solve` (e.g. ``tolerance``)."""
        problem = problem if problem is not None else self.problem
        if problem is None:
            raise InputError.broken(
                "Solution.warm_start: problem", None, "must be given for a loaded solution"
            )
        kw = {
            "method": self.method,
            "formulation": self.formulation,
            "solver": self.solver,
            "initial_guess": self.trajectory,
            "limit_points": self.limit_points,
            **self.refinement,
            **kw,
        }
        return solve(problem, **kw)

    # ------------------------------------------------------------------ re-solve
    def resolve(
        self,
        *,
        initial_guess: Any = "auto",
        options: dict | None = None,
        mesh: str = "final",
        **changes: Any,
    ) -> Solution:
        """Solve again with some problem fields changed; the NLP is rebuilt only if the
        structure changed.

        The re-solve refines with this solution's tolerance, max_refinements and rate,
        starting from its final mesh and limit points (``mesh="final"``, the default: a
        sweep of re-solves then reuses that NLP) or from the mesh this solution started
        from (``mesh="initial"``: the result is then the same as a fresh solve's, whatever
        was solved before).

        Parameters
        ----------
        initial_guess : "auto", "previous", Trajectory or None
            ``"auto"`` (default) warm-starts from this solution when the boundary states
            are unchanged (sweeps over T, p, limits or weights) and uses the straight line
            otherwise, so a re-solve finds what a fresh solve finds; ``"previous"``, None
            (straight line) or a Trajectory force a choice.
        options : dict or None
            Solver options (this solution's when None).
        mesh : "final" or "initial"
            Where the refinement starts (see above).
        **changes
            Problem fields to change: q0, qT, qd0, qdT, T, p, limits, objective,
            constraints (see :class:`~ocp.Problem`).

        Returns
        -------
        Solution
        """
        problem = self.problem.replace(**changes)
        if mesh not in ("final", "initial"):
            raise InputError.broken("Solution.resolve: mesh", mesh, "must be 'final' or 'initial'")
        method, points = (
            (self.method, self.limit_points)
            if mesh == "final"
            else self._start or (self.method, ())
        )
        if isinstance(initial_guess, str):
            if initial_guess not in ("auto", "previous"):
                raise InputError.broken(
                    "Solution.resolve: initial_guess",
                    initial_guess,
                    "must be 'auto', 'previous', None or a Trajectory",
                )
            same = all(
                np.array_equal(getattr(problem, k), getattr(self.problem, k), equal_nan=True)
                for k in ("q0", "qT", "qd0", "qdT")
            )
            warm = self.success and self.trajectory is not None
            if initial_guess == "auto":
                warm = warm and same
            initial_guess = self.trajectory if warm else None
        return solve(
            problem,
            method=method,
            formulation=self.formulation,
            solver=self.solver,
            initial_guess=initial_guess,
            options=self.options if options is None else options,
            limit_points=points,
            **self.refinement,
        )

    # ------------------------------------------------------------------ checks
    def verify(self, *, method: str = "cvodes", points_per_interval: int = 50) -> Verification:
        """Re-simulate the optimal torques open loop and measure the residual between nodes.

        Parameters
        ----------
        method : str
            Integrator of :func:`ocp.simulate` (default ``"cvodes"``).
        points_per_interval : int
            Samples per mesh interval of the dense time grid (>= 1).

        Returns
        -------
        Verification
        """
        from ocp.simulation.integrators import SimulationError, simulate

        if self.trajectory is None:
            raise InputError.at(
                "Solution.verify",
                "this solution has no trajectory to verify",
                None,
                "must have a trajectory",
            )
        if (
            isinstance(points_per_interval, bool)
            or not isinstance(points_per_interval, (int, np.integer))
            or points_per_interval < 1
        ):
            raise InputError.broken(
                "Solution.verify: points_per_interval",
                points_per_interval,
                "must be an integer >= 1",
            )
        traj = self.trajectory
        poly = traj.interpolation
        dyn = self.problem.dyn
        pkw = {"p": self.problem.p} if dyn.n_p else {}
        t_dense = np.linspace(traj.t[0], traj.t[-1], self.method.N * int(points_per_interval) + 1)
        ref = poly(t_dense)
        torque = Trajectory(
            t_dense, tau=ref["tau"], joint_names=traj.joint_names, joint_units=traj.joint_units
        )
        note = ""
        try:
            sim = simulate(
                dyn,
                traj.q[0],
                traj.qd[0],
                t_dense,
                torque=torque,
                method=method,
                hold="linear",
                **pkw,
            )
            dev = np.max(np.abs(sim.q - ref["q"]), axis=0)
            vdev = float(np.max(np.abs(sim.qd - ref["qd"])))
        except SimulationError as e:
            sim = None
            dev = np.full(dyn.n_dof, np.inf)
            vdev = float("inf")
            note = f"simulation failed: {e}"
        track, note_cl = _closed_loop(self.problem, traj, t_dense, ref, method)
        note = "; ".join(x for x in (note, note_cl) if x)
        t_mid = 0.5 * (traj.t[:-1] + traj.t[1:])
        mid = poly(t_mid)
        r = dyn.inverse_dynamics(mid["q"], mid["qd"], mid["qdd"], **pkw) - mid["tau"]
        r_j = np.max(np.abs(r), axis=0)
        kin = float(np.max(np.abs(poly.position_rate(t_mid) - mid["qd"])))
        return Verification(
            max_deviation=float(np.max(dev)),
            deviation=[float(v) for v in dev],
            max_velocity_deviation=vdev,
            residual=float(np.max(r_j)),
            residual_per_joint=[float(v) for v in r_j],
            kinematic_residual=kin,
            note=note,
            tracking_error=float(np.max(track)),
            tracking_error_per_joint=[float(v) for v in track],
            _simulated=sim,
        )


def _closed_loop(problem: Problem, traj: Trajectory, t: np.ndarray, ref: dict, method: str):
    """((n,) max |q_r − q| of computed torque on the same model tracking ``ref`` at the
    times ``t``, note): NaN without full actuation, inf when the simulation fails."""
    from ocp.simulation.controllers import ComputedTorque
    from ocp.simulation.integrators import SimulationError, simulate

    n = problem.n
    if not np.all(problem.actuated):
        return np.full(n, np.nan), ""
    dyn = problem.dyn
    pkw = {"p": problem.p} if dyn.n_p else {}
    reference = Trajectory(
        t,
        ref["q"],
        ref["qd"],
        ref["qdd"],
        joint_names=traj.joint_names,
        joint_units=traj.joint_units,
    )
    law = ComputedTorque(400.0, 40.0, model=dyn, **pkw)
    try:
        sim = simulate(
            dyn,
            ref["q"][0],
            ref["qd"][0],
            t,
            controller=law,
            reference=reference,
            method=method,
            **pkw,
        )
    except SimulationError as e:
        return np.full(n, np.inf), f"closed-loop replay failed: {e}"
    return np.max(np.abs(sim.q - ref["q"]), axis=0), ""


# ---------------------------------------------------------------------- helpers
def _check_options(options, solver: str) -> dict:
    """Solver options as given, with CasADi's ``"ipopt."``/``"fatrop."`` prefix removed."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise InputError.wrong_type("solve: options", options, "a dict of solver options")
    out = {}
    for k, v in options.items():
        if not isinstance(k, str):
            raise InputError(
                f"solve: option names must be strings, got {k!r}",
                field="solve: options",
                value=k,
                rule="option names must be strings",
            )
        out[k.removeprefix(f"{solver}.")] = v
    return out


def _option_error(solver: str, options: dict, error: RuntimeError) -> InputError | None:
    """An InputError when ``error`` is the solver rejecting an option, else None."""
    text = str(error)
    if "option" not in text.lower() and "type mismatch" not in text:
        return None
    first = text.strip().splitlines()[-1]
    return InputError(
        f"solve: the {solver} solver rejects options={options!r}: {first}",
        field="solve: options",
        value=options,
        rule=f"must be options the {solver} solver accepts",
    )


def _trajectory(problem: Problem, tr: Transcription, vals: dict, meta: dict) -> Trajectory:
    """The solution at the collocation points, sampled by the method's polynomials."""
    method = tr.method
    N, m = method.N, method.points.size
    h, t_nodes = vals["h"], vals["t_nodes"]
    c = method.points
    if method.lobatto:
        kk, jj = np.meshgrid(np.arange(N), np.arange(m - 1), indexing="ij")
        kk = np.append(kk.reshape(-1), N - 1)
        jj = np.append(jj.reshape(-1), m - 1)
        head = {}
    else:
        kk, jj = np.meshgrid(np.arange(N), np.arange(m), indexing="ij")
        kk, jj = kk.reshape(-1), jj.reshape(-1)
        ell0 = method.basis([0.0])[0]
        head = {
            "q": vals["q_nodes"][0],
            "qd": vals["qd_nodes"][0],
            "qdd": ell0 @ vals["qdd"][0],
            "tau": ell0 @ vals["tau"][0],
        }
    t = t_nodes[kk] + c[jj] * h[kk]
    arrays = {k: vals[k][kk, jj] for k in ("q", "qd", "qdd", "tau")}
    if head:
        t = np.concatenate([[0.0], t])
        arrays = {k: np.vstack([head[k][None, :], arrays[k]]) for k in arrays}
    poly = CollocationPolynomial(
        method, t_nodes, vals["q_nodes"], vals["qd_nodes"], vals["qd"], vals["qdd"], vals["tau"]
    )
    robot = problem.robot
    return Trajectory(
        t,
        arrays["q"],
        arrays["qd"],
        arrays["qdd"],
        arrays["tau"],
        joint_names=robot.joint_names,
        joint_units=joint_units_of(robot),
        interpolation=poly,
        meta=meta,
    )


def _stats_timings(st: dict) -> tuple[float, dict]:
    """(time in NLP function evaluations [s], the solver's t_wall_* timings)."""
    raw = {k: float(v) for k, v in st.items() if k.startswith("t_wall_")}
    return sum(v for k, v in raw.items() if k.startswith("t_wall_nlp_")), raw


# ---------------------------------------------------------------------- solve
def solve(
    problem: Problem,
    method: Method | None = None,
    *,
    formulation: str = "inverse",
    solver: str = "ipopt",
    initial_guess: Trajectory | None = None,
    options: dict | None = None,
    tolerance: float = 1e-3,
    max_refinements: int = 8,
    rate: float | None = None,
    limit_points: Any = (),
    progress: Callable[[Round], None] | None = None,
) -> Solution:
    """Transcribe ``problem`` by direct collocation and solve it, refining the mesh until
    the result holds between the nodes.

    Parameters
    ----------
    problem : Problem
        The :class:`ocp.Problem` to solve.
    method : Method or None
        :class:`ocp.Trapezoidal`, :class:`ocp.HermiteSimpson` or :class:`ocp.Radau`, the
        starting mesh. Default: Hermite-Simpson on ⌈12.5·T⌉ intervals (10 to 400; 25 for
        T = 2 s; T the guess when it is free).
    formulation : str
        ``"inverse"`` (default; τ = ID(q, q̇, q̈) with q̈ a variable) or ``"forward"``
        (q̈ = FD(q, q̇, τ)).
    solver : str
        ``"ipopt"`` (default; MUMPS, print_level 0, max_iter 1000) or ``"fatrop"``
        (structure-exploiting Riccati interior point, ``structure_detection="auto"`` on the
        stage-wise layout; every method and formulation works). Both ship with CasADi.
        fatrop needs linearly independent equality constraints (a waypoint that repeats a
        boundary value, say, makes it fail where IPOPT copes).
    initial_guess : Trajectory or None
        None (straight line from q0 to qT, τ = ID(q, q̇, 0)) or a Trajectory (e.g. a ruckig
        reference or a previous solution), time-scaled to the horizon.
    options : dict or None
        Solver options, e.g. ``{"max_iter": 200, "tol": 1e-8}`` (IPOPT or fatrop names;
        CasADi's ``"ipopt.max_iter"`` spelling works too); part of the cache key.
    tolerance : float
        Max dynamics residual |τ − ID(q, q̇, q̈)| between the nodes, relative to each
        joint's effort limit (its peak |τ| when unlimited), on the dense samples of the
        method's polynomials (see :mod:`ocp.collocation.refinement`). Default 1e-3.
    max_refinements : int
        Re-solves allowed (default 8; 0 solves once on the given mesh). Each refinement
        splits the intervals whose residual exceeds ``tolerance`` and imposes the limits
        at the samples that broke them, warm-started from the last round.
    rate : float or None
        Rate [Hz] of the dense samples on which limits must hold and the residual is
        measured (default 1000, what a controller runs).
    limit_points : sequence of (float, int)
        Where limits are imposed between the nodes from the start: (time as a fraction
        of T, row of [q; q̇; q̈; jerk; τ_actuated]) pairs, e.g. a previous solution's
        ``limit_points``.
    progress : callable or None
        Called with each round's :class:`~ocp.collocation.refinement.Round` as soon as it
        is solved and assessed (a long solve can report as it goes).

    Returns
    -------
    Solution
        ``success=False`` with a message when the solver fails; it never raises for that.
        ``verdict.ok`` says whether the result held every check.

    Raises
    ------
    models.errors.InputError
        For inputs that cannot be solved (a wrong type, an unknown formulation or solver,
        an option the solver rejects), before anything is solved.

    Examples
    --------
    >>> problem = ocp.Problem(models.derive(models.planar_2r()), T=2.0, q0=[0, 0], qT=[1, 0.5])
    >>> sol = ocp.solve(problem, ocp.HermiteSimpson(N=40), solver="fatrop")
    >>> sol.success, sol.trajectory.q.shape
    (True, (81, 2))
    """
    method = _check_solve_inputs(problem, method, formulation, solver)
    guess = _check_guess(problem, initial_guess)
    options = _check_options(options, solver)
    plan = _check_refinement(problem, tolerance, max_refinements, rate, limit_points)
    common = dict(problem=problem, formulation=formulation, solver=solver, options=options)
    points = plan["limit_points"]
    start = (method, points)
    history: list[Round] = []
    t_start = time.perf_counter()
    last = None  # (solution, assessment, points) of the last converged round
    while True:
        t_round = time.perf_counter()
        sol = _solve_on(common, method, points, guess, warm=bool(history))
        found = None
        if sol.success and sol.trajectory is not None:
            found = assess(problem, sol.trajectory, plan["rate"])
        history.append(_round(sol, found, points, time.perf_counter() - t_round))
        if progress is not None:
            progress(history[-1])
        if found is None and last is not None:
            # a refinement round that does not converge: keep the last converged round
            failed = sol
            sol, found, points = last
            sol.message += (
                f" (refinement round {len(history) - 1} on {failed.method.N} intervals "
                f"did not converge: {failed.status}; this is the round before it)"
            )
            break
        if found is None or len(history) > plan["max_refinements"]:
            break
        last = (sol, found, points)
        finer = refine(method, found, plan["tolerance"], plan["rate"])
        if finer is None and not found.violations:
            break
        more = merge_points(points, found.new_points) if found.violations else points
        if finer is None and more == points:
            break  # nothing left to change: the verdict says what still fails
        method, points, guess = finer or method, more, sol.trajectory
    sol.stats["total_time"] = time.perf_counter() - t_start
    sol.stats["refinements"] = len(history) - 1
    sol.mesh_history = tuple(history)
    sol.limit_points = points
    sol.refinement = {k: plan[k] for k in ("tolerance", "max_refinements", "rate")}
    sol._assessment = found
    sol._start = start
    T = sol.trajectory.duration if sol.trajectory is not None else float("nan")
    sol.verdict = verdict(
        problem, sol.success, sol.message, found, plan["tolerance"], len(history) - 1, T
    )
    return sol


def _round(sol: Solution, found: Assessment | None, points: tuple, seconds: float) -> Round:
    """The :class:`Round` record of one solve of the refinement."""
    return Round(
        intervals=sol.method.N,
        residual=float("nan") if found is None else found.residual,
        cost=sol.cost,
        iterations=sol.iterations,
        time=seconds,
        limit_points=len(points),
        violations=0 if found is None else len(found.violations),
        success=sol.success,
        cached=bool(sol.stats.get("cached", False)),
    )


def _check_refinement(
    problem: Problem, tolerance: Any, max_refinements: Any, rate: Any, limit_points: Any
) -> dict:
    """The refinement settings of :func:`solve`, checked."""
    tol = positive("solve: tolerance", tolerance)
    if (
        isinstance(max_refinements, bool)
        or not isinstance(max_refinements, (int, np.integer))
        or max_refinements < 0
    ):
        raise InputError.broken(
            "solve: max_refinements", max_refinements, "must be an integer >= 0"
        )
    rate = DEFAULT_RATE if rate is None else positive("solve: rate", rate)
    rule = "must be (fraction of T in [0, 1], row) pairs, e.g. a solution's limit_points"
    try:
        pts = [(float(f), int(r)) for f, r in limit_points]
    except (TypeError, ValueError):
        raise InputError.broken("solve: limit_points", limit_points, rule) from None
    rows = 4 * problem.n + int(np.count_nonzero(problem.actuated))
    rows += sum(tr.size for tr in problem.path_terms)
    if not all(0.0 <= f <= 1.0 and 0 <= r < rows for f, r in pts):
        raise InputError.broken("solve: limit_points", limit_points, rule)
    return {
        "tolerance": tol,
        "max_refinements": int(max_refinements),
        "rate": float(rate),
        "limit_points": merge_points((), pts),
    }


def _solve_on(
    common: dict, method: Method, points: tuple, guess: Trajectory | None, warm: bool = False
) -> Solution:
    """One solve of the problem on ``method``'s mesh with limits at ``points``; ``warm``:
    a refinement round, started from the last round's solution."""
    problem, formulation = common["problem"], common["formulation"]
    solver, options = common["solver"], common["options"]
    common = {**common, "method": method}
    if warm and solver == "ipopt" and "mu_init" not in options:
        options = {**options, "mu_init": WARM_MU_INIT}
    key = structure_key(problem, method, formulation, solver, options, points)
    tr, cached, build_error = _transcription(
        key, problem, method, formulation, solver, options, points
    )
    if tr is None:
        return _failed(
            common,
            "build_failed",
            f"could not build the {solver} NLP for this problem: {build_error}",
            {"build_time": 0.0, "cached": False},
        )
    build_time = 0.0 if cached else tr.build_time
    x0, bounds, par = _initial_guess(problem, tr, guess, check=not warm)
    res, solver_error, solve_time = _run_solver(tr, key, x0, par, bounds, solver, options)
    if res is None:
        return _failed(
            common,
            "solver_error",
            f"the {solver} solver stopped with an error: {solver_error}",
            {"build_time": build_time, "cached": cached, "solve_time": solve_time},
        )
    status, success, iterations, stats = _solver_stats(tr, build_time, cached, solve_time)
    return _solution_of(common, tr, res, status, success, iterations, stats)


def _check_solve_inputs(problem: Any, method: Any, formulation: Any, solver: Any) -> Method:
    """The method to use (HermiteSimpson(N=25) by default); raise on a wrong input."""
    if not isinstance(problem, Problem):
        raise InputError.broken(
            "solve: problem", problem, "must be an ocp.Problem", got=type(problem).__name__
        )
    if method is None:
        method = HermiteSimpson(N=default_intervals(problem.T_guess))
    if not isinstance(method, Method):
        raise InputError.broken(
            "solve: method",
            method,
            "must be ocp.Trapezoidal(N), ocp.HermiteSimpson(N) or ocp.Radau(N, degree)",
        )
    if formulation not in FORMULATIONS:
        raise InputError.broken("solve: formulation", formulation, f"must be one of {FORMULATIONS}")
    if solver not in SOLVERS:
        raise InputError.broken("solve: solver", solver, f"must be one of {SOLVERS}")
    return method


def _failed(common: dict, status: str, message: str, stats: dict) -> Solution:
    """A Solution of a solve that produced no iterate (build or solver error)."""
    return Solution(
        **common,
        success=False,
        status=status,
        message=message,
        cost=float("nan"),
        iterations=0,
        stats=stats,
        trajectory=None,
    )


def _transcription(
    key: tuple,
    problem: Problem,
    method: Method,
    formulation: str,
    solver: str,
    options: dict,
    points: tuple = (),
) -> tuple[Transcription | None, bool, str]:
    """(transcription, cached, error): the cached NLP of ``key`` or a new one (None and the
    error's last line when CasADi cannot build it). Raises when an option is rejected."""
    tr = _CACHE.get(key)
    if tr is not None:
        _CACHE.move_to_end(key)
        return tr, True, ""
    try:
        tr = Transcription(problem, method, formulation, solver, options, points)
    except RuntimeError as e:
        bad = _option_error(solver, options, e)
        if bad is not None:
            raise bad from None
        first = str(e).strip().splitlines()[-1] if str(e).strip() else type(e).__name__
        return None, False, first
    _CACHE[key] = tr
    if len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return tr, False, ""


def _initial_guess(
    problem: Problem, tr: Transcription, guess: Trajectory | None, check: bool = False
) -> tuple[np.ndarray, dict, np.ndarray]:
    """(x0, bounds, parameters): the initial guess clipped to the bounds
    {lbx, ubx, lbg, ubg} of ``problem``, and its NLP parameter vector. ``check``: raise an
    InputError when a path constraint or custom objective is not finite at the guess."""
    T_g, nodes, points = _guess_values(problem, tr, guess)
    terms = [*problem.path_terms, *(t for _, t in problem.custom_objectives)]
    if check and terms:
        n, c = problem.n, tr.method.points
        t_nodes = T_g * tr.method.nodes
        t_pts = t_nodes[:-1, None] + c[None, :] * (T_g * tr.method.mesh)[:, None]
        t = np.concatenate([t_nodes, t_pts.reshape(-1)])
        at = {k: np.vstack([nodes[k], points[k].reshape(-1, n)]) for k in ("q", "qd", "qdd")}
        tau = np.vstack([nodes["tau"], points["tau"].reshape(-1, n)])
        check_finite(terms, t, at["q"], at["qd"], at["qdd"], tau)
    x0 = tr.pack(T_g, nodes, points)
    lbx, ubx, lbg, ubg = tr.bounds(problem)
    x0 = np.clip(x0, lbx, ubx)
    par = tr.parameters(problem)
    return x0, {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}, par


def _run_solver(
    tr: Transcription,
    key: tuple,
    x0: np.ndarray,
    par: np.ndarray,
    bounds: dict,
    solver: str,
    options: dict,
) -> tuple[dict | None, str, float]:
    """(result, error, solve_time [s]): the solver's result, or None and the last line of
    its error. An option the solver rejects drops the NLP from the cache and raises."""
    t0 = time.perf_counter()
    try:
        res = tr.solver(x0=x0, p=par, **bounds)
    except RuntimeError as e:
        bad = _option_error(solver, options, e)
        if bad is not None:
            _CACHE.pop(key, None)
            raise bad from None
        msg = str(e).strip().splitlines()[-1] if str(e).strip() else "solver error"
        return None, msg, time.perf_counter() - t0
    return res, "", time.perf_counter() - t0


def _solver_stats(
    tr: Transcription, build_time: float, cached: bool, solve_time: float
) -> tuple[str, bool, int, dict]:
    """(status, success, iterations, stats) from the solver's own statistics."""
    st = tr.solver.stats()
    status = st.get("return_status", "unknown")
    if not isinstance(status, str):
        flag = (st.get("fatrop") or {}).get("return_flag", status)
        status = f"{st.get('unified_return_status', 'unknown')} (return flag {flag})"
    success = bool(st.get("success", False))
    iterations = int(st.get("iter_count", 0))
    ev, raw = _stats_timings(st)
    stats = {
        "build_time": build_time,
        "cached": cached,
        "solve_time": solve_time,
        "eval_time": ev,
        "solver_time": max(solve_time - ev, 0.0),
        "n_variables": int(tr.layout.nx),
        "n_constraints": int(tr.layout.ng),
        **raw,
    }
    return status, success, iterations, stats


def _solution_of(
    common: dict,
    tr: Transcription,
    res: dict,
    status: str,
    success: bool,
    iterations: int,
    stats: dict,
) -> Solution:
    """The Solution of a finished solve: cost, message and the trajectory of the iterate
    (None when the iterate is not finite or forms no trajectory)."""
    problem, method = common["problem"], common["method"]
    x = np.array(res["x"]).reshape(-1)
    cost = float(res["f"])
    traj = None
    if np.all(np.isfinite(x)):
        vals = tr.unpack(x, problem)
        meta = provenance(
            "ocp",
            problem.robot,
            method=method.name,
            N=method.N,
            **({"degree": method.degree} if hasattr(method, "degree") else {}),
            formulation=common["formulation"],
            solver=common["solver"],
            cost=cost,
            success=success,
            status=status,
            T=vals["T"],
            limits=problem.limits.as_dict(),
        )
        try:
            traj = _trajectory(problem, tr, vals, meta)
        except ValueError:
            traj = None
    return Solution(
        **common,
        success=success,
        status=status,
        message=_message(problem, common["solver"], status, success, iterations),
        cost=cost,
        iterations=iterations,
        stats=stats,
        trajectory=traj,
        x=x,
    )


__all__ = ["CACHE_SIZE", "Solution", "Verification", "clear_cache", "diagnose", "solve"]
