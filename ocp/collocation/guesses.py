"""Initial guesses of the NLP: the straight line between the boundary states (free entries
filled from the limits), or a user's trajectory checked and put on the method's points."""

from __future__ import annotations

from typing import Any

import numpy as np

from models.errors import InputError
from ocp.collocation.problem import Problem
from ocp.collocation.transcription import Transcription
from ocp.trajectory import Trajectory


def _fill_free(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Boundary positions with free entries filled for the initial guess."""
    lim = problem.limits
    lo, up = lim.q_lower, lim.q_upper
    both = np.isfinite(lo) & np.isfinite(up)
    mid = np.clip(0.0, lo, up)
    mid[both] = 0.5 * (lo[both] + up[both])
    q0 = np.array(problem.q0, dtype=float)
    qT = np.array(problem.qT, dtype=float)
    q0 = np.where(np.isnan(q0), np.where(np.isnan(qT), mid, qT), q0)
    qT = np.where(np.isnan(qT), q0, qT)
    return q0, qT


def _guess_values(
    problem: Problem, tr: Transcription, guess: Trajectory | None
) -> tuple[float, dict, dict]:
    """(T, nodes, points) of the initial guess (see Transcription.pack)."""
    dyn = problem.dyn
    pkw = {"p": problem.p} if dyn.n_p else {}
    N = tr.method.N
    c = tr.method.points
    m = c.size
    n = problem.n
    lo, hi = problem.T_bounds
    if guess is None:
        T = problem.T_guess
    else:
        T = float(np.clip(guess.duration, lo, hi)) if problem.free_T else problem.T
    t_nodes = T * tr.method.nodes
    t_pts = (t_nodes[:-1, None] + c[None, :] * (T * tr.method.mesh)[:, None]).reshape(-1)
    t_all = np.concatenate([t_nodes, t_pts])
    if guess is None:
        q0, qT = _fill_free(problem)
        s = (t_all / T)[:, None]
        q = q0 + (qT - q0) * s
        qd = np.broadcast_to((qT - q0) / T, q.shape).copy()
        qdd = np.zeros_like(q)
        tau = dyn.inverse_dynamics(q, qd, qdd, **pkw)
    else:
        r = guess.duration / T
        if guess.qd is None or guess.qdd is None:
            qd_g = guess.qd if guess.qd is not None else np.gradient(guess.q, guess.t, axis=0)
            qdd_g = guess.qdd if guess.qdd is not None else np.gradient(qd_g, guess.t, axis=0)
            guess = guess.replace(qd=qd_g, qdd=qdd_g, tau=None)
        tu, inv = np.unique(np.clip(t_all * r, 0.0, guess.duration), return_inverse=True)
        g = guess.sample(guess.t[0] + tu)
        q, qd, qdd = g.q[inv], g.qd[inv] * r, g.qdd[inv] * r * r
        if g.tau is not None and abs(r - 1.0) < 1e-12:
            tau = g.tau[inv]
        else:
            tau = dyn.inverse_dynamics(q, qd, qdd, **pkw)
    nn = N + 1
    nodes = {"q": q[:nn], "qd": qd[:nn], "qdd": qdd[:nn], "tau": tau[:nn]}
    points = {
        k: v[nn:].reshape(N, m, n) for k, v in (("q", q), ("qd", qd), ("qdd", qdd), ("tau", tau))
    }
    return T, nodes, points


def _check_guess(problem: Problem, guess: Any) -> Trajectory | None:
    """``guess`` when it can seed ``problem`` (None stays None); raise otherwise."""
    if guess is None:
        return None
    field = "solve: initial_guess"
    if not isinstance(guess, Trajectory):
        raise InputError(
            f"solve: initial_guess must be None or an ocp.Trajectory, got {type(guess).__name__}",
            field=field,
            value=guess,
            rule="must be None or an ocp.Trajectory",
        )
    if guess.q is None:
        raise InputError(
            "solve: initial_guess must have q", field=field, value=guess, rule="must have q"
        )
    if guess.n_dof != problem.n:
        raise InputError(
            f"solve: initial_guess has {guess.n_dof} joints, the problem {problem.n}",
            field=field,
            value=guess.n_dof,
            rule=f"must have {problem.n} joints",
        )
    if guess.n_samples < 2 or guess.duration <= 0:
        raise InputError(
            "solve: initial_guess must span a positive duration (>= 2 samples)",
            field=field,
            value=guess.duration,
            rule="must span a positive duration (>= 2 samples)",
        )
    return guess
