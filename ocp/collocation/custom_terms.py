"""Your own path constraints and cost terms, written like the mathematics.

    height = ocp.PathConstraint(lambda q, qd, qdd, tau, t: dyn.frame_pose("tool", q)[2, 3],
                                lower=0.2, name="tool height")
    reach = ocp.Objective(lambda q, qd, qdd, tau, t: cs.sumsqr(q - q_rest), weight=0.1)

``function(q, qd, qdd, tau, t)`` receives CasADi SX symbols of one sample: q, q̇, q̈ and τ
(all joints; τ = 0 on passive joints) as (n, 1) columns [SI] and the time t [s]; it returns
an expression (a scalar or a vector). Use CasADi operations (``casadi.sin``, ``cs.sumsqr``,
``dyn.frame_pose(frame, q)``, indexing), not numpy ones. A model with parameters (payload)
is evaluated at its default parameters inside the function.

The :class:`~ocp.Problem` traces each function once into an SX Function (a function that
fails on the symbols, returns a matrix or nothing, or depends on other symbols is refused
then, naming the constraint); :func:`ocp.solve` refuses one that is not finite at the
initial guess. A path constraint holds at every collocation point (its bounds moved
inwards by :data:`PATH_MARGIN`) and is checked on the dense samples with the limits
(:mod:`ocp.collocation.refinement`); where a sample breaks it, the mesh is split and the
constraint is imposed at that sample too.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as cs
import numpy as np

from models.errors import InputError
from models.validation import as_float

#: Relative inward margin of path-constraint bounds at the collocation points
#: (· max(1, |bound|)): what the solver's tolerance may leave on the wrong side.
PATH_MARGIN = 1e-7
OBJECTIVE_KINDS = ("integral", "terminal")


def _label(cls: str, name: str) -> str:
    return f"{cls} '{name}'"


def _callable(cls: str, function: Any, name: Any) -> str:
    """The checked name of a custom term (its function's name by default)."""
    if not callable(function):
        raise InputError.broken(
            f"{cls}: function",
            function,
            "must be callable as function(q, qd, qdd, tau, t)",
            got=type(function).__name__,
        )
    if name is None:
        name = getattr(function, "__name__", "") or cls
        name = cls if name == "<lambda>" else name
    if not isinstance(name, str) or not name:
        raise InputError.broken(f"{cls}: name", name, "must be a non-empty string")
    return name


@dataclass(frozen=True, eq=False)
class PathConstraint:
    """``lower <= function(q, qd, qdd, tau, t) <= upper`` along the whole motion.

    Parameters
    ----------
    function : callable
        ``function(q, qd, qdd, tau, t)`` of CasADi symbols (see the module docstring),
        returning a scalar or a (k,) vector expression [its own unit].
    lower, upper : float or array_like broadcastable to (k,)
        Bounds (±inf for none); lower <= upper.
    name : str or None
        Names the constraint in messages and violations (default: the function's name).

    Examples
    --------
    >>> ocp.PathConstraint(lambda q, qd, qdd, tau, t: dyn.frame_pose("tool", q)[2, 3],
    ...                    lower=0.2, name="tool height")
    """

    function: Callable
    lower: Any = -np.inf
    upper: Any = np.inf
    name: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "name", _callable("PathConstraint", self.function, self.name))
        where = _label("PathConstraint", self.name)
        for key in ("lower", "upper"):
            try:
                a = np.array(getattr(self, key), dtype=float)
            except (TypeError, ValueError):
                raise InputError.not_numeric(f"{where}: {key}", getattr(self, key)) from None
            if a.ndim > 1 or a.size == 0 or np.isnan(a).any():
                raise InputError.broken(
                    f"{where}: {key}", getattr(self, key), "must be a number or a vector, not NaN"
                )
            a.setflags(write=False)
            object.__setattr__(self, key, a)


