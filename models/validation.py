"""Input checks shared by every public entry point (one home for 'is this a joint vector?')."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from models.errors import InputError

#: What the number checks refuse although ``float()`` takes it (``T="2"``, ``mass=True``
#: or ``rate=True`` are mistakes): a number must be a real number.
_NOT_NUMBERS = (str, bytes, bool, np.bool_)


def _where(i: int, names: Sequence[str] | None) -> str:
    return f"joint '{names[i]}'" if names is not None else f"index {i}"


def real_array(field: str, value: Any) -> np.ndarray:
    """``value`` as a new float array, or an InputError naming ``field``: strings and
    booleans are not numbers (:data:`_NOT_NUMBERS`), neither alone nor as entries."""
    try:
        kind = "b" if isinstance(value, _NOT_NUMBERS) else np.asarray(value).dtype.kind
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError.broken(field, value, "must be numeric") from None
    if kind in "bUS":
        raise InputError.broken(field, value, "must be numeric")
    return a


_array = real_array


def joint_vector(
    field: str,
    value: Any,
    n: int,
    *,
    allow_scalar: bool = True,
    names: Sequence[str] | None = None,
    allow_inf: bool = False,
) -> np.ndarray:
    """Return ``value`` as a finite (n,) float array or raise an InputError naming ``field``.

    Parameters
    ----------
    field : str
        What the value is, for messages (``"simulate: q0"``).
    value : scalar or (n,) array_like
        A scalar broadcasts to all joints when ``allow_scalar``.
    n : int
        Number of joints.
    names : sequence of str, optional
        Joint names, to name the joint of a bad entry (else its index).
    allow_inf : bool
        Admit ±inf (e.g. "no limit"); NaN is always an error.

    Returns
    -------
    numpy.ndarray, (n,)
    """
    a = _array(field, value)
    if a.ndim == 0 and allow_scalar:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise InputError.broken(field, value, f"must have shape ({n},)", got=f"shape {a.shape}")
    if allow_inf:
        if np.isnan(a).any():
            i = int(np.flatnonzero(np.isnan(a))[0])
            raise InputError(
                f"{field} is NaN at {_where(i, names)}",
                field=f"{field} at {_where(i, names)}",
                value=a[i],
                rule="must not be NaN",
            )
        return a
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{field} must be finite, got {a[i]} at {_where(i, names)}",
            field=f"{field} at {_where(i, names)}",
            value=a[i],
            rule="must be finite",
        )
    return a


def finite_vector(field: str, value: Any, size: int) -> np.ndarray:
    """``value`` as a finite, read-only (size,) float array, or an InputError naming ``field``
    (e.g. ``"joint 'elbow': origin_xyz"``)."""
    a = _array(field, value)
    if a.shape != (size,):
        raise InputError.broken(field, value, f"must have shape ({size},)", got=f"shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError.broken(field, a.tolist(), "must be finite", got=a.tolist())
    a.setflags(write=False)
    return a


def as_float(field: str, value: Any, rule: str = "must be a number") -> float:
    """``float(value)``, or the InputError ``f"{field} {rule}, got {value!r}"``."""
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError.broken(field, value, rule) from None


def _number(field: str, value: Any, *, refuse: tuple = (), allow_inf: bool = False) -> float:
    """``value`` as a float, not NaN (nor ±inf unless ``allow_inf``), or an InputError naming
    ``field``; instances of ``refuse`` are "not a number" even when ``float()`` takes them."""
    if isinstance(value, refuse):
        raise InputError.broken(field, value, "must be a number")
    v = as_float(field, value)
    if np.isnan(v) or (np.isinf(v) and not allow_inf):
        raise InputError.broken(field, v, "must be finite", got=v)
    return v


def finite_number(field: str, value: Any, *, minimum: float | None = None) -> float:
    """``value`` as a finite float (>= ``minimum`` if given), or an InputError naming ``field``.

    Strings and booleans are not numbers here (:data:`_NOT_NUMBERS`)."""
    v = _number(field, value, refuse=_NOT_NUMBERS)
    if minimum is not None and v < minimum:
        raise InputError.broken(field, v, f"must be >= {minimum}", got=v)
    return v


def first_nonfinite(field: str, a: np.ndarray, names: Sequence[str] | None = None) -> None:
    """Raise an InputError naming ``field``, the value, the sample and the joint of the first
    NaN or inf in an (n,) or (N, n) array (nothing when all entries are finite)."""
    # Fast path: a finite sum proves every entry finite (NaN and inf propagate; an
    # overflow to inf only sends us to the exact search below).
    if a.dtype.kind == "f" and np.isfinite(np.add.reduce(a, axis=None)):
        return
    bad = ~np.isfinite(a)
    if not bad.any():
        return
    if a.ndim == 1:
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            f"{field} contains NaN or inf ({a[i]} at {_where(i, names)})",
            field=f"{field} at {_where(i, names)}",
            value=a[i],
            rule="must be finite",
        )
    k, i = (int(x) for x in np.argwhere(bad)[0][:2])
    raise InputError(
        f"{field} contains NaN or inf ({a[k, i]} at sample {k}, {_where(i, names)})",
        field=f"{field} at sample {k}, {_where(i, names)}",
        value=a[k, i],
        rule="must be finite",
    )


def joint_batch(field: str, value: Any, n: int, names: Sequence[str] | None = None) -> np.ndarray:
    """Return ``value`` as a finite (N, n) float array (a single (n,) row is promoted).

    ``field`` names the value in messages; ``names`` (n,) the joints of bad entries.
    Raises InputError for non-numeric values, a wrong shape or NaN/inf entries.
    """
    a = _array(field, value)
    if a.ndim == 1 and a.shape[0] == n:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != n:
        raise InputError.broken(field, value, f"must have shape (N, {n})", got=f"shape {a.shape}")
    first_nonfinite(field, a, names)
    return a


def positive(field: str, value: Any, *, allow_zero: bool = False, allow_inf: bool = False) -> float:
    """Return ``value`` as a float > 0 (or >= 0) or raise an InputError naming ``field``.

    Strings and booleans are not numbers here (``T="2"`` or ``rate=True`` are mistakes).
    ``allow_zero`` admits 0, ``allow_inf`` admits +inf. Returns the float.
    """
    v = _number(field, value, refuse=_NOT_NUMBERS, allow_inf=allow_inf)
    if v < 0 or (v == 0 and not allow_zero):
        raise InputError.broken(field, v, "must be >= 0" if allow_zero else "must be > 0", got=v)
    return v


def within_limits(
    field: str, q: np.ndarray, lower: np.ndarray, upper: np.ndarray, names: Sequence[str]
) -> None:
    """Raise an InputError if any q[i] lies outside [lower[i], upper[i]] (1e-9 slack).

    ``q``, ``lower``, ``upper`` and ``names`` are (n,); NaN entries of ``q`` (free values)
    are skipped. Units are those of the joint (rad or m, or their rates).
    """
    for i, name in enumerate(names):
        if q[i] < lower[i] - 1e-9 or q[i] > upper[i] + 1e-9:
            raise InputError(
                f"{field}: joint '{name}' value {q[i]:.6g} is outside its limits [{lower[i]:.6g}, {upper[i]:.6g}]",
                field=field,
                value=float(q[i]),
                rule=f"must lie within [{lower[i]:.6g}, {upper[i]:.6g}]",
            )


#: Model parameters that ``derive`` can keep symbolic (name -> meaning).
PARAMETERS = {
    "payload_mass": "mass [kg] of a point payload at the tool frame origin",
}
#: Smallest physical value of each parameter (checked for defaults and for every value
#: passed to a numeric call, see :meth:`models.Dynamics.parameter_vector`).
PARAMETER_MINIMUM = {"payload_mass": 0.0}


def check_parameter(field: str, name: str, value: Any) -> float:
    """``value`` of model parameter ``name`` as a float, finite and >= its minimum."""
    v = _number(field, value, refuse=(str, bytes, bool))  # (a numpy bool is taken as 0 or 1)
    lo = PARAMETER_MINIMUM.get(name)
    if lo is not None and v < lo:
        raise InputError(
            f"{field} must be >= {lo:g} ({PARAMETERS[name]}), got {v:g}",
            field=field,
            value=v,
            rule=f"must be >= {lo:g}",
        )
    return v
