"""Base parameters: the combinations of the inertial parameters that τ can reveal.

τ = Y π, but Y (n, 13·n) is rank deficient: some parameters never move τ (the base link's
mass, a link's inertia about axes its joint never turns), and others only in fixed linear
combinations (a link's mass regroups into its parent's parameters). :func:`base_parameters`
finds them numerically (Gautier & Khalil, 1990; Gautier, 1991): Y is stacked over random
states into W (N·n, 13·n) and factorised by a QR decomposition.

* The rank r is decided by Householder QR with column pivoting (Businger & Golub): |R_kk|
  > tol with ``tol = max(N·n, 13·n)·eps·|R_00|`` (the usual numerical-rank tolerance, eps
  the float64 epsilon). On the robots tested, the gap is 14 decades wide (|R_kk|/|R_00| ≥
  3e-2 before it, ≤ 5e-16 after).
* The independent columns are then chosen in the order of
  :attr:`models.Dynamics.inertial_parameter_names` (base link first): a column is kept if
  its part orthogonal to the kept ones exceeds the same tolerance. Dependent parameters
  regroup onto the kept ones, i.e. onto the parent links, as in Khalil's closed-form rules.
  The count always equals the pivoted rank (checked).
* With W = [W₁ W₂] (kept, dependent columns) and W₂ = W₁ K, the base parameters are
  π_b = π₁ + K π₂ = β π, and τ = Y₁ π_b. Entries of K below 1e-12 are set to 0 (round-off;
  K has units such as m or m², so this is far below any physical scale).

Directions of π in the null space of β (unidentifiable) do not change τ for any motion;
they are reported by :attr:`BaseParameters.null_space`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.dynamics import Dynamics
from models.errors import InputError

#: Entries of the regrouping matrix K with |K_ij| at or below this are exact zeros.
K_ZERO = 1e-12


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters π_b = β π of one model (see the module docstring).

    Attributes
    ----------
    independent : (r,) int
        Columns of the regressor kept (indices into ``inertial_parameter_names``).
    combination : (r, 13·n)
        β, so that π_b = β π and Y π = Y[:, independent] π_b for every state.
    names : tuple of r str
        Readable names, e.g. ``"link1.Izz + 0.0196·link2.m + link2.Iyy"`` (coefficient 1
        shown without a factor; coefficients in SI).
    rank : int
        r, the numerical rank of the stacked regressor.
    tolerance : float
        The |R_kk| threshold used (module docstring).
    singular_values : (13·n,)
        Of the stacked regressor, for inspection (descending).
    """

    independent: np.ndarray
    combination: np.ndarray
    names: tuple[str, ...]
    rank: int
    tolerance: float
    singular_values: np.ndarray

    @property
    def null_space(self) -> np.ndarray:
        """(13·n, 13·n − r) orthonormal basis of π's unidentifiable directions (β N = 0)."""
        _, s, vt = np.linalg.svd(self.combination)
        return vt[self.rank :].T.copy()

    def of(self, pi: np.ndarray) -> np.ndarray:
        """π_b (r,) or (..., r) of full parameter vectors π (13·n,) or (..., 13·n)."""
        return np.asarray(pi, dtype=float) @ self.combination.T

    def regressor(self, Y: np.ndarray) -> np.ndarray:
        """The base regressor Y[..., independent] of a full regressor (..., n, 13·n)."""
        return np.asarray(Y)[..., self.independent]


