"""Excitation design: periodic Fourier-series trajectories (Swevers, Ganseman, Tükel,
De Schutter & Van Brussel, 1997) that make the base regressor well conditioned.

Joint j follows, with ω_f = 2π/T and H harmonics,

    q_j(t)  = q0_j + Σ_k [a_jk/(k ω_f) sin(k ω_f t) − b_jk/(k ω_f) cos(k ω_f t)]
    q̇_j(t)  = Σ_k [a_jk cos(k ω_f t) + b_jk sin(k ω_f t)]
    q̈_j(t)  = Σ_k k ω_f [−a_jk sin(k ω_f t) + b_jk cos(k ω_f t)],

periodic in T. Σ_k a_jk = 0 makes q̇ = 0 at t = 0 and, by periodicity, at t = T.

:func:`excitation` chooses (q0, a, b) by an NLP in CasADi/IPOPT: minimise
log‖A‖_F + log‖A⁻¹‖_F, A = Σ Y_bᵀ Y_b over a design grid (the Frobenius condition
number of the information matrix, a smooth stand-in for cond(W_b)² = κ(A)), subject to
the position, velocity and acceleration limits on the grid (linear in the coefficients).
The start is the best of several random trajectories within the limits
(:func:`random_excitation`). The result is checked at ``rate`` (1 kHz); where it exceeds a
bound between grid points, that bound is tightened by the excess and the NLP solved
again.
"""

from __future__ import annotations

from typing import Any

import casadi as cs
import numpy as np

from models.description import Limits
from models.dynamics import Dynamics
from models.errors import InputError
from models.identifiability import BaseParameters, base_parameters
from ocp.trajectory import Trajectory, provenance, uniform_times

#: IPOPT iterations per solve of the design NLP.
ITERATIONS = 150
#: The design cost is log ‖A^k‖_F^(1/k) + log ‖A^-k‖_F^(1/k) with k = 2^(power - 1), for
#: each power in turn (k = 2, then 16: as k grows the cost tends to log κ(A) = 2 log cond).
POWERS = (2, 5)


def _basis(t: np.ndarray, T: float, harmonics: int) -> tuple[np.ndarray, ...]:
    """(Bq, Bqd, Bqdd), each (M, 2H): q − q0 = Bq @ [a; b] per joint, and so on."""
    w = 2.0 * np.pi / T * np.arange(1, harmonics + 1)
    wt = np.outer(t, w)
    s, c = np.sin(wt), np.cos(wt)
    return (
        np.hstack([s / w, -c / w]),
        np.hstack([c, s]),
        np.hstack([-s * w, c * w]),
    )


def fourier_trajectory(
    q0: Any, a: Any, b: Any, T: float, *, rate: float = 1000.0, joint_names=None
) -> Trajectory:
    """Samples of the Fourier series of the module docstring.

    Parameters
    ----------
    q0 : (n,) offsets [rad or m]; a, b : (n, H) coefficients [rad/s or m/s].
    T : period [s]; rate : sampling rate [Hz] (the last sample is t = T).
    """
    q0 = np.asarray(q0, dtype=float).reshape(-1)
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    if a.shape != b.shape or a.shape[0] != q0.size:
        raise InputError.broken(
            "fourier_trajectory: a, b", (a.shape, b.shape), f"must both be ({q0.size}, H)"
        )
    t = uniform_times(T, rate)
    Bq, Bqd, Bqdd = _basis(t, T, a.shape[1])
    C = np.vstack([a.T, b.T])  # (2H, n)
    meta = {
        "source": "excitation",
        "period": T,
        "q0": q0.tolist(),
        "a": a.tolist(),
        "b": b.tolist(),
    }
    return Trajectory(t, q0 + Bq @ C, Bqd @ C, Bqdd @ C, joint_names=joint_names, meta=meta)


