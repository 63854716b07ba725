"""Dynamic parameter identification: weighted least squares on the base parameters, and a
physically consistent fit.

:func:`identify` stacks the base regressor Y_b (:func:`models.base_parameters`) over every
sample of the measured trajectories, τ = Y_b π_b + e, and solves

* **weighted least squares**: every row of joint j is multiplied by w_j. With
  ``weights=None`` the weights are 1/σ_j, σ_j the residual standard deviation of joint j
  after an ordinary least-squares fit (the usual two-step estimate, Gautier 1997). The
  covariance of π_b is σ̂² (AᵀA)⁻¹, A the weighted stacked base regressor and σ̂² the
  weighted residual variance (rows − r degrees of freedom); the standard errors are the
  square roots of its diagonal.
* **physically consistent fit** (``physically_consistent=True``): the least-squares cost,
  written ‖R(β π − π̂_b)‖²/σ̂² with R the triangular factor of A (so it is exactly the
  weighted residual cost up to a constant and costs nothing per sample), is minimised over
  full parameter vectors π in which every link is physically realisable: its 4×4
  pseudo-inertia J(π_i) = [[½tr(I)·1 − I, h], [hᵀ, m]] is positive definite (Wensing,
  Kim & Slotine, 2017), which implies m > 0, a positive-definite inertia about the centre
  of mass and its triangle inequalities; friction and armature are ≥ 0.

  Why an NLP through CasADi/IPOPT: the constraint is a linear matrix inequality, so the
  textbook form is a semidefinite program, but that needs an SDP solver this package does
  not depend on. Writing J = L Lᵀ, L lower triangular with a positive diagonal (the
  Cholesky factor; Rucker & Wensing, 2022, use exp of it), maps ten numbers per link one
  to one onto the realisable links, so the problem becomes a smooth, small (13·n
  variables, simple bounds only) NLP
  that IPOPT, already used for collocation, solves in milliseconds. It is not convex in θ;
  it starts from the least-squares fit nearest the prior, each link's pseudo-inertia
  made positive definite by clipping its eigenvalues.

  The fit only determines β π; among the realisable π with the same fit, the one nearest
  the prior (the model's parameters) in the unidentifiable directions is taken, by a small
  penalty ``PRIOR_WEIGHT``·‖Nᵀ(π − π₀)‖² (N the null space of β, SI units), which leaves the
  identifiable combinations untouched. When the least-squares estimate is already
  realisable, the constrained fit returns it (to the solver tolerance).

Without the constraint, the full vector is π₀ + β⁺(π̂_b − β π₀) (the prior, moved the
least to fit), which need not be realisable; :attr:`Identification.realisable` says.

Not identifiable from joint torques whatever the motion: the directions of
:attr:`models.BaseParameters.null_space`, e.g. the base link's parameters, a link's
mass apart from the combinations it regroups into (masses of the distal links appear
summed, scaled by the link lengths), and a payload's inertia apart from that of the link
that carries it. A point payload's mass *is* identifiable through those combinations;
:meth:`Identification.change_along` estimates it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as cs
import numpy as np

from models.dynamics import Dynamics
from models.errors import InputError
from models.identifiability import BaseParameters, base_parameters
from models.regressor import pseudo_inertia, robot_with_parameters
from ocp.identification.filtering import DEFAULT_ORDER, DEFAULT_WINDOW, differentiate
from ocp.trajectory import Trajectory
from ocp.verdict import Check, Verdict

#: Weight of the prior in the unidentifiable directions (module docstring), in the units
#: of the cost (χ², i.e. squared weighted residuals over σ̂²) per SI unit squared.
PRIOR_WEIGHT = 1e-4
#: IPOPT iterations of the consistent fit. On the UR5 the cost is within ~1e-2 of a χ²
#: unit of its end value after ~100 and then creeps along a flat valley of the Cholesky
#: parametrisation (IPOPT then reports Maximum_Iterations_Exceeded in ``solver``).
ITERATIONS = 300
#: Regressor rows evaluated per batched call.
CHUNK = 4000


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    base : models.BaseParameters
        The base parameters π_b = β π (names, β, the kept regressor columns).
    values : (r,)
        Identified π_b (SI units of each combination): the constrained fit when
        ``physically_consistent``, else the least-squares one.
    least_squares : (r,)
        The weighted least-squares π_b.
    standard_errors : (r,)
        Of the weighted least-squares estimate (module docstring).
    covariance : (r, r)
        Its covariance.
    parameters : (13·n,)
        A full π with β π = ``values`` (order of ``dyn.inertial_parameter_names``).
    residual_rms : (n,)
        RMS of measured minus predicted τ per joint on the data [N·m or N].
    condition_number : float
        2-norm condition number of the stacked (unweighted) base regressor.
    weights : (n,)
        The row weights w_j used [1/(N·m)].
    realisable : bool
        Every link of ``parameters`` has a positive-definite pseudo-inertia, and friction
        and armature are ≥ 0.
    physically_consistent : bool
        Whether the constrained fit was asked for.
    n_samples : int
        Samples used (after trimming the filter's edges).
    solver : dict
        IPOPT's ``status``, ``iterations`` and the fit's wall time ``seconds``.
    """

    dyn: Dynamics = field(repr=False)
    base: BaseParameters = field(repr=False)
    values: np.ndarray
    least_squares: np.ndarray
    standard_errors: np.ndarray
    covariance: np.ndarray = field(repr=False)
    parameters: np.ndarray = field(repr=False)
    residual_rms: np.ndarray
    condition_number: float
    weights: np.ndarray
    realisable: bool
    physically_consistent: bool
    n_samples: int
    solver: dict = field(default_factory=dict)

    @property
    def verdict(self) -> Verdict:
        """The named checks of the fit, as a solution's: ``realisable`` (the physically
        consistent fit's links have positive-definite pseudo-inertias) and ``converged``
        (IPOPT's status, when the consistent fit ran); a plain fit has neither."""
        checks = []
        if self.physically_consistent:
            checks.append(
                Check(
                    "realisable",
                    bool(self.realisable),
                    message="every link has a positive-definite pseudo-inertia and friction "
                    "and armature >= 0"
                    if self.realisable
                    else "a link of the fit is not physically realisable",
                )
            )
        status = self.solver.get("status")
        if status is not None:
            ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
            checks.append(
                Check(
                    "converged",
                    ok,
                    message=f"IPOPT: {status} after {self.solver.get('iterations')} iterations"
                    + ("" if ok else " (the fit may be short of its optimum)"),
                )
            )
        return Verdict(tuple(checks))

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the base parameters."""
        return self.base.names

    @property
    def robot(self):
        """A new :class:`models.Robot` with the identified links, friction and armature
        (``parameters``), ready for :func:`models.derive`. Raises InputError when they are
        not realisable (fit with ``physically_consistent=True``)."""
        name = f"{self.dyn.robot.name}_identified"
        return robot_with_parameters(self.dyn.robot, self.parameters, name=name)

    def predict(self, q: Any, qd: Any, qdd: Any) -> np.ndarray:
        """τ = Y_b π_b [N·m or N] of the identified model, (n,) or (N, n)."""
        Y = self.dyn.regressor(q, qd, qdd)
        return self.base.regressor(Y) @ self.values

    def change_along(self, directions: Any, reference: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """(a, standard errors), each (k,): the multiples of k changes of the full
        parameters (``directions``, (13·n,) or (13·n, k)) that best explain the identified
        π_b relative to ``reference`` (13·n,; default the model's parameters), by
        generalised least squares with the covariance Σ of the estimate:
        a = (UᵀΣ⁻¹U)⁻¹ UᵀΣ⁻¹ (π̂_b − β π_ref), U = β·directions.

        For a point payload, one direction is the parameters of 1 kg at the tool frame
        origin (``models.regressor.link_parameters``, last link); a is then its mass [kg].
        Give every other parameter that may have changed too (e.g. each friction
        coefficient) as a direction of its own, or its change biases the others.
        """
        n13 = self.parameters.size
        D = np.asarray(directions, dtype=float)
        D = D.reshape(-1, 1) if D.ndim == 1 else D
        if D.ndim != 2 or D.shape[0] != n13 or not np.all(np.isfinite(D)):
            raise InputError.broken(
                "change_along: directions", D.shape, f"must be ({n13},) or ({n13}, k), finite"
            )
        ref = self.dyn.inertial_parameters() if reference is None else reference
        ref = _vector("change_along: reference", ref, n13)
        U = self.base.combination @ D
        Si = np.linalg.pinv(self.covariance)
        F = U.T @ Si @ U
        if np.linalg.matrix_rank(F) < D.shape[1]:
            raise InputError.broken(
                "change_along: directions",
                "β·directions rank deficient",
                "must be identifiable (independent after β)",
            )
        Finv = np.linalg.inv(F)
        a = Finv @ U.T @ Si @ (self.values - self.base.combination @ ref)
        return a, np.sqrt(np.diag(Finv))


def _vector(field_name: str, value: Any, size: int) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError.not_numeric(field_name, value, show=False) from None
    if a.shape != (size,) or not np.all(np.isfinite(a)):
        raise InputError.broken(field_name, a.shape, f"must be {size} finite numbers")
    return a


def _trajectories(dyn: Dynamics, data: Any) -> list[Trajectory]:
    items = [data] if isinstance(data, Trajectory) else data
    if not isinstance(items, Sequence) or isinstance(items, (str, bytes)) or not items:
        raise InputError.broken(
            "identify: data", data, "must be an ocp.Trajectory or a non-empty list of them"
        )
    for k, tr in enumerate(items):
        where = f"identify: data[{k}]"
        if not isinstance(tr, Trajectory):
            raise InputError.broken(where, tr, "must be an ocp.Trajectory", got=type(tr).__name__)
        if tr.q is None or tr.tau is None:
            raise InputError.broken(
                where, "q or tau missing", "must hold measured q and tau", got="missing"
            )
        if tr.n_dof != dyn.n_dof:
            raise InputError.broken(
                where, tr.n_dof, f"must have {dyn.n_dof} joints like '{dyn.name}'"
            )
    return list(items)


def _samples(tr: Trajectory, window: float, order: int):
    """(q, qd, qdd, tau) of one trajectory; q̇, q̈ by :func:`differentiate` when absent (and
    τ then filtered by the same kernel)."""
    if tr.qd is not None and tr.qdd is not None:
        return tr.q, tr.qd, tr.qdd, tr.tau
    _, q, qd, qdd, tau = differentiate(tr.t, tr.q, window=window, order=order, also=tr.tau)
    return q, qd, qdd, tau


def _weights(weights: Any, n: int) -> np.ndarray | None:
    if weights is None:
        return None
    try:
        w = np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        raise InputError.not_numeric("identify: weights", weights, show=False) from None
    w = np.full(n, float(w)) if w.ndim == 0 else w.reshape(-1)
    if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise InputError.broken(
            "identify: weights", weights, f"must be {n} finite numbers > 0 (one per joint)"
        )
    return w


def _solve_wls(Yb: np.ndarray, tau: np.ndarray, w: np.ndarray):
    """(π_b, covariance, R, σ̂²) of the weighted problem; Yb (N, n, r), tau (N, n).

    One Householder QR of the augmented [A b] (R only, Q never formed): its last column
    holds Qᵀb and the residual norm."""
    N, n, r = Yb.shape
    Ab = np.empty((N * n, r + 1))
    Ab[:, :r] = (Yb * w[None, :, None]).reshape(N * n, r)
    Ab[:, r] = (tau * w[None, :]).reshape(N * n)
    Raug = np.linalg.qr(Ab, mode="r")
    R, z = Raug[:r, :r], Raug[:r, r]
    d = np.abs(np.diag(R)) if R.size else np.zeros(0)
    if R.shape[0] < r or d.size == 0 or d.min() <= 1e-12 * max(d.max(), 1e-300):
        weak = int(np.argmin(d)) if d.size else 0
        raise InputError(
            f"identify: data: the data do not excite the base parameters (the stacked "
            f"regressor of {N} samples has rank below {r}; weakest: base parameter {weak}): "
            "move every joint, e.g. along ocp.excitation(dyn, T=..., limits=...)",
            field="identify: data",
            value=f"{N} samples",
            rule=f"must excite all {r} base parameters",
        )
    x = np.linalg.solve(R, z)
    dof = max(N * n - r, 1)
    s2 = float(Raug[r, r] ** 2) / dof if Raug.shape[0] > r else 0.0
    Rinv = np.linalg.inv(R)
    return x, s2 * (Rinv @ Rinv.T), R, s2


def _cholesky_parameters(theta: cs.SX) -> list:
    """The ten parameters of J = L Lᵀ, L lower triangular with diagonal θ[0:4] (bounded
    below by ``_DIAGONAL_MIN`` > 0) and θ[4:10] below it."""
    L = cs.SX.zeros(4, 4)
    for k in range(4):
        L[k, k] = theta[k]
    for k, (i, j) in enumerate([(1, 0), (2, 0), (2, 1), (3, 0), (3, 1), (3, 2)]):
        L[i, j] = theta[4 + k]
    J = cs.mtimes(L, L.T)
    S, h, m = J[:3, :3], J[:3, 3], J[3, 3]
    tr = S[0, 0] + S[1, 1] + S[2, 2]
    return [
        m,
        h[0],
        h[1],
        h[2],
        tr - S[0, 0],
        -S[0, 1],
        tr - S[1, 1],
        -S[0, 2],
        -S[1, 2],
        tr - S[2, 2],
    ]


def _theta_of(p: np.ndarray) -> np.ndarray:
    """θ (10,) of one link's parameters, the eigenvalues of J clipped to ≥ 1e-6·‖J‖ (and
    1e-10) when it is not safely positive definite."""
    J = pseudo_inertia(p)
    lam, V = np.linalg.eigh(J)
    floor = max(1e-6 * float(np.abs(lam).max()), 1e-10)
    if lam.min() < floor:
        J = (V * np.maximum(lam, floor)) @ V.T
    L = np.linalg.cholesky(0.5 * (J + J.T))
    return np.array([*np.diag(L), L[1, 0], L[2, 0], L[2, 1], L[3, 0], L[3, 1], L[3, 2]])


#: Lower bound of the diagonal of L [√kg·m or √kg]: J ≻ 0 by a margin. A bound rather
#: than exp(θ) (Rucker & Wensing's form), because a fit that pushes a link to the boundary
#: of realisability would creep towards it geometrically in θ = log L_kk.
_DIAGONAL_MIN = 1e-6
_THETA_LOWER = np.array([_DIAGONAL_MIN] * 4 + [-np.inf] * 6)


def _consistent_fit(base: BaseParameters, x_ls, R, s2, prior, start) -> tuple[np.ndarray, dict]:
    n13 = prior.size
    n = n13 // 13
    theta = cs.SX.sym("theta", 10 * n)
    phi = cs.SX.sym("phi", 3 * n)
    pieces = []
    for i in range(n):
        pieces += _cholesky_parameters(theta[10 * i : 10 * i + 10])
    pi = cs.vertcat(*pieces, phi)
    e = cs.mtimes(cs.DM(R), cs.mtimes(cs.DM(base.combination), pi) - cs.DM(x_ls))
    Nt = cs.DM(base.null_space.T)
    f = cs.sumsqr(e) / s2 + PRIOR_WEIGHT * cs.sumsqr(cs.mtimes(Nt, pi - cs.DM(prior)))
    x = cs.vertcat(theta, phi)
    solver = cs.nlpsol(
        "consistent_fit",
        "ipopt",
        {"x": x, "f": f},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.tol": 1e-9,
            "ipopt.max_iter": ITERATIONS,
            # the cost is a χ²: a change of 1e-6 of it is nothing
            "ipopt.acceptable_tol": 1e-4,
            "ipopt.acceptable_obj_change_tol": 1e-6,
            "ipopt.acceptable_iter": 5,
        },
    )
    th0 = np.concatenate([_theta_of(start[10 * i : 10 * i + 10]) for i in range(n)])
    phi0 = np.maximum(start[10 * n :], 0.0)
    lbx = np.concatenate([np.tile(_THETA_LOWER, n), np.zeros(3 * n)])
    sol = solver(x0=np.concatenate([th0, phi0]), lbx=lbx)
    stats = solver.stats()
    value = np.asarray(cs.Function("pi", [x], [pi])(sol["x"])).reshape(-1)
    value[10 * n :] = np.maximum(value[10 * n :], 0.0)  # IPOPT's bound tolerance
    info = {"status": stats.get("return_status"), "iterations": stats.get("iter_count")}
    return value, info


def is_realisable(pi: np.ndarray) -> bool:
    """True if every link's pseudo-inertia in ``pi`` (13·n,) is positive definite and
    friction and armature are ≥ 0."""
    n = pi.size // 13
    links = all(
        np.linalg.eigvalsh(pseudo_inertia(pi[10 * i : 10 * i + 10])).min() > 0 for i in range(n)
    )
    return bool(links and np.all(pi[10 * n :] >= 0))


def identify(
    dyn: Dynamics,
    data: Trajectory | Sequence[Trajectory],
    *,
    weights: Any = None,
    physically_consistent: bool = True,
    base: BaseParameters | None = None,
    window: float = DEFAULT_WINDOW,
    order: int = DEFAULT_ORDER,
) -> Identification:
    """Identify the base parameters of ``dyn`` from measured motion and torque.

    Parameters
    ----------
    dyn : models.Dynamics
        The model: its kinematics and friction smoothing ε define the regressor; its
        inertial parameters are the prior for the unidentifiable directions and the start
        of the constrained fit.
    data : ocp.Trajectory or sequence of them
        Measured ``q`` (N, n) and ``tau`` (N, n) [N·m or N]. Where ``qd`` or ``qdd`` is
        missing, q is differentiated (and τ smoothed alike) by the zero-phase
        Savitzky-Golay filter of :func:`ocp.identification.filtering.differentiate`
        (``window`` [s], polynomial ``order``), which needs uniform sampling and drops
        ``window/2`` at each end.
    weights : None, float or (n,)
        Row weight per joint [1/(N·m)]; None: 1/σ_j from an ordinary least-squares pass.
    physically_consistent : bool
        Constrain every link to be realisable (module docstring); else plain WLS.
    base : models.BaseParameters, optional
        Default :func:`models.base_parameters` of ``dyn``.

    Returns
    -------
    Identification
    """
    if not isinstance(dyn, Dynamics):
        raise InputError.broken(
            "identify: dyn", dyn, "must be a models.Dynamics", got=type(dyn).__name__
        )
    if not isinstance(physically_consistent, bool):
        raise InputError.broken(
            "identify: physically_consistent", physically_consistent, "must be True or False"
        )
    if base is not None and not isinstance(base, BaseParameters):
        raise InputError.broken("identify: base", base, "must be a models.BaseParameters")
    trajectories = _trajectories(dyn, data)
    n = dyn.n_dof
    w_fixed = _weights(weights, n)
    t0 = time.perf_counter()
    base = base_parameters(dyn) if base is None else base
    Ybs, taus = [], []
    for tr in trajectories:
        q, qd, qdd, tau = _samples(tr, window, order)
        for k in range(0, q.shape[0], CHUNK):
            s = slice(k, k + CHUNK)
            Y = dyn.regressor(q[s], qd[s], qdd[s])
            Ybs.append(base.regressor(Y.reshape(-1, n, Y.shape[-1])))
        taus.append(tau)
    Yb = np.concatenate(Ybs)
    tau = np.concatenate(taus)
    x0, _, R1, _ = _solve_wls(Yb, tau, np.ones(n))  # unweighted: weights, condition
    if w_fixed is None:
        sigma = np.sqrt(np.mean((tau - Yb @ x0) ** 2, axis=0))
        w = 1.0 / np.maximum(sigma, 1e-12 * max(float(sigma.max()), 1e-300))
    else:
        w = w_fixed
    x_ls, cov, R, s2 = _solve_wls(Yb, tau, w)
    prior = dyn.inertial_parameters()
    beta = base.combination
    nearest = prior + np.linalg.pinv(beta) @ (x_ls - beta @ prior)  # fits, nearest the prior
    solver: dict = {}
    if physically_consistent:  # started from `nearest` made realisable
        pi, solver = _consistent_fit(base, x_ls, R, max(s2, 1e-300), prior, nearest)
        values = base.of(pi)
    else:
        pi = nearest
        values = x_ls
    residual = tau - Yb @ values
    solver["seconds"] = time.perf_counter() - t0
    return Identification(
        dyn=dyn,
        base=base,
        values=values,
        least_squares=x_ls,
        standard_errors=np.sqrt(np.diag(cov)),
        covariance=cov,
        parameters=pi,
        residual_rms=np.sqrt(np.mean(residual**2, axis=0)),
        condition_number=float(np.linalg.cond(R1)),  # = cond of the stacked Y_b
        weights=w,
        realisable=is_realisable(pi),
        physically_consistent=physically_consistent,
        n_samples=int(tau.shape[0]),
        solver=solver,
    )


__all__ = ["PRIOR_WEIGHT", "Identification", "identify", "is_realisable"]