@dataclass(frozen=True, eq=False)
class Objective:
    """A cost term of your own, added to the named terms of the Problem's objective.

    Parameters
    ----------
    function : callable
        ``function(q, qd, qdd, tau, t)`` of CasADi symbols returning a scalar expression.
    weight : float
        Its weight (>= 0); an NLP parameter, so a new weight needs no rebuild.
    kind : {"integral", "terminal"}
        ``"integral"``: weight · ∫ function dt with the method's quadrature (as the named
        running terms); ``"terminal"``: weight · function at t = T (the final state).
    name : str or None
        Names the term in messages (default: the function's name).

    Examples
    --------
    >>> ocp.Problem(dyn, T=2.0, q0=q0, qT=None,
    ...             objective=["torque", ocp.Objective(distance, weight=10.0, kind="terminal")])
    """

    function: Callable
    weight: Any = 1.0
    kind: str = "integral"
    name: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "name", _callable("Objective", self.function, self.name))
        where = _label("Objective", self.name)
        if self.kind not in OBJECTIVE_KINDS:
            raise InputError.not_one_of(f"{where}: kind", self.kind, list(OBJECTIVE_KINDS))
        if isinstance(self.weight, (bool, np.bool_)):
            raise InputError.broken(f"{where}: weight", self.weight, "must be a number >= 0")
        w = as_float(f"{where}: weight", self.weight, "must be a number >= 0")
        if not np.isfinite(w) or w < 0:
            raise InputError.broken(f"{where}: weight", self.weight, "must be finite and >= 0")
        object.__setattr__(self, "weight", w)


@dataclass(frozen=True, eq=False)
class Traced:
    """A custom term traced into an SX Function (made by :func:`trace`).

    Attributes
    ----------
    label : str
        Where it came from, e.g. ``"Problem: constraints[2] (PathConstraint 'height')"``.
    function : casadi.Function
        (q, qd, qdd, tau (n,), t, theta (m,)) -> (k,) values; theta are the term's own
        NLP parameters (m = 0 for a user function).
    size : int
        k, the number of rows.
    lower, upper : ndarray, shape (k,)
        Bounds (path constraints; -inf/inf for objectives).
    digest : str
        A hash of the traced expression (what makes two terms the same NLP structure).
    name : str
        The term's own name (what violations are reported under).
    rows : tuple of str
        Names of the k rows (empty: ``name``, or ``name[i]`` per row).
    params : ndarray, shape (m,)
        The values of theta (e.g. obstacle centres [m]): NLP parameters, so new values
        need no rebuild (they are not part of ``digest``).
    """

    label: str
    function: cs.Function
    size: int
    lower: np.ndarray
    upper: np.ndarray
    digest: str
    name: str = ""
    rows: tuple = ()
    params: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _maps: dict = field(default_factory=dict, repr=False)

    def __call__(self, q, qd, qdd, tau, t, theta=None):
        """The expression at symbolic (SX or MX) arguments (theta: its parameters, by
        default their values)."""
        return self.function(q, qd, qdd, tau, t, cs.DM(self.params) if theta is None else theta)

    def evaluate(self, t: np.ndarray, q: np.ndarray, qd, qdd, tau) -> np.ndarray:
        """(M, k) values at M samples ((M,) t [s]; (M, n) q, q̇, q̈, τ), one mapped call."""
        M = int(np.size(t))
        f = self._maps.get(M)
        if f is None:
            f = self._maps[M] = self.function.map(M)
            if len(self._maps) > 8:
                self._maps.pop(next(iter(self._maps)))
        ins = [np.asarray(a, dtype=float).T for a in (q, qd, qdd, tau)]
        theta = np.repeat(self.params.reshape(-1, 1), M, axis=1)
        out = f(*ins, np.asarray(t, dtype=float).reshape(1, -1), theta)
        return np.array(out, dtype=float).reshape(self.size, M).T


def trace(label: str, function: Callable, n: int, *, scalar: bool = False) -> Traced:
    """Trace ``function(q, qd, qdd, tau, t)`` on SX symbols (n joints) into a
    :class:`Traced` (bounds still unset); raise an InputError about ``label: function``
    when it fails, returns no expression, a matrix, more than one value (``scalar``) or
    depends on symbols other than its arguments."""
    where = f"{label}: function"
    q, qd, qdd, tau = (cs.SX.sym(s, n) for s in ("q", "qd", "qdd", "tau"))
    t = cs.SX.sym("t")
    want = "a scalar" if scalar else "a scalar or a vector"
    try:
        out = function(q, qd, qdd, tau, t)
    except Exception as e:  # a user function: any failure is an input error
        hint = (
            ""
            if isinstance(e, InputError)
            else ". Use CasADi operations (casadi.sin, dyn.frame_pose(frame, q), indexing), "
            "not numpy ones"
        )
        raise InputError(
            f"{where} failed on CasADi symbols (q, qd, qdd, tau: ({n}, 1) SX; t: SX): "
            f"{type(e).__name__}: {e}{hint}",
            field=where,
            value=function,
            rule=f"must return {want} CasADi expression of (q, qd, qdd, tau, t)",
        ) from None
    expr = _as_sx(out)
    if expr is None or expr.numel() == 0 or (expr.size1() > 1 and expr.size2() > 1):
        shape = type(out).__name__ if expr is None else f"shape {expr.shape}"
        raise InputError.broken(where, function, f"must return {want} expression", got=shape)
    expr = cs.reshape(expr, -1, 1)
    if scalar and expr.numel() != 1:
        raise InputError.broken(
            where, function, "must return a scalar", got=f"{expr.numel()} values"
        )
    try:
        f = term_function([q, qd, qdd, tau, t, cs.SX.sym("theta", 0)], expr)
    except RuntimeError as e:
        raise InputError(
            f"{where} returned an expression of symbols other than (q, qd, qdd, tau, t): "
            f"{str(e).strip().splitlines()[-1]}",
            field=where,
            value=function,
            rule="must depend on its arguments (q, qd, qdd, tau, t) only",
        ) from None
    k = int(expr.numel())
    return Traced(label, f, k, np.full(k, -np.inf), np.full(k, np.inf), function_digest(f))