def _checked_limits(limits: Any, n: int) -> tuple[np.ndarray, ...]:
    if not isinstance(limits, Limits):
        raise InputError.broken(
            "excitation: limits", limits, "must be a models.Limits", got=type(limits).__name__
        )
    lo, up = np.asarray(limits.q_lower, float), np.asarray(limits.q_upper, float)
    v, acc = np.asarray(limits.velocity, float), np.asarray(limits.acceleration, float)
    for name, arr in (("velocity", v), ("acceleration", acc)):
        if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise InputError.broken(
                f"excitation: limits.{name}",
                arr.tolist() if arr.ndim else arr,
                f"must be finite and > 0 for every joint (e.g. limits.replace({name}="
                f"{2.0 if name == 'velocity' else 5.0}))",
            )
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    up = np.where(np.isfinite(up), up, np.pi)
    if np.any(up <= lo):
        raise InputError.broken("excitation: limits", (lo, up), "must have q_lower < q_upper")
    return lo, up, v, acc


def _scaled(q0, C, bounds, t, T, *, at_most: float = np.inf) -> np.ndarray:
    """C scaled per joint to the largest amplitude within the bounds on the grid t (by a
    factor of at most ``at_most``)."""
    lo, up, v, acc = bounds
    Bq, Bqd, Bqdd = _basis(t, T, C.shape[0] // 2)
    d, dv, da = Bq @ C, Bqd @ C, Bqdd @ C
    with np.errstate(divide="ignore"):
        s_pos = np.minimum(
            np.where(d.max(0) > 0, (up - q0) / d.max(0), np.inf),
            np.where(d.min(0) < 0, (lo - q0) / d.min(0), np.inf),
        )
        s = np.minimum.reduce([s_pos, v / np.abs(dv).max(0), acc / np.abs(da).max(0)])
    return C * np.minimum(s, at_most)[None, :]


def random_excitation(
    n: int, T: float, bounds, harmonics: int, rng: np.random.Generator, margin: float = 0.98
):
    """(q0, C (2H, n)): random coefficients with Σa = 0, q0 mid-range, each joint scaled to
    ``margin`` of the largest amplitude within the bounds (checked on 20 points per period of
    the highest harmonic, then at 1 kHz by the caller)."""
    lo, up, _, _ = bounds
    q0 = 0.5 * (lo + up)
    a = rng.normal(size=(harmonics, n))
    a -= a.mean(axis=0)  # Σ_k a_k = 0: q̇(0) = q̇(T) = 0
    b = rng.normal(size=(harmonics, n))
    C = np.vstack([a, b])
    t = np.linspace(0.0, T, 40 * harmonics + 1)
    return q0, margin * _scaled(q0, C, bounds, t, T)


def condition_number(
    dyn: Dynamics, traj: Trajectory, base: BaseParameters | None = None, *, samples: int = 1000
) -> float:
    """2-norm condition number of the base regressor stacked over ``samples`` evenly
    spaced samples of ``traj`` (which must hold q, q̇ and q̈)."""
    base = base_parameters(dyn) if base is None else base
    idx = np.unique(np.linspace(0, traj.n_samples - 1, samples).round().astype(int))
    Y = dyn.regressor(traj.q[idx], traj.qd[idx], traj.qdd[idx])
    return float(np.linalg.cond(base.regressor(Y).reshape(-1, base.rank)))


def _gram_function(dyn: Dynamics, base: BaseParameters, M: int) -> cs.Function:
    """(q, qd, qdd) each (n, M) -> Σ_m Y_bᵀ Y_b (r, r), one mapped CasADi call."""
    f = dyn.functions["regressor"]
    q, qd, qdd = (dyn.symbols[k] for k in ("q", "qd", "qdd"))
    Y = dyn.call("regressor", q, qd, qdd) if dyn.n_p else f(q, qd, qdd)
    Yb = Y[:, [int(i) for i in base.independent]]
    g = cs.Function("gram", [q, qd, qdd], [cs.mtimes(Yb.T, Yb)])
    return g.map(M, [False, False, False], [True])


def _log_power_norm(A: cs.MX, power: int) -> cs.MX:
    """log ‖A^k‖_F^(1/k), k = 2^(power − 1), by repeated squaring with each square
    normalised (no overflow): log s₀ + Σ_i log s_i / 2^i, s_i the Frobenius norms."""
    s = cs.sqrt(cs.sumsqr(A))
    out = cs.log(s)
    B = A / s
    for i in range(1, power):
        B = cs.mtimes(B, B)
        s = cs.sqrt(cs.sumsqr(B))
        out = out + cs.log(s) / 2**i
        B = B / s
    return out


def _solve(dyn, base, bounds, T, H, x0, grid_points, power):
    n = dyn.n_dof
    lo_s, up_s, v_s, acc_s = bounds
    t = np.linspace(0.0, T, grid_points, endpoint=False)
    Bq, Bqd, Bqdd = _basis(t, T, H)
    x = cs.MX.sym("x", n + 2 * H * n)
    q0 = x[:n]
    C = cs.reshape(x[n:], 2 * H, n)  # column-major: column j is joint j's [a; b]
    Q = cs.repmat(q0.T, grid_points, 1) + cs.mtimes(cs.DM(Bq), C)
    Qd = cs.mtimes(cs.DM(Bqd), C)
    Qdd = cs.mtimes(cs.DM(Bqdd), C)
    gram = _gram_function(dyn, base, grid_points)
    scale = float(np.trace(np.array(gram(*_grid_states(x0, n, H, Bq, Bqd, Bqdd)))))
    A = gram(Q.T, Qd.T, Qdd.T) / scale
    Ainv = cs.solve(A, cs.MX.eye(base.rank))
    f = _log_power_norm(A, power) + _log_power_norm(Ainv, power)
    # limits on the same grid (linear in x)
    tc = t
    Cq, Cqd, Cqdd = (cs.DM(B) for B in _basis(tc, T, H))
    Mc = tc.size
    Qc = cs.repmat(q0.T, Mc, 1) + cs.mtimes(Cq, C)
    Qcd, Qcdd = cs.mtimes(Cqd, C), cs.mtimes(Cqdd, C)

    def row(b):
        return cs.repmat(cs.DM(b).T, Mc, 1)

    g = cs.vertcat(
        cs.vec(Qc - row(lo_s)),
        cs.vec(row(up_s) - Qc),
        cs.vec(row(v_s) - Qcd),
        cs.vec(row(v_s) + Qcd),
        cs.vec(row(acc_s) - Qcdd),
        cs.vec(row(acc_s) + Qcdd),
        cs.sum1(C[:H, :]).T,  # Σ_k a_jk = 0
    )
    n_ineq = 6 * Mc * n
    solver = cs.nlpsol(
        "excitation",
        "ipopt",
        {"x": x, "f": f, "g": g},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.max_iter": ITERATIONS,
            "ipopt.tol": 1e-6,
        },
    )
    lbg = np.zeros(n_ineq + n)
    ubg = np.concatenate([np.full(n_ineq, np.inf), np.zeros(n)])
    sol = solver(x0=x0, lbg=lbg, ubg=ubg)
    return np.asarray(sol["x"]).reshape(-1), solver.stats()


