"""Vectorised evaluation of chained ruckig trajectories: :class:`RuckigProfiles` and its
optional C kernel (compiled once per user by :mod:`models.codegen`; numpy without one)."""

from __future__ import annotations

import functools

import numpy as np

from models.description import Limits
from models.errors import InputError


# ---------------------------------------------------------------------------- evaluation
class RuckigProfiles:
    """Vectorised evaluator of one or more chained ruckig trajectories.

    Each segment holds, per joint, ruckig's 7 jerk phases (durations ``t``, jerks ``j`` and
    the states ``p, v, a`` at the 8 phase boundaries) plus the up-to-2-phase brake
    pre-trajectory. Segment ``s`` starts at ``starts[s]`` (seconds from the start of the
    whole motion). :meth:`evaluate` reproduces ``ruckig.Trajectory.at_time`` branch by
    branch (brake, phases found by upper bound on the cumulative phase times, constant
    acceleration after a joint's own profile ends, constant acceleration after the end).
    """

    #: How the reference was made (the call and its arguments), replayed by
    #: :func:`stretched`; None for profiles made outside :func:`reference` and
    #: :func:`reference_through`.
    recipe: dict | None = None
    #: The kinematic :class:`models.Limits` (velocity, acceleration, jerk) ruckig met.
    limits: Limits | None = None

    def __init__(self, trajectories: list, starts=None):
        if not trajectories:
            raise InputError(
                "RuckigProfiles: needs at least one ruckig trajectory",
                field="RuckigProfiles: trajectories",
                value=trajectories,
                rule="at least one",
            )
        n = trajectories[0].degrees_of_freedom
        S = len(trajectories)
        self.n_dof = n
        self.durations = np.array([tr.duration for tr in trajectories], dtype=float)
        if starts is None:
            starts = np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])
        self.starts = np.asarray(starts, dtype=float)
        self.t_sum = np.zeros((S, n, 7))
        self.j = np.zeros((S, n, 7))
        self.p = np.zeros((S, n, 8))
        self.v = np.zeros((S, n, 8))
        self.a = np.zeros((S, n, 8))
        self.brake_t = np.zeros((S, n, 2))
        self.brake_duration = np.zeros((S, n))
        self.brake_p = np.zeros((S, n, 2))
        self.brake_v = np.zeros((S, n, 2))
        self.brake_a = np.zeros((S, n, 2))
        self.brake_j = np.zeros((S, n, 2))
        for s, tr in enumerate(trajectories):
            sections = tr.profiles
            if len(sections) != 1:  # only intermediate_positions make more; never used
                raise InputError(
                    "RuckigProfiles: expected single-section ruckig trajectories",
                    field="RuckigProfiles: trajectories",
                    value=len(sections),
                    rule="single-section",
                )
            profs = sections[0]
            if any(prof.accel.duration > 0 for prof in profs):  # pragma: no cover
                raise InputError(
                    "RuckigProfiles: accel post-profiles are not supported",
                    field="RuckigProfiles: trajectories",
                    value=None,
                    rule="no accel post-profiles",
                )
            self.t_sum[s] = np.cumsum([prof.t for prof in profs], axis=1)
            for name in ("j", "p", "v", "a"):
                getattr(self, name)[s] = [getattr(prof, name) for prof in profs]
            brakes = [prof.brake for prof in profs]
            self.brake_duration[s] = [b.duration for b in brakes]
            for d in np.flatnonzero(self.brake_duration[s] > 0):  # rare: read only those
                b = brakes[d]
                self.brake_t[s, d] = b.t
                self.brake_p[s, d] = b.p
                self.brake_v[s, d] = b.v
                self.brake_a[s, d] = b.a
                self.brake_j[s, d] = b.j
        self.ends = self.starts + self.durations

    @property
    def duration(self) -> float:
        return float(self.ends[-1])

    def switch_times(self) -> np.ndarray:
        """Sorted times [s] of every phase boundary of every joint (where the jerk switches
        and q̈ has its corners), within [0, duration]."""
        S, n = self.brake_duration.shape
        pts = [self.starts, self.ends]
        brake_ends = self.starts[:, None, None] + np.cumsum(self.brake_t, axis=-1)
        pts.append(brake_ends.ravel())
        pts.append(
            (self.starts[:, None, None] + self.brake_duration[..., None] + self.t_sum).ravel()
        )
        t = np.unique(np.concatenate(pts))
        return t[(t >= 0) & (t <= self.duration)]

    def _tables(self):
        """Per segment, the 11 pieces of every joint's profile as a (7, S, n, 11) table of
        (offset₁, offset₂, p, v, a, j, offset₁ + offset₂): local time x = (t − offset₁) − offset₂ and
        q = p + x(v + x(a/2 + x j/6)). Pieces: brake phases 0 and 1, jerk phases 0..6,
        the constant-acceleration hold after the joint's own profile (piece 9) and the hold
        after the end of the segment (piece 10, ruckig's ``time >= duration`` branch)."""
        if getattr(self, "_coef", None) is None:
            S, n = self.brake_duration.shape
            bd = self.brake_duration
            C = np.zeros((7, S, n, 11))
            C[0, :, :, 1] = self.brake_t[..., 0]
            C[2:6, :, :, :2] = np.stack([self.brake_p, self.brake_v, self.brake_a, self.brake_j])
            C[0, :, :, 2:10] = bd[..., None]
            C[1, :, :, 3:10] = self.t_sum
            C[2:5, :, :, 2:10] = np.stack([self.p, self.v, self.a])
            C[5, :, :, 2:9] = self.j
            C[0, :, :, 10] = bd + self.t_sum[..., 6]
            C[2:5, :, :, 10] = np.stack([self.p[..., 7], self.v[..., 7], self.a[..., 7]])
            C[6] = C[0] + C[1]  # exact where a joint has no brake (one of them is 0)
            self._coef = C
        return self._coef

    def _edges(self, s: int, tl: np.ndarray) -> np.ndarray:
        """(n, 12) row indices into the sorted local times ``tl`` (m,) of segment ``s`` where
        each of the 11 pieces of :meth:`_tables` begins (and m at the end), found with
        ruckig's own comparisons (upper bound on the cumulative phase times)."""
        m, n = tl.size, self.n_dof
        bd = self.brake_duration[s]
        E = np.empty((n, 12), dtype=np.intp)
        after = np.searchsorted(tl, self.durations[s], side="left")  # tl >= duration
        E[:, 10], E[:, 11], E[:, 0] = after, m, 0
        brake = np.flatnonzero(bd > 0)
        plain = np.flatnonzero(bd <= 0)
        E[plain, 1] = E[plain, 2] = 0
        if plain.size:  # td = tl: one search for all plain joints
            E[plain, 3:10] = np.searchsorted(tl, self.t_sum[s, plain])
        for d in brake:  # td = tl - brake duration (monotone, so the rows stay sorted)
            E[d, 1] = np.searchsorted(tl, self.brake_t[s, d, 0])
            E[d, 2] = np.searchsorted(tl, bd[d])
            E[d, 3:10] = np.searchsorted(tl - bd[d], self.t_sum[s, d])
        np.minimum(E[:, 1:3], after, out=E[:, 1:3])
        np.clip(E[:, 3:10], E[:, 2:3], after, out=E[:, 3:10])
        return E

    def _segments(self, t: np.ndarray):
        """(s, r0, r1, tl) for each segment s holding samples of the sorted times ``t``:
        rows r0:r1 (ends[s-1] <= t < ends[s], the last segment the rest) and their local
        times ``tl`` (exact for the first segment)."""
        rows = np.concatenate([[0], np.searchsorted(t, self.ends[:-1], side="left"), [t.size]])
        for s in range(len(self.ends)):
            r0, r1 = int(rows[s]), int(rows[s + 1])
            if r1 > r0:
                yield s, r0, r1, (t[r0:r1] - self.starts[s] if s else t[r0:r1])

    def _runs(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pieces of :meth:`_tables` as runs of the sorted times ``t`` (M,), for the C
        kernel: (R, 3) int64 rows (first sample, end sample, joint) and (R, 7) coefficients
        (segment start, offset₁, offset₂, p, v, a, j); local time
        x = ((t − start) − offset₁) − offset₂, the numpy path's subtractions."""
        n = self.n_dof
        C = self._tables()
        idx, coef = [], []
        for s, r0, _, tl in self._segments(t):
            E = self._edges(s, tl) + r0  # (n, 12) global rows where each piece begins
            run = np.empty((n, 11, 3), dtype=np.int64)
            run[..., 0], run[..., 1] = E[:, :-1], E[:, 1:]
            run[..., 2] = np.arange(n)[:, None]
            c = np.empty((n, 11, 7))
            c[..., 0] = self.starts[s] if s else 0.0
            c[..., 1:] = np.moveaxis(C[:6, s], 0, -1)  # offset₁, offset₂, p, v, a, j
            idx.append(run.reshape(-1, 3))
            coef.append(c.reshape(-1, 7))
        if not idx:
            return np.zeros((0, 3), dtype=np.int64), np.zeros((0, 7))
        return np.concatenate(idx), np.concatenate(coef)

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈, q⃛) at times ``t`` (M,) [s]; each (M, n).

        The times are sorted (if they are not already), so that every joint's phases are
        contiguous runs of samples: the run boundaries come from ``searchsorted`` on the
        phase times, each piece's coefficients are repeated along its run, and the
        polynomials are evaluated for all joints at once, joint-major. The results are
        therefore (M, n) views of one (4, n, M) array (Fortran order).
        The arithmetic is ruckig's own (same subtractions in the same order), so the
        result equals ``at_time`` to the last bit in practice.
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        M, n = t.size, self.n_dof
        order = None
        if M > 1 and not np.all(t[1:] >= t[:-1]):
            order = np.argsort(t, kind="stable")
            t = t[order]
        block = np.empty((4, n, M))  # q, q̇, q̈, q⃛ joint-major: one allocation
        kernel = _kernel()
        if kernel is not None and M:
            t = np.ascontiguousarray(t)
            idx, coef = self._runs(t)
            kernel(
                t.ctypes.data,
                idx.ctypes.data,
                coef.ctypes.data,
                idx.shape[0],
                block.ctypes.data,
                n,
                M,
            )
        else:
            self._evaluate_numpy(t, block)
        if order is not None:
            sorted_block = block
            block = np.empty_like(sorted_block)
            block[:, :, order] = sorted_block
        return tuple(block[k].T for k in range(4))

    def _evaluate_numpy(self, t: np.ndarray, block: np.ndarray) -> None:
        """:meth:`evaluate` at sorted times ``t`` into ``block`` (4, n, M), in numpy."""
        C = self._tables()
        for s, r0, r1, tl in self._segments(t):
            counts = np.diff(self._edges(s, tl), axis=1)  # (n, 11) run lengths
            self._segment(C, block, s, tl, counts, r0, r1)

    @staticmethod
    def _segment(C, block, s: int, tl, counts, r0: int, r1: int) -> None:
        """Write q, q̇, q̈, q⃛ of segment ``s`` at its sorted local times ``tl`` (m,) into
        ``block[:, :, r0:r1]``; ``counts`` (n, 11) are the run lengths of the pieces of
        :meth:`_tables`."""
        q, qd, qdd, jerk = block[:, :, r0:r1]
        c = counts.ravel()
        n = q.shape[0]

        def rep(k):
            return np.repeat(C[k, s].ravel(), c).reshape(n, -1)

        # few (n, m) temporaries alive at once: fresh memory costs page faults
        if np.any(C[0, s, :, 2:10] > 0):  # a brake: (t - brake duration) - phase start
            x = rep(0)
            np.subtract(tl, x, out=x)
            x -= rep(1)
        else:  # one of the two offsets is 0 for every piece: their sum is exact
            x = rep(6)
            np.subtract(tl, x, out=x)
        j = rep(5)
        np.multiply(x, j, out=qdd)  # t j
        jerk[...] = j
        # ruckig: a + t j, v + t (a + t j / 2) and p + t (v + t (a / 2 + t j / 6))
        np.multiply(qdd, 0.5, out=qd)  # = t j / 2 exactly (a power of two)
        np.divide(qdd, 6, out=q)
        j = rep(4)  # a
        qdd += j
        qd += j
        qd *= x
        j *= 0.5
        q += j
        q *= x
        j = rep(3)  # v
        qd += j
        q += j
        q *= x
        q += rep(2)  # p

    def bounded(self, t: np.ndarray) -> bool:
        """True when :meth:`evaluate` at times ``t`` cannot overflow, which proves its
        results finite without scanning them: every coefficient and segment start is finite
        and |x|³·|j| and the sums of four such terms stay far below the float64 range."""
        C = self._tables()
        big = float(np.max(np.abs(np.concatenate([C.ravel(), self.starts]))))  # NaN stays NaN
        span = float(np.max(np.abs(t))) if np.size(t) else 0.0
        return bool(span + big + 1.0 < 1e74)  # 8·(1e74)⁴ < 1e300; NaN or inf compare False

    def __call__(self, t) -> dict[str, np.ndarray]:
        q, qd, qdd, jerk = self.evaluate(t)
        return {"q": q, "qd": qd, "qdd": qdd, "jerk": jerk}

    def __repr__(self) -> str:
        return f"RuckigProfiles(n_dof={self.n_dof}, segments={len(self.durations)}, duration={self.duration:.6g} s)"