def term_function(args: list, expr: cs.SX) -> cs.Function:
    """The SX Function (q, qd, qdd, tau, t, theta) -> y of a traced term."""
    return cs.Function("custom_term", args, [expr], ["q", "qd", "qdd", "tau", "t", "theta"], ["y"])


def function_digest(f: cs.Function) -> str:
    """A hash of a traced Function's expression (its structure; parameters are symbols)."""
    return hashlib.sha256(f.serialize().encode()).hexdigest()[:16]


def _as_sx(out: Any) -> cs.SX | None:
    """``out`` (an SX, a number, a list or a 1-d array of scalars) as an SX, else None."""
    if isinstance(out, cs.SX):
        return out
    if isinstance(out, cs.DM):
        return cs.SX(out)
    if isinstance(out, (int, float, np.number)) and not isinstance(out, (bool, np.bool_)):
        return cs.SX(float(out))
    if isinstance(out, np.ndarray) and out.ndim <= 1:
        out = list(out.reshape(-1))
    if isinstance(out, (list, tuple)) and out:
        parts = [_as_sx(v) for v in out]
        if any(p is None or p.numel() != 1 for p in parts):
            return None
        return cs.vertcat(*parts)
    return None


def bounded(traced: Traced, con: PathConstraint) -> Traced:
    """``traced`` with the bounds of ``con`` broadcast to its k rows (checked)."""
    where = traced.label
    k = traced.size
    out = {}
    for key in ("lower", "upper"):
        try:
            out[key] = np.broadcast_to(getattr(con, key), (k,)).astype(float)
        except ValueError:
            raise InputError.broken(
                f"{where}: {key}",
                getattr(con, key).tolist(),
                f"must broadcast to the function's {k} values",
                got=f"shape {getattr(con, key).shape}",
            ) from None
    bad = out["lower"] > out["upper"]
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{where}: lower[{i}] = {out['lower'][i]} exceeds upper[{i}] = {out['upper'][i]}",
            field=f"{where}: lower",
            value=float(out["lower"][i]),
            rule="must be <= upper",
        )
    for v in out.values():
        v.setflags(write=False)
    return Traced(
        where,
        traced.function,
        k,
        out["lower"],
        out["upper"],
        traced.digest,
        con.name,
        traced.rows,
        traced.params,
    )


def row_names(traced: Traced) -> list[str]:
    """Names of the rows of a path constraint: its own row names, else its name, or
    ``name[i]`` per row."""
    if len(traced.rows) == traced.size:
        return list(traced.rows)
    return (
        [traced.name] if traced.size == 1 else [f"{traced.name}[{i}]" for i in range(traced.size)]
    )


def check_finite(terms: list, t: np.ndarray, q, qd, qdd, tau) -> None:
    """Raise an InputError naming the first traced term that is not finite at the samples
    (the initial guess: (M,) t [s], (M, n) q, q̇, q̈, τ)."""
    for tr in terms:
        y = tr.evaluate(t, q, qd, qdd, tau)
        bad = ~np.isfinite(y)
        if bad.any():
            i, j = (int(v[0]) for v in np.nonzero(bad))
            raise InputError(
                f"{tr.label}: function is {y[i, j]} at the initial guess (t = {t[i]:.6g} s, "
                f"q = {np.round(q[i], 6).tolist()}, value {j}); it must be finite there",
                field=f"{tr.label}: function",
                value=float(y[i, j]),
                rule="must be finite at the initial guess",
            )


__all__ = [
    "OBJECTIVE_KINDS",
    "PATH_MARGIN",
    "Objective",
    "PathConstraint",
    "Traced",
    "bounded",
    "check_finite",
    "function_digest",
    "row_names",
    "term_function",
    "trace",
]
