"""Collocation methods: each one is its collocation points, from which its equations follow.

Every method collocates the second-order system q̈ = a on a mesh of N intervals of
lengths h_k = T·mesh_k (uniform, h = T/N, unless a method is given a ``mesh``; mesh
refinement makes graded ones). Inside interval k, with local time s = (t − t_k)/h ∈ [0, 1]
and collocation
points c_1..c_m, the accelerations a_i at the points define the polynomials

    q̇(s) = q̇_k + h Σ_i L̃_i(s) a_i,     q(s) = q_k + h Σ_i L̃_i(s) q̇_i,

where ℓ_i is the Lagrange basis on the points and L̃_i(s) = ∫_0^s ℓ_i. Evaluated at the
points this is the Butcher tableau A_ji = L̃_i(c_j) of the collocation method, and the
quadrature of the running cost uses the weights b_i = L̃_i(1):

* :class:`Trapezoidal`: points (0, 1), Lobatto IIIA with 2 stages:
  q̇_{k+1} = q̇_k + h/2 (a_k + a_{k+1}), q_{k+1} = q_k + h/2 (q̇_k + q̇_{k+1});
  trapezoidal quadrature.
* :class:`HermiteSimpson`: points (0, ½, 1), Lobatto IIIA with 3 stages, i.e. Simpson's
  rule for the interval and the cubic Hermite midpoint
  x_m = (x_k + x_{k+1})/2 + h/8 (ẋ_k − ẋ_{k+1}) (Kelly 2017, separated form); Simpson
  quadrature.
* :class:`Radau`: the ``degree`` Legendre-Gauss-Radau points in (0, 1] (the last one is
  s = 1), Radau IIA; Radau quadrature (exact for polynomials of degree 2·degree − 2).

Methods are small frozen value objects; the transcription (:mod:`ocp.collocation.transcription`) is
shared and asks a method only for ``points``, ``A``, ``b`` and its basis polynomials.
"""

from __future__ import annotations

import copy
from functools import cached_property
from typing import Any

import casadi as cs
import numpy as np
from numpy.polynomial import polynomial as P

from models.errors import InputError