def pivoted_qr_diagonal(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|diag R| and the column order of a Householder QR with column pivoting of ``W``.

    Businger-Golub: at each step the remaining column of largest norm is moved forward.
    Returns (|R_kk| for k < min(W.shape), permutation).
    """
    A = np.array(W, dtype=float)
    rows, cols = A.shape
    perm = np.arange(cols)
    diag = []
    for k in range(min(rows, cols)):
        norms = np.einsum("ij,ij->j", A[k:, k:], A[k:, k:])
        j = k + int(np.argmax(norms))
        if j != k:
            A[:, [k, j]] = A[:, [j, k]]
            perm[[k, j]] = perm[[j, k]]
        x = A[k:, k]
        alpha = np.linalg.norm(x)
        diag.append(alpha)
        if alpha == 0.0:
            break
        v = x.copy()
        v[0] += np.copysign(alpha, x[0])
        v /= np.linalg.norm(v)
        A[k:, k:] -= 2.0 * np.outer(v, v @ A[k:, k:])
    return np.array(diag), perm


def _ordered_selection(W: np.ndarray, tol: float) -> list[int]:
    """Columns of ``W``, in order, whose part orthogonal to the columns already kept has
    norm above ``tol`` (Householder reflections of the kept columns applied in turn)."""
    A = np.array(W, dtype=float)
    kept: list[int] = []
    vs: list[np.ndarray] = []
    for j in range(A.shape[1]):
        x = A[:, j].copy()
        for k, v in enumerate(vs):
            x[k:] -= 2.0 * v * (v @ x[k:])
        k = len(kept)
        alpha = np.linalg.norm(x[k:])
        if alpha <= tol or k >= A.shape[0]:
            continue
        v = x[k:].copy()
        v[0] += np.copysign(alpha, v[0])
        v /= np.linalg.norm(v)
        vs.append(v)
        kept.append(j)
    return kept


def _coefficient(c: float) -> str:
    return "" if abs(c - 1.0) < 1e-12 else f"{c:.6g}·"


def _names(combination: np.ndarray, names: tuple[str, ...], independent) -> tuple[str, ...]:
    out = []
    for row, i in zip(combination, independent):
        terms = [names[i]]
        for j in np.flatnonzero(row):
            if j == i:
                continue
            c = row[j]
            sign = " − " if c < 0 else " + "
            terms.append(f"{sign}{_coefficient(abs(c))}{names[j]}")
        out.append(terms[0] + "".join(terms[1:]))
    return tuple(out)


def base_parameters(
    dyn: Dynamics, *, n_states: int = 200, seed: int = 0, tol: float | None = None
) -> BaseParameters:
    """The base parameters of ``dyn`` (module docstring: method and tolerance).

    Parameters
    ----------
    dyn : models.Dynamics
    n_states : int
        Random states stacked (q uniform within the position limits, ±π where unlimited;
        q̇, q̈ uniform in ±2 rad/s, ±2 rad/s²; one batched regressor call).
    seed : int
        Of the random states.
    tol : float, optional
        Absolute |R_kk| threshold; default ``max(N·n, 13·n)·eps·|R_00|``.

    Returns
    -------
    BaseParameters

    Examples
    --------
    >>> bp = models.base_parameters(models.derive(models.planar_2r()))  # doctest: +SKIP
    >>> bp.names[:2]  # doctest: +SKIP
    """
    if not isinstance(dyn, Dynamics):
        raise InputError.broken(
            "base_parameters: dyn", dyn, "must be a models.Dynamics", got=type(dyn).__name__
        )
    if isinstance(n_states, bool) or not isinstance(n_states, (int, np.integer)) or n_states < 1:
        raise InputError.broken("base_parameters: n_states", n_states, "must be an integer >= 1")
    robot = dyn.robot
    n = robot.n_dof
    if n_states * n < 13 * n:
        raise InputError.broken(
            "base_parameters: n_states", n_states, "must be >= 13 (as many rows as parameters)"
        )
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.limits.q_lower, -np.pi)
    up = np.minimum(robot.limits.q_upper, np.pi)
    q = rng.uniform(lo, up, size=(n_states, n))
    qd = rng.uniform(-2.0, 2.0, size=(n_states, n))
    qdd = rng.uniform(-2.0, 2.0, size=(n_states, n))
    W = dyn.regressor(q, qd, qdd).reshape(n_states * n, 13 * n)
    diag, _ = pivoted_qr_diagonal(W)
    if tol is None:
        tol = max(W.shape) * np.finfo(float).eps * (diag[0] if diag.size else 0.0)
    elif not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol >= 0):
        raise InputError.broken("base_parameters: tol", tol, "must be a finite number >= 0")
    rank = int(np.count_nonzero(diag > tol))
    kept = _ordered_selection(W, tol)
    if len(kept) != rank:  # pragma: no cover - a tolerance inside a gap that is not there
        raise InputError(
            f"base_parameters: tolerance {tol:g} falls where the rank is ambiguous "
            f"(pivoted rank {rank}, ordered selection {len(kept)}); give tol explicitly",
            field="base_parameters: tol",
            value=tol,
            rule="must separate the |R_kk| of independent and dependent columns",
        )
    dep = [j for j in range(W.shape[1]) if j not in kept]
    W1, W2 = W[:, kept], W[:, dep]
    K = np.linalg.lstsq(W1, W2, rcond=None)[0] if dep else np.zeros((rank, 0))
    K[np.abs(K) <= K_ZERO] = 0.0
    beta = np.zeros((rank, W.shape[1]))
    beta[:, kept] = np.eye(rank)
    beta[:, dep] = K
    independent = np.array(kept, dtype=int)
    names = _names(beta, dyn.inertial_parameter_names, independent)
    return BaseParameters(
        independent=independent,
        combination=beta,
        names=names,
        rank=rank,
        tolerance=float(tol),
        singular_values=np.linalg.svd(W, compute_uv=False),
    )


__all__ = ["BaseParameters", "base_parameters", "pivoted_qr_diagonal"]
