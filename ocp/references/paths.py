"""The geometric path q(s) of a :class:`~ocp.trajectory.Trajectory` and its derivatives.

The path parameter s is the trajectory's own time shifted to start at 0, s ∈ [0, S] with
S = ``traj.duration``, so q(s) is exactly what the trajectory's interpolation gives, and
q'(s) = dq/ds, q''(s), q'''(s) are its q̇, q̈ and q⃛ (a ruckig reference's profiles, a
collocation solution's polynomials, or the cubic Hermite pieces of sampled q and q̇).
Retiming (:mod:`ocp.references.retiming`) only changes s(t), so the retimed motion stays
on this path to rounding.
"""

from __future__ import annotations

import numpy as np

from models.errors import InputError
from ocp.trajectory import Trajectory

__all__ = ["GeometricPath"]

#: Step [in units of s] of the central difference that gives q''' when the trajectory's
#: interpolation has no jerk (a collocation polynomial), relative to S.
_FD_STEP = 1e-5


class GeometricPath:
    """q(s) and its first three derivatives along a trajectory, vectorised over s.

    Parameters
    ----------
    traj : a Trajectory with at least 2 samples, and either a callable interpolation that
        returns q, qd and qdd (ruckig references, collocation solutions, retimed
        trajectories) or ``"hermite"`` interpolation with q and qd (the cubic Hermite
        pieces through the samples, differentiated exactly).

    Raises
    ------
    models.errors.InputError
        (a ValueError) for one sample, or for an interpolation whose q'(s) is not
        continuous (``"linear"``, ``"zoh"``, or Hermite without qd): such a path has
        corners that only a stop can pass.
    """

    def __init__(self, traj: Trajectory, *, field: str = "retime: traj"):
        if not isinstance(traj, Trajectory):
            raise InputError.wrong_type(field, traj, "an ocp.Trajectory", rule="an ocp.Trajectory")
        if traj.n_samples < 2 or traj.duration <= 0:
            raise InputError(
                f"{field} has {traj.n_samples} sample(s) over {traj.duration:g} s; a path "
                "needs at least 2 samples over a positive duration",
                field=field,
                value=traj.n_samples,
                rule="at least 2 samples, positive duration",
            )
        interp = traj.interpolation
        self.callable = callable(interp)
        if not self.callable and not (interp == "hermite" and traj.qd is not None):
            raise InputError(
                f"{field} has interpolation {interp!r}"
                + ("" if interp != "hermite" else " without qd")
                + ": its q'(s) is not continuous (the path has corners); give q and qd "
                "with 'hermite' interpolation, or a ruckig reference or solution",
                field=field,
                value=interp,
                rule="a callable interpolation, or 'hermite' with q and qd",
            )
        if traj.q is None:
            raise InputError(f"{field} has no q", field=field, value=None, rule="has q (the path)")
        self.traj = traj
        self.t0 = float(traj.t[0])
        self.length = float(traj.duration)
        self.n_dof = traj.n_dof

    def breaks(self) -> np.ndarray:
        """Path parameters inside (0, S) where the third derivative jumps: a ruckig
        reference's phase switches, the knots of Hermite samples; empty when unknown."""
        source = getattr(self.traj.interpolation, "switch_times", None)
        if callable(source):
            s = np.asarray(source(), dtype=float) - self.t0
        elif not self.callable:
            s = self.traj.t - self.t0
        else:
            s = np.empty(0)
        tol = 1e-9 * self.length
        return np.unique(s[(s > tol) & (s < self.length - tol)])

    def third_sides(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d³q/ds³ just after, just before) each of ``s`` (M,): the one-sided values
        where it jumps (at :meth:`breaks`), each (M, n)."""
        h = 1e-7 * self.length
        right = self(np.clip(s + h, 0.0, self.length - h))[3]
        left = self(np.clip(s - h, h, self.length))[3]
        return right, left

    def __call__(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, q', q'', q''') at path parameters ``s`` (M,) in [0, S]; each (M, n) [rad or
        m per s^k]."""
        s = np.clip(np.asarray(s, dtype=float).reshape(-1), 0.0, self.length)
        if self.callable:
            return self._callable(s)
        return self._hermite(s)

    def _callable(self, s: np.ndarray):
        f = self.traj.interpolation
        out = f(self.t0 + s)
        q, dq, ddq = (np.asarray(out[k], dtype=float) for k in ("q", "qd", "qdd"))
        jerk = out.get("jerk")
        if jerk is not None and np.shape(jerk) == q.shape:
            # the jerk is piecewise constant (ruckig): at the ends take it from inside
            # the path (after its end a reference holds its state, with zero jerk)
            ends = (s <= 0.0) | (s >= self.length)
            if ends.any():
                h = _FD_STEP * self.length
                jerk = np.array(jerk, dtype=float)
                inner = np.clip(s[ends], h, self.length - h)
                jerk[ends] = np.asarray(f(self.t0 + inner)["jerk"], dtype=float)
        else:
            h = _FD_STEP * self.length
            lo = np.clip(s - h, 0.0, self.length)
            hi = np.clip(s + h, 0.0, self.length)
            a_lo = np.asarray(f(self.t0 + lo)["qdd"], dtype=float)
            a_hi = np.asarray(f(self.t0 + hi)["qdd"], dtype=float)
            jerk = (a_hi - a_lo) / (hi - lo)[:, None]
        return q, dq, ddq, np.asarray(jerk, dtype=float)

    def _hermite(self, s: np.ndarray):
        tr = self.traj
        t = tr.t - self.t0
        i = np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 2)
        h = (t[i + 1] - t[i])[:, None]
        u = (s - t[i])[:, None] / h
        y0, y1, m0, m1 = tr.q[i], tr.q[i + 1], tr.qd[i] * h, tr.qd[i + 1] * h
        u2, u3 = u * u, u * u * u
        q = (
            (2 * u3 - 3 * u2 + 1) * y0
            + (u3 - 2 * u2 + u) * m0
            + (-2 * u3 + 3 * u2) * y1
            + (u3 - u2) * m1
        )
        d1 = (6 * u2 - 6 * u) * y0 + (3 * u2 - 4 * u + 1) * m0 + (6 * u - 6 * u2) * y1
        d1 = (d1 + (3 * u2 - 2 * u) * m1) / h
        d2 = (12 * u - 6) * y0 + (6 * u - 4) * m0 + (6 - 12 * u) * y1 + (6 * u - 2) * m1
        d2 = d2 / h**2
        d3 = (12 * (y0 - y1) + 6 * (m0 + m1)) / h**3
        return q, d1, d2, d3