# The pieces of RuckigProfiles in C: the same IEEE operations in the same order as the
# numpy path (and ruckig's at_time), so the same bits; one pass writing q, q̇, q̈, q⃛.
_KERNEL_SOURCE = r"""
void rocp_ruckig_eval(const double* t, const long long* run, const double* coef,
                      long long n_runs, double* block, long long n, long long M) {
  double* q = block;
  double* qd = block + n * M;
  double* qdd = block + 2 * n * M;
  double* jerk = block + 3 * n * M;
  long long r, k;
  for (r = 0; r < n_runs; ++r) {
    const long long k0 = run[3 * r], k1 = run[3 * r + 1], d = run[3 * r + 2];
    const double* c = coef + 7 * r;
    const double start = c[0], o1 = c[1], o2 = c[2], p = c[3], v = c[4], a = c[5], j = c[6];
    const double ha = a * 0.5;
    for (k = k0; k < k1; ++k) {
      const double x = ((t[k] - start) - o1) - o2;
      const double xj = x * j;
      const long long e = d * M + k;
      qdd[e] = xj + a;
      qd[e] = (xj * 0.5 + a) * x + v;
      q[e] = ((xj / 6 + ha) * x + v) * x + p;
      jerk[e] = j;
    }
  }
}
"""


@functools.lru_cache(maxsize=1)
def _kernel():
    """``rocp_ruckig_eval`` compiled (cached per user), or None without a C compiler."""
    try:
        from models.codegen import UnsafeCacheError, load_source
    except ImportError:  # pragma: no cover - a models package without code generation
        return None
    try:
        lib = load_source(_KERNEL_SOURCE)
    except (UnsafeCacheError, OSError) as e:  # the numpy path gives the same bits
        import warnings

        warnings.warn(f"ruckig profiles evaluated in numpy: {e}", RuntimeWarning, 3)
        return None
    if lib is None:
        return None
    import ctypes

    fn = lib.rocp_ruckig_eval
    fn.restype = None
    fn.argtypes = (
        [ctypes.c_void_p] * 3 + [ctypes.c_longlong, ctypes.c_void_p] + [ctypes.c_longlong] * 2
    )
    return fn


__all__ = ["RuckigProfiles"]
