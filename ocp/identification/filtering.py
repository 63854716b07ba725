"""Zero-phase smoothing and differentiation of measured joint positions (numpy only).

:func:`differentiate` fits a polynomial of degree ``order`` to a centred window of
``window`` samples around every sample (Savitzky & Golay, 1964) and takes its value and its
first two derivatives there. Each output is a convolution with a symmetric (value, second
derivative) or antisymmetric (first derivative) kernel, so the filter has zero phase: no
delay between q, q̇, q̈ and the torque filtered by the same kernel ("parallel filtering",
Gautier 1997). The first and last ``window // 2`` samples, where the window does not fit,
are dropped rather than extrapolated.

The bias is negligible for motion much slower than the window (an identification
excitation of a few harmonics below 1 Hz is differentiated to better than 1e-5 relative in q̈
by the defaults at 1 kHz; see tests/test_identification.py).
"""

from __future__ import annotations

import numpy as np

from models.errors import InputError

#: Default window [s] and polynomial degree of :func:`differentiate`.
DEFAULT_WINDOW = 0.05
DEFAULT_ORDER = 4


def savitzky_golay_kernels(window: int, order: int, dt: float) -> np.ndarray:
    """(3, window) kernels giving value, first and second derivative at the window centre.

    Row d applied as ``sum(kernel[d] * y[k - h : k + h + 1])`` (h = window // 2) is the
    d-th derivative [unit/s^d] of the least-squares polynomial of degree ``order``.
    """
    h = window // 2
    x = np.arange(-h, h + 1, dtype=float)
    V = np.vander(x, order + 1, increasing=True)  # columns x^0..x^order
    pinv = np.linalg.pinv(V)  # rows: polynomial coefficients
    return np.array([pinv[0], pinv[1] / dt, 2.0 * pinv[2] / dt**2])


def _apply(kernel: np.ndarray, y: np.ndarray) -> np.ndarray:
    """'valid' correlation of each column of y (N, n) with ``kernel`` (w,)."""
    w = kernel.size
    windows = np.lib.stride_tricks.sliding_window_view(y, w, axis=0)  # (N-w+1, n, w)
    return windows @ kernel


def differentiate(
    t: np.ndarray,
    q: np.ndarray,
    *,
    window: float = DEFAULT_WINDOW,
    order: int = DEFAULT_ORDER,
    also: np.ndarray | None = None,
) -> tuple[np.ndarray, ...]:
    """Smoothed q, q̇, q̈ (and ``also`` filtered alike) on the samples where the window fits.

    Parameters
    ----------
    t : (N,) uniformly spaced times [s] (relative spacing error ≤ 1e-6).
    q : (N, n) positions [rad or m].
    window : float
        Window length [s]; rounded to an odd number of samples ≥ order + 2.
    order : int
        Polynomial degree, ≥ 2.
    also : (N, m), optional
        Another series (the measured torque) smoothed by the same zero-phase kernel.

    Returns
    -------
    t, q, qd, qdd[, also] : each trimmed by ``window // 2`` samples at both ends.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 2:
        raise InputError.broken("differentiate: order", order, "must be an integer >= 2")
    if not (isinstance(window, (int, float)) and np.isfinite(window) and window > 0):
        raise InputError.broken("differentiate: window", window, "must be a number > 0 [s]")
    if t.size < 3:
        raise InputError.broken("differentiate: t", t.size, "must hold at least 3 samples")
    steps = np.diff(t)
    dt = float(steps.mean())
    if np.abs(steps - dt).max() > 1e-6 * dt:
        raise InputError(
            "differentiate: t must be uniformly spaced to filter q (resample it first, e.g. "
            f"Trajectory.resample); steps range {steps.min():g}..{steps.max():g} s",
            field="differentiate: t",
            value=[float(steps.min()), float(steps.max())],
            rule="uniform spacing (relative error <= 1e-6)",
        )
    w = max(int(round(window / dt)) | 1, order + 2 + ((order + 1) % 2))
    if w > t.size:
        raise InputError.broken(
            "differentiate: window",
            window,
            f"must be shorter than the data ({t.size} samples of {dt:g} s)",
        )
    K = savitzky_golay_kernels(w, order, dt)
    h = w // 2
    out = [t[h : t.size - h], _apply(K[0], q), _apply(K[1], q), _apply(K[2], q)]
    if also is not None:
        out.append(_apply(K[0], np.asarray(also, dtype=float)))
    return tuple(out)


__all__ = ["DEFAULT_ORDER", "DEFAULT_WINDOW", "differentiate", "savitzky_golay_kernels"]