def _check_mesh(cls: str, mesh: Any) -> np.ndarray:
    """``mesh`` as (N,) positive fractions summing to 1, or an InputError naming ``cls``."""
    try:
        v = np.asarray(mesh, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        v = np.array([np.nan])
    if v.size < 1 or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise InputError.broken(
            f"{cls}: mesh", mesh, "must be one or more positive finite interval lengths"
        )
    return v / v.sum()


def _check_N(cls: str, N: Any) -> int:
    """``N`` as an int >= 1, or an InputError naming ``cls``."""
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
        raise InputError(
            f"{cls}: N (number of mesh intervals) must be an integer >= 1, got {N!r}",
            field=f"{cls}: N",
            value=N,
            rule="must be an integer >= 1",
        )
    return int(N)


class Method:
    """Base class of the collocation methods (see the module docstring).

    Parameters
    ----------
    N : int or None
        Number of mesh intervals (>= 1; 25 when neither N nor mesh is given), each of
        length h = T/N [s] on the uniform mesh.
    mesh : array_like, shape (N,), or None
        Interval lengths of a non-uniform mesh, relative (normalised to fractions of T
        that sum to 1); e.g. what mesh refinement made (:attr:`ocp.Solution.method`).
        Part of the NLP structure.

    Examples
    --------
    >>> ocp.HermiteSimpson(N=40)
    >>> ocp.HermiteSimpson(mesh=[1, 1, 2, 4])  # intervals of T/8, T/8, T/4, T/2
    """

    name = "method"

    def __init__(self, N: int | None = None, *, mesh: Any = None):
        cls = type(self).__name__
        if mesh is None:
            self.N = _check_N(cls, 25 if N is None else N)
            self._mesh = None
        else:
            fractions = _check_mesh(cls, mesh)
            if N is not None and _check_N(cls, N) != fractions.size:
                raise InputError(
                    f"{cls}: N = {N!r} but the mesh has {fractions.size} intervals",
                    field=f"{cls}: N",
                    value=N,
                    rule="must equal the number of mesh intervals (or be left out)",
                )
            self.N = int(fractions.size)
            uniform = np.allclose(fractions, 1.0 / fractions.size, rtol=1e-12, atol=0.0)
            self._mesh = None if uniform else fractions

    # -- the mesh
    @property
    def mesh(self) -> np.ndarray:
        """(N,) interval lengths as fractions of the horizon T (they sum to 1)."""
        if self._mesh is None:
            return np.full(self.N, 1.0 / self.N)
        return self._mesh.copy()

    @property
    def uniform(self) -> bool:
        """True when every interval has the length T/N."""
        return self._mesh is None

    @property
    def nodes(self) -> np.ndarray:
        """(N+1,) mesh node times as fractions of T: 0, ..., 1."""
        out = np.concatenate([[0.0], np.cumsum(self.mesh)])
        out[-1] = 1.0
        return out

    def with_mesh(self, mesh: Any) -> Method:
        """The same method on another mesh ((N',) fractions of T, normalised to sum 1)."""
        other = copy.copy(self)
        Method.__init__(other, mesh=mesh)
        return other

    def split(self, pieces: Any) -> Method:
        """The same method with interval k cut into ``pieces[k]`` (>= 1) equal parts.

        Parameters
        ----------
        pieces : array_like of int, shape (N,)
        """
        pieces = np.asarray(pieces)
        if (
            pieces.shape != (self.N,)
            or not np.issubdtype(pieces.dtype, np.integer)
            or (pieces.size and pieces.min() < 1)
        ):
            raise InputError.broken(
                f"{type(self).__name__}.split: pieces",
                pieces,
                f"must be {self.N} integers >= 1",
            )
        return self.with_mesh(np.repeat(self.mesh / pieces, pieces))

    # -- what a method supplies
    @property
    def points(self) -> np.ndarray:
        """(m,) collocation points in [0, 1], increasing; the last one is 1."""
        raise NotImplementedError

    # -- derived from the points
    @property
    def lobatto(self) -> bool:
        """True when the interval's left end s = 0 is a collocation point."""
        return bool(self.points[0] == 0.0)

    @cached_property
    def _basis(self):
        c = self.points
        ell, ell_int = [], []
        for i in range(c.size):
            others = np.delete(c, i)
            coef = P.polyfromroots(others) / np.prod(c[i] - others)
            ell.append(coef)
            ell_int.append(P.polyint(coef))
        return ell, ell_int

    @cached_property
    def A(self) -> np.ndarray:
        """(m, m) Butcher matrix A_ji = ∫_0^{c_j} ℓ_i."""
        return self.integrated_basis(self.points)

    @cached_property
    def b(self) -> np.ndarray:
        """(m,) quadrature weights b_i = ∫_0^1 ℓ_i."""
        return self.integrated_basis(np.array([1.0]))[0]

    def basis(self, s: Any) -> np.ndarray:
        """Lagrange basis ℓ_i(s) on the points at local times s ∈ [0, 1]: (len(s), m)."""
        s = np.asarray(s, dtype=float).reshape(-1)
        return np.stack([P.polyval(s, c) for c in self._basis[0]], axis=1)

    def basis_rate(self, s: Any) -> np.ndarray:
        """dℓ_i/ds at local times s ∈ [0, 1]: (len(s), m)."""
        s = np.asarray(s, dtype=float).reshape(-1)
        return np.stack([P.polyval(s, P.polyder(c)) for c in self._basis[0]], axis=1)

    def integrated_basis(self, s: Any) -> np.ndarray:
        """L̃_i(s) = ∫_0^s ℓ_i at local times s ∈ [0, 1]: (len(s), m)."""
        s = np.asarray(s, dtype=float).reshape(-1)
        return np.stack([P.polyval(s, c) for c in self._basis[1]], axis=1)

    def _mesh_key(self) -> tuple:
        return () if self._mesh is None else tuple(np.round(self._mesh, 15).tolist())

    def key(self) -> tuple:
        """Hashable identity used to cache built NLPs (the mesh included)."""
        return (type(self).__name__, self.N, self._mesh_key())

    def __eq__(self, other) -> bool:
        return isinstance(other, Method) and self.key() == other.key()

    def __hash__(self) -> int:
        return hash(self.key())

    def __repr__(self) -> str:
        tail = "" if self.uniform else ", non-uniform mesh"
        return f"{type(self).__name__}(N={self.N}{tail})"

    def describe(self) -> dict:
        """A JSON description that :func:`method_from` turns back into this method."""
        out: dict = {"name": self.name, "N": self.N}
        if self._mesh is not None:
            out["mesh"] = self._mesh.tolist()
        if hasattr(self, "degree"):
            out["degree"] = self.degree
        return out


def method_from(description: Any) -> Method:
    """The Method of :meth:`Method.describe`'s ``description``; InputError otherwise."""
    kinds = {"trapezoidal": Trapezoidal, "hermite_simpson": HermiteSimpson, "radau": Radau}
    if not isinstance(description, dict) or description.get("name") not in kinds:
        raise InputError.broken(
            "method", description, f"must describe one of {', '.join(kinds)} (Method.describe)"
        )
    kw = {"mesh": description["mesh"]} if "mesh" in description else {"N": description.get("N")}
    if description["name"] == "radau":
        kw["degree"] = description.get("degree", 3)
    return kinds[description["name"]](**kw)


class Trapezoidal(Method):
    """Trapezoidal collocation (Lobatto IIIA, points 0 and 1) on N mesh intervals.

    Second-order accurate; the cost is integrated by the trapezoidal rule.
    """

    name = "trapezoidal"

    @property
    def points(self) -> np.ndarray:
        return np.array([0.0, 1.0])


class HermiteSimpson(Method):
    """Hermite-Simpson collocation (Lobatto IIIA, points 0, ½, 1) on N mesh intervals.

    Fourth-order accurate; the cost is integrated by Simpson's rule.
    """

    name = "hermite_simpson"

    @property
    def points(self) -> np.ndarray:
        return np.array([0.0, 0.5, 1.0])


class Radau(Method):
    """Legendre-Gauss-Radau collocation (Radau IIA) of ``degree`` 1-9 in each of N intervals.

    The points are the roots of P_d(2s−1) − P_{d−1}(2s−1), the last one s = 1; order 2d − 1
    at the mesh points. degree=1 is the implicit Euler method.

    Parameters
    ----------
    N : int or None
        Number of mesh intervals (>= 1; 25 by default).
    degree : int
        Collocation points per interval (1..9).
    mesh : array_like, shape (N,), or None
        Relative interval lengths of a non-uniform mesh (see :class:`Method`).
    """

    name = "radau"

    def __init__(self, N: int | None = None, degree: int = 3, *, mesh: Any = None):
        super().__init__(N, mesh=mesh)
        if (
            isinstance(degree, bool)
            or not isinstance(degree, (int, np.integer))
            or not 1 <= degree <= 9
        ):
            raise InputError.broken("Radau: degree", degree, "must be an integer in 1..9")
        self.degree = int(degree)

    @cached_property
    def points(self) -> np.ndarray:
        return np.array(cs.collocation_points(self.degree, "radau"), dtype=float)

    def key(self) -> tuple:
        return ("Radau", self.N, self.degree, self._mesh_key())

    def __repr__(self) -> str:
        tail = "" if self.uniform else ", non-uniform mesh"
        return f"Radau(N={self.N}, degree={self.degree}{tail})"


def integrate(weights: Any, h: Any, y0: Any, values: list) -> Any:
    """y0 + h Σ_i weights_i · values_i, the collocation quadrature of one interval.

    Parameters
    ----------
    weights : array_like, shape (m,)
        A row of A for a point, b for the interval end, L̃(s) for any s.
    h : float or casadi expression
        Interval length [s].
    y0 : array or casadi expression, shape (n,)
        Value at the interval start.
    values : list of m arrays or casadi expressions, shape (n,)
        The derivative at the collocation points.

    Returns
    -------
    The same type as ``y0``, shape (n,). Zero weights are skipped (no graph nodes).
    """
    out = y0
    for w, v in zip(np.asarray(weights, dtype=float).reshape(-1), values):
        if w != 0.0:
            out = out + (h * float(w)) * v
    return out


class CollocationPolynomial:
    """The solution between the samples: the method's own polynomials, interval by interval.

    Callable as a :class:`~ocp.Trajectory` interpolant: ``f(t) -> {"q", "qd", "qdd", "tau"}``
    with (M, n) arrays. In interval k of length h_k (s = (t − t_k)/h_k):
    q̇(s) = q̇_k + h_k Σ L̃_i(s) a_i, q(s) = q_k + h_k Σ L̃_i(s) q̇_i, q̈(s) = Σ ℓ_i(s) a_i
    and τ(s) = Σ ℓ_i(s) τ_i (Lagrange interpolation of the collocated torques). Pure numpy.

    Parameters
    ----------
    method : Method
        The collocation method.
    t_nodes : array_like, shape (N+1,)
        Mesh node times [s], increasing.
    q_nodes, qd_nodes : array_like, shape (N+1, n)
        Positions [rad or m] and velocities [rad/s or m/s] at the mesh nodes.
    qd_pts, a_pts, tau_pts : array_like, shape (N, m, n)
        Velocities, accelerations [rad/s² or m/s²] and torques [N·m or N] at the m
        collocation points of each interval.
    """

    def __init__(
        self,
        method: Method,
        t_nodes: Any,
        q_nodes: Any,
        qd_nodes: Any,
        qd_pts: Any,
        a_pts: Any,
        tau_pts: Any,
    ):
        self.method = method
        self.t_nodes = np.asarray(t_nodes, dtype=float).reshape(-1)
        self.h = np.diff(self.t_nodes)
        self.q_nodes = np.asarray(q_nodes, dtype=float)
        self.qd_nodes = np.asarray(qd_nodes, dtype=float)
        self.qd_pts = np.asarray(qd_pts, dtype=float)
        self.a_pts = np.asarray(a_pts, dtype=float)
        self.tau_pts = np.asarray(tau_pts, dtype=float)
        self.N = self.qd_pts.shape[0]
        # right-closed intervals: a mesh time belongs to the interval that ends there
        self._inner = self.t_nodes[1:-1] + 1e-9 * self.h[1:]

    def locate(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """(k, s): the interval (M,) of each time ``t`` (M,) [s] and the local time in it."""
        t = np.asarray(t, dtype=float).reshape(-1)
        k = np.searchsorted(self._inner, t, side="left")
        return k, (t - self.t_nodes[k]) / self.h[k]

    #: Where :meth:`ocp.Trajectory.load` finds :meth:`from_saved` (module:class).
    SAVED_AS = "ocp.collocation.methods:CollocationPolynomial"

    def to_saved(self) -> tuple[str, dict, dict]:
        """(provider, arrays, meta): what :meth:`ocp.Trajectory.save` stores so that the
        loaded trajectory samples exactly as this one does."""
        arrays = {
            "t_nodes": self.t_nodes,
            "q_nodes": self.q_nodes,
            "qd_nodes": self.qd_nodes,
            "qd_pts": self.qd_pts,
            "a_pts": self.a_pts,
            "tau_pts": self.tau_pts,
        }
        return self.SAVED_AS, arrays, {"method": self.method.describe()}

    @classmethod
    def from_saved(cls, arrays: dict, meta: dict) -> CollocationPolynomial:
        """The polynomial :meth:`to_saved` stored."""
        names = ("t_nodes", "q_nodes", "qd_nodes", "qd_pts", "a_pts", "tau_pts")
        return cls(method_from(meta.get("method")), *(arrays[k] for k in names))

    def __call__(self, t: Any) -> dict:
        """{"q", "qd", "qdd", "tau"}: (M, n) arrays at the times ``t`` (M,) [s]."""
        k, s = self.locate(t)
        m = self.method
        ell = m.basis(s)  # (M, m)
        L = m.integrated_basis(s)
        h = self.h[k][:, None]
        qd = self.qd_nodes[k] + h * np.einsum("Mi,Min->Mn", L, self.a_pts[k])
        q = self.q_nodes[k] + h * np.einsum("Mi,Min->Mn", L, self.qd_pts[k])
        qdd = np.einsum("Mi,Min->Mn", ell, self.a_pts[k])
        tau = np.einsum("Mi,Min->Mn", ell, self.tau_pts[k])
        return {"q": q, "qd": qd, "qdd": qdd, "tau": tau}

    def position_rate(self, t: Any) -> np.ndarray:
        """d/dt of the position polynomial, (M, n) (equals q̇ at the collocation points)."""
        k, s = self.locate(t)
        ell = self.method.basis(s)
        return np.einsum("Mi,Min->Mn", ell, self.qd_pts[k])

    def jerk(self, t: Any) -> np.ndarray:
        """d/dt of the acceleration polynomial [rad/s³ or m/s³], (M, n)."""
        k, s = self.locate(t)
        d = self.method.basis_rate(s)
        return np.einsum("Mi,Min->Mn", d, self.a_pts[k]) / self.h[k][:, None]


__all__ = ["CollocationPolynomial", "HermiteSimpson", "Method", "Radau", "Trapezoidal", "integrate"]