def _grid_states(x0, n, H, Bq, Bqd, Bqdd):
    C = x0[n:].reshape(n, 2 * H).T
    return ((x0[:n] + Bq @ C).T, (Bqd @ C).T, (Bqdd @ C).T)


def _unpack(x, n, H):
    C = x[n:].reshape(n, 2 * H)  # row j: joint j's [a; b]
    return x[:n], C[:, :H], C[:, H:]


def excitation(
    dyn: Dynamics,
    *,
    T: float,
    limits: Limits,
    harmonics: int = 5,
    rate: float = 1000.0,
    starts: int = 8,
    grid_points: int | None = None,
    seed: int = 0,
    base: BaseParameters | None = None,
) -> Trajectory:
    """A periodic Fourier excitation that minimises the base regressor's condition number.

    Parameters
    ----------
    dyn : models.Dynamics
    T : float
        Period and duration [s].
    limits : models.Limits
        Position (±π where unbounded), velocity and acceleration bounds (the latter two
        must be finite), held at every sample at ``rate``.
    harmonics : int
        H, harmonics of 1/T [Hz] per joint.
    rate : float
        Sampling rate [Hz] of the result (and of the limit check).
    starts : int
        Random trajectories within the limits tried; the best one starts the NLP.
    grid_points : int, optional
        Points of the design grid (default 20 per period of the highest harmonic, ≥ 60).
    seed : int
        Of the random starts.
    base : models.BaseParameters, optional
        Default :func:`models.base_parameters` of ``dyn``.

    Returns
    -------
    ocp.Trajectory
        q, q̇, q̈ (n_samples, n) at ``rate`` over [0, T]; ``meta`` holds the coefficients
        (``q0``, ``a``, ``b``), ``condition_number`` (:func:`condition_number`, 1000
        samples), that of the best random start ``start_condition_number``, and the
        solver status.
    """
    if not isinstance(dyn, Dynamics):
        raise InputError.broken(
            "excitation: dyn", dyn, "must be a models.Dynamics", got=type(dyn).__name__
        )
    if not (isinstance(T, (int, float)) and not isinstance(T, bool) and np.isfinite(T) and T > 0):
        raise InputError.broken("excitation: T", T, "must be a number > 0 [s]")
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 1:
        raise InputError.broken("excitation: harmonics", harmonics, "must be an integer >= 1")
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or starts < 1:
        raise InputError.broken("excitation: starts", starts, "must be an integer >= 1")
    n = dyn.n_dof
    bounds = _checked_limits(limits, n)
    base = base_parameters(dyn) if base is None else base
    H = int(harmonics)
    M = int(grid_points) if grid_points is not None else max(60, 12 * H)
    rng = np.random.default_rng(seed)
    names = dyn.robot.joint_names
    best = None
    for _ in range(starts):
        q0, C = random_excitation(n, T, bounds, H, rng)
        tr = fourier_trajectory(q0, C[:H].T, C[H:].T, T, rate=min(rate, 200.0 * H / T))
        kappa = condition_number(dyn, tr, base, samples=M)
        if best is None or kappa < best[0]:
            best = (kappa, q0, C)
    _, q0, C = best
    x0 = np.concatenate([q0, C.T.reshape(-1)])
    for power in POWERS:  # continuation: smooth first, then nearer the condition number
        x0, stats = _solve(dyn, base, bounds, T, H, x0, M, power)
    x = x0
    q0s, a, b = _unpack(x, n, H)
    traj = fourier_trajectory(q0s, a, b, T, rate=rate, joint_names=names)
    excess = _excess(traj, bounds)
    if np.any(excess > 0):  # beyond a bound between grid points: shrink that joint a little
        C = np.vstack([a.T, b.T])
        C = _scaled(q0s, C, bounds, traj.t, T, at_most=1.0) * (1.0 - 1e-9)
        traj = fourier_trajectory(q0s, C[:H].T, C[H:].T, T, rate=rate, joint_names=names)
    kappa = condition_number(dyn, traj, base)
    meta = {
        **provenance("excitation", dyn.robot),
        **traj.meta,
        "condition_number": kappa,
        "start_condition_number": best[0],
        "solver": stats.get("return_status"),
        "iterations": stats.get("iter_count"),
    }
    return traj.replace(meta=meta)


def _excess(traj: Trajectory, bounds) -> np.ndarray:
    """(4, n) how far the samples go beyond q_lower, q_upper, velocity, acceleration."""
    lo, up, v, acc = bounds
    return np.maximum(
        np.array(
            [
                lo - traj.q.min(0),
                traj.q.max(0) - up,
                np.abs(traj.qd).max(0) - v,
                np.abs(traj.qdd).max(0) - acc,
            ]
        ),
        0.0,
    )


__all__ = ["condition_number", "excitation", "fourier_trajectory", "random_excitation"]
