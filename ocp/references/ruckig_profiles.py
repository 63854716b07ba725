"""Jerk-limited, time-optimal joint references made with ruckig (offline only).

:func:`reference` makes one state-to-state motion; :func:`reference_through` chains such
motions through a sequence of waypoints. Both return a :class:`~ocp.trajectory.Trajectory`
sampled at ``rate`` whose ``interpolation`` is a :class:`RuckigProfiles`: ruckig's
per-phase jerk polynomials evaluated vectorised in numpy (never one ``at_time`` call per
sample), so ``traj.sample(t)`` is exact at any time. ``traj.extra["jerk"]`` holds the jerk.

Only ruckig's offline state-to-state API is used (``Ruckig(n)``, ``InputParameter``,
``Trajectory``, ``calculate``). ``intermediate_positions`` is never set: the community
build sends those to a cloud service, and this toolkit works offline.

Limits are per joint and symmetric: |q̇| <= v_max, |q̈| <= a_max, |q⃛| <= j_max (SI units,
rad or m). ``v_max`` defaults to the robot's velocity limits; URDF has no acceleration or
jerk limits, so ``a_max`` and ``j_max`` must be given.

Sampling: t_k = k / rate for k = 0, 1, ... while t_k < T, plus the end time T itself (the
last interval is shorter unless T is a multiple of 1/rate). With ``discrete=True`` ruckig
rounds T up to a multiple of 1/rate, so the grid is exactly uniform (what an embedded
controller wants; costs at most one sample of time).
"""

from __future__ import annotations

import functools
import re
from typing import Any

import numpy as np
import ruckig

from models.description import Limits
from models.validation import joint_batch, joint_vector, positive, within_limits
from ocp.trajectory import freeze, provenance, uniform_times

SYNC = {
    "time": ruckig.Synchronization.Time,
    "phase": ruckig.Synchronization.Phase,
    "time_if_necessary": ruckig.Synchronization.TimeIfNecessary,
    "none": ruckig.Synchronization.No,
}
MODES = ("stop", "pass")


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
            raise ValueError("RuckigProfiles: needs at least one ruckig trajectory")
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
                raise ValueError("RuckigProfiles: expected single-section ruckig trajectories")
            profs = sections[0]
            if any(prof.accel.duration > 0 for prof in profs):  # pragma: no cover
                raise ValueError("RuckigProfiles: accel post-profiles are not supported")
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


# ---------------------------------------------------------------------------- inputs
def _robot_of(robot, dyn=None):
    if robot is not None and dyn is not None:
        raise ValueError("give robot= or dyn=, not both")
    robot = dyn if robot is None else robot
    if robot is None:
        return None
    r = getattr(robot, "robot", robot)  # a models.Dynamics carries its Robot
    from models.description import Robot

    if not isinstance(r, Robot):
        raise ValueError(
            f"robot must be a models.Robot or models.Dynamics, got {type(robot).__name__}"
        )
    return r


def _limits(fn, n, names, robot, v_max, a_max, j_max):
    out = {}
    for field, value in (("v_max", v_max), ("a_max", a_max), ("j_max", j_max)):
        if value is None:
            if field == "v_max" and robot is not None:
                value = robot.limits.velocity
                bad = ~np.isfinite(value)
                if bad.any():
                    i = int(np.flatnonzero(bad)[0])
                    raise ValueError(
                        f"{fn}: v_max not given and joint '{names[i]}' has no velocity limit in the robot model"
                    )
            else:
                why = (
                    "(URDF has no acceleration or jerk limits)"
                    if field != "v_max"
                    else "(or pass robot= to use its velocity limits)"
                )
                raise ValueError(f"{fn}: {field} is required {why}")
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{fn}: {field} must be numeric, got {value!r}") from None
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        if arr.shape != (n,):
            raise ValueError(
                f"{fn}: {field} must have shape ({n},) or be a scalar, got shape {arr.shape}"
            )
        for i in range(n):
            if not (np.isfinite(arr[i]) and arr[i] > 0):
                raise ValueError(
                    f"{fn}: {field} for joint '{names[i]}' must be positive and finite, got {arr[i]}"
                )
        out[field] = arr
    return out["v_max"], out["a_max"], out["j_max"]


def _check_state(fn, names, what, vec, bound, bound_name):
    for i in range(len(names)):
        if abs(vec[i]) > bound[i] * (1 + 1e-12):
            raise ValueError(
                f"{fn}: {what} of joint '{names[i]}' is {vec[i]:.6g}, beyond {bound_name} = {bound[i]:.6g}"
            )


def _sync(fn, sync):
    if sync not in SYNC:
        raise ValueError(f"{fn}: sync must be one of {list(SYNC)}, got {sync!r}")
    return SYNC[sync]


def _translate(msg: str, names) -> str:
    msg = " ".join(str(msg).replace("[ruckig]", "").split())

    def repl(m):
        i = int(m.group(1))
        return f"joint '{names[i]}'" if 0 <= i < len(names) else m.group(0)

    msg = re.sub(r"(?:DoF|dof):? (\d+)", repl, msg)
    return msg.split(" input:")[0]


def _solve(
    fn, names, p0, v0, a0, pT, vT, aT, vmax, amax, jmax, sync, minimum_duration, rate, discrete
):
    """One ruckig state-to-state calculation; ValueError naming the joint on failure."""
    n = len(names)
    otg = ruckig.Ruckig(n, 1.0 / rate) if discrete else ruckig.Ruckig(n)
    inp = ruckig.InputParameter(n)
    inp.current_position = list(p0)
    inp.current_velocity = list(v0)
    inp.current_acceleration = list(a0)
    inp.target_position = list(pT)
    inp.target_velocity = list(vT)
    inp.target_acceleration = list(aT)
    inp.max_velocity = list(vmax)
    inp.max_acceleration = list(amax)
    inp.max_jerk = list(jmax)
    inp.synchronization = sync
    if discrete:
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    if minimum_duration is not None:
        inp.minimum_duration = float(minimum_duration)
    try:
        otg.validate_input(inp, True, True)
    except ruckig.RuckigError as e:
        raise ValueError(f"{fn}: ruckig rejected the input: {_translate(e, names)}") from None
    tr = ruckig.Trajectory(n)
    try:
        result = otg.calculate(inp, tr)
    except ruckig.RuckigError as e:
        raise ValueError(f"{fn}: ruckig failed: {_translate(e, names)}") from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):  # pragma: no cover
        # never seen after validate_input (20,000 random inputs); a safety net that names
        # the joint(s) that cannot reach the target on their own
        culprits = []
        for i in range(n):
            o1, i1 = ruckig.Ruckig(1), ruckig.InputParameter(1)
            for attr in (
                "current_position",
                "current_velocity",
                "current_acceleration",
                "target_position",
                "target_velocity",
                "target_acceleration",
                "max_velocity",
                "max_acceleration",
                "max_jerk",
            ):
                setattr(i1, attr, [getattr(inp, attr)[i]])
            try:
                ok = o1.calculate(i1, ruckig.Trajectory(1)) in (
                    ruckig.Result.Working,
                    ruckig.Result.Finished,
                )
            except ruckig.RuckigError:
                ok = False
            if not ok:
                culprits.append(
                    f"joint '{names[i]}' (target q={pT[i]:.6g}, q̇={vT[i]:.6g}, q̈={aT[i]:.6g} with "
                    f"v_max={vmax[i]:.6g}, a_max={amax[i]:.6g}, j_max={jmax[i]:.6g})"
                )
        who = "; ".join(culprits) if culprits else "the joints cannot be synchronised"
        raise ValueError(f"{fn}: ruckig found no trajectory ({result.name}): {who}")
    return tr


def _check_extrema(fn, names, trs, starts, robot):
    if robot is None:
        return
    lo, up = robot.limits.q_lower, robot.limits.q_upper
    for tr, t0 in zip(trs, starts):
        for i, e in enumerate(tr.position_extrema):
            if e.min < lo[i] - 1e-9:
                raise ValueError(
                    f"{fn}: the reference leaves joint '{names[i]}' position limits: q = {e.min:.6g} < lower "
                    f"limit {lo[i]:.6g} at t = {t0 + e.t_min:.4g} s"
                )
            if e.max > up[i] + 1e-9:
                raise ValueError(
                    f"{fn}: the reference leaves joint '{names[i]}' position limits: q = {e.max:.6g} > upper "
                    f"limit {up[i]:.6g} at t = {t0 + e.t_max:.4g} s"
                )


def _common(fn, n, robot, v_max, a_max, j_max, sync, rate, minimum_duration):
    names = robot.joint_names if robot is not None else [f"joint{i}" for i in range(n)]
    if robot is not None and robot.n_dof != n:
        raise ValueError(f"{fn}: the robot has {robot.n_dof} joints, but the positions have {n}")
    vmax, amax, jmax = _limits(fn, n, names, robot, v_max, a_max, j_max)
    rate = positive(f"{fn}: rate", rate)
    if minimum_duration is not None:
        minimum_duration = positive(f"{fn}: minimum_duration", minimum_duration, allow_zero=True)
    return names, vmax, amax, jmax, _sync(fn, sync), rate, minimum_duration


def _kinematic(names, robot, vmax, amax, jmax) -> Limits:
    """The Limits a ruckig reference meets: the robot's position bounds (if any) and the
    velocity, acceleration and jerk it was made with."""
    base = robot.limits if robot is not None else Limits(names)
    return base.replace(velocity=vmax, acceleration=amax, jerk=jmax, effort=None)


def _build(fn, trs, names, robot, rate, meta, recipe, limits) -> Any:
    from ocp.trajectory import Trajectory, certify_finite, joint_units_of

    prof = RuckigProfiles(trs)
    prof.recipe = recipe
    prof.limits = limits
    t = uniform_times(prof.duration, rate)
    q, qd, qdd, jerk = prof.evaluate(t)
    for a in (t, q, qd, qdd, jerk):  # ours alone: the Trajectory shares them, no copies
        freeze(a)
    if prof.bounded(t):  # finite coefficients and times: the polynomials are finite
        certify_finite(q, qd, qdd, jerk)
    meta = provenance(
        "ruckig",
        robot,
        function=recipe["function"],
        duration=prof.duration,
        segment_durations=prof.durations.tolist(),
        rate=rate,
        limits=limits.as_dict(),
        **meta,
    )
    units = joint_units_of(robot) if robot is not None else None
    return Trajectory(
        t,
        q,
        qd,
        qdd,
        joint_names=names,
        joint_units=units,
        interpolation=prof,
        extra={"jerk": jerk},
        meta=meta,
    )


# ---------------------------------------------------------------------------- public API


def _boundary_rates(fn, names, n, vmax, amax, qd0, qdT, qdd0, qddT):
    """Boundary velocities and accelerations as (n,) arrays, checked against the limits."""
    out = []
    for key, value, bound, bname in (
        ("qd0", qd0, vmax, "v_max"),
        ("qdT", qdT, vmax, "v_max"),
        ("qdd0", qdd0, amax, "a_max"),
        ("qddT", qddT, amax, "a_max"),
    ):
        v = joint_vector(f"{fn}: {key}", value, n, names=names)
        _check_state(fn, names, key, v, bound, bname)
        out.append(v)
    return out


def reference(
    q0,
    qT,
    *,
    v_max=None,
    a_max=None,
    j_max=None,
    qd0=0.0,
    qdT=0.0,
    qdd0=0.0,
    qddT=0.0,
    sync: str = "time",
    minimum_duration: float | None = None,
    rate: float = 1000.0,
    discrete: bool = False,
    robot=None,
    dyn=None,
):
    """Time-optimal jerk-limited motion from (q0, q̇0, q̈0) to (qT, q̇T, q̈T).

    q0, qT : (n,) positions [rad or m]. qd0, qdT, qdd0, qddT : (n,) or scalars.
    v_max, a_max, j_max : (n,) or scalar limits (> 0). ``v_max`` defaults to the robot's
        velocity limits; ``a_max`` and ``j_max`` are required.
    sync : ``"time"`` (all joints end together), ``"phase"`` (straight line in joint space
        when possible), ``"time_if_necessary"`` or ``"none"`` (each joint as fast as it can).
    minimum_duration : lower bound on the duration [s].
    rate : sampling rate [Hz] of the returned samples (default 1 kHz).
    discrete : round the duration up to a multiple of 1/rate (uniform grid).
    robot, dyn : a models.Robot or models.Dynamics (either keyword): joint names, units,
        default v_max; positions and the whole reference are checked against its position
        limits.

    Returns a Trajectory (N, n) with q, qd, qdd, ``extra["jerk"]`` and exact
    ``interpolation`` (a :class:`RuckigProfiles`); ``meta["duration"]`` is ruckig's.
    Raises ValueError naming the joint and the limit for invalid or unreachable input.
    """
    fn = "ocp.reference"
    robot = _robot_of(robot, dyn)
    q0 = np.array(q0, dtype=float, ndmin=1) if np.ndim(q0) == 0 else q0
    n = int(np.size(q0)) if robot is None else robot.n_dof
    names0 = robot.joint_names if robot is not None else None
    q0 = joint_vector(f"{fn}: q0", q0, n, allow_scalar=False, names=names0)
    qT = joint_vector(f"{fn}: qT", qT, n, allow_scalar=n == 1, names=names0)
    names, vmax, amax, jmax, sync_e, rate, minimum_duration = _common(
        fn, n, robot, v_max, a_max, j_max, sync, rate, minimum_duration
    )
    qd0, qdT, qdd0, qddT = _boundary_rates(fn, names, n, vmax, amax, qd0, qdT, qdd0, qddT)
    if robot is not None:
        within_limits(f"{fn}: q0", q0, robot.limits.q_lower, robot.limits.q_upper, names)
        within_limits(f"{fn}: qT", qT, robot.limits.q_lower, robot.limits.q_upper, names)
    tr = _solve(
        fn,
        names,
        q0,
        qd0,
        qdd0,
        qT,
        qdT,
        qddT,
        vmax,
        amax,
        jmax,
        sync_e,
        minimum_duration,
        rate,
        discrete,
    )
    _check_extrema(fn, names, [tr], [0.0], robot)
    recipe = {
        "function": "reference",
        "q0": q0.tolist(),
        "qT": qT.tolist(),
        "qd0": qd0.tolist(),
        "qdT": qdT.tolist(),
        "qdd0": qdd0.tolist(),
        "qddT": qddT.tolist(),
        "sync": sync,
        "minimum_duration": minimum_duration,
        "discrete": bool(discrete),
    }
    return _build(
        fn,
        [tr],
        names,
        robot,
        rate,
        {"sync": sync},
        recipe,
        _kinematic(names, robot, vmax, amax, jmax),
    )


def pass_velocities(
    waypoints: np.ndarray, durations: np.ndarray, v_max: np.ndarray, scale: float = 1.0
):
    """Heuristic velocities (K, n) at the waypoints for ``reference_through(mode="pass")``.

    With the mean slopes s_k = (w_{k+1} - w_k) / T_k of the stop-to-stop segments
    (T_k their ruckig durations), the velocity of joint j at interior waypoint i is

    * 0 if s_{i-1} and s_i differ in sign or either is zero (the joint reverses or rests);
    * else ``scale`` times their harmonic mean 2 s_{i-1} s_i / (s_{i-1} + s_i), which lies
      between min(|s|) and 2 min(|s|) and so follows the slower neighbour,

    clipped to [-v_max, v_max]; with zero target acceleration every such state is one that
    ruckig can reach. The first and last rows are left 0 (the caller sets them).
    """
    K, n = waypoints.shape
    v = np.zeros((K, n))
    if K < 3:
        return v
    dw = np.diff(waypoints, axis=0)
    T = np.asarray(durations, dtype=float)[:, None]
    s = np.divide(dw, T, out=np.zeros_like(dw), where=T > 0)
    a, b = s[:-1], s[1:]
    same = (a * b) > 0
    hm = np.divide(2 * a * b, a + b, out=np.zeros_like(a), where=same)
    v[1:-1] = np.clip(scale * hm, -v_max, v_max)
    return v


def reference_through(
    waypoints,
    *,
    v_max=None,
    a_max=None,
    j_max=None,
    qd0=0.0,
    qdT=0.0,
    qdd0=0.0,
    qddT=0.0,
    mode: str = "stop",
    velocity_scale: float = 1.0,
    sync: str = "time",
    rate: float = 1000.0,
    discrete: bool = False,
    robot=None,
    dyn=None,
):
    """A motion through ``waypoints`` (K, n), K >= 2, chaining state-to-state ruckig segments.

    ``mode="stop"`` (default) comes to rest (q̇ = q̈ = 0) at every interior waypoint.
    ``mode="pass"`` passes through them with the velocities of :func:`pass_velocities`
    (``velocity_scale`` scales them) and zero acceleration. Never uses ruckig's
    ``intermediate_positions``. Other arguments as in :func:`reference` (``qd0``/``qdd0`` at
    the first waypoint, ``qdT``/``qddT`` at the last). ``meta["segment_durations"]`` lists
    the segment durations; ``meta["waypoint_velocities"]`` the velocities used.
    """
    fn = "ocp.reference_through"
    robot = _robot_of(robot, dyn)
    try:
        W = np.array(waypoints, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: waypoints must be numeric") from None
    if W.ndim == 1:
        W = W[:, None]
    n = W.shape[1] if W.ndim == 2 else 0
    W = joint_batch(f"{fn}: waypoints", W, n if robot is None else robot.n_dof)
    n = W.shape[1]
    if W.shape[0] < 2:
        raise ValueError(f"{fn}: waypoints needs at least 2 rows, got {W.shape[0]}")
    if mode not in MODES:
        raise ValueError(f"{fn}: mode must be one of {MODES}, got {mode!r}")
    velocity_scale = positive(f"{fn}: velocity_scale", velocity_scale)
    names, vmax, amax, jmax, sync_e, rate, _ = _common(
        fn, n, robot, v_max, a_max, j_max, sync, rate, None
    )
    qd0, qdT, qdd0, qddT = _boundary_rates(fn, names, n, vmax, amax, qd0, qdT, qdd0, qddT)
    if robot is not None:
        for k, w in enumerate(W):
            within_limits(
                f"{fn}: waypoints[{k}]", w, robot.limits.q_lower, robot.limits.q_upper, names
            )
    K = W.shape[0]
    zero = np.zeros(n)
    V = np.zeros((K, n))
    if mode == "pass" and K > 2:
        stops = [
            _solve(
                fn,
                names,
                W[k],
                zero,
                zero,
                W[k + 1],
                zero,
                zero,
                vmax,
                amax,
                jmax,
                sync_e,
                None,
                rate,
                False,
            )
            for k in range(K - 1)
        ]
        V = pass_velocities(W, np.array([s.duration for s in stops]), vmax, velocity_scale)
    V[0], V[-1] = qd0, qdT
    A = np.zeros((K, n))
    A[0], A[-1] = qdd0, qddT
    trs = []
    for k in range(K - 1):
        trs.append(
            _solve(
                fn,
                names,
                W[k],
                V[k],
                A[k],
                W[k + 1],
                V[k + 1],
                A[k + 1],
                vmax,
                amax,
                jmax,
                sync_e,
                None,
                rate,
                discrete,
            )
        )
    starts = np.concatenate([[0.0], np.cumsum([tr.duration for tr in trs])[:-1]])
    _check_extrema(fn, names, trs, starts, robot)
    recipe = {
        "function": "reference_through",
        "waypoints": W.tolist(),
        "qd0": qd0.tolist(),
        "qdT": qdT.tolist(),
        "qdd0": qdd0.tolist(),
        "qddT": qddT.tolist(),
        "mode": mode,
        "velocity_scale": velocity_scale,
        "sync": sync,
        "discrete": bool(discrete),
    }
    return _build(
        fn,
        trs,
        names,
        robot,
        rate,
        {"sync": sync, "waypoint_velocities": V.tolist()},
        recipe,
        _kinematic(names, robot, vmax, amax, jmax),
    )


def stretched(traj, k: float, robot=None, rate: float | None = None):
    """Re-make a ruckig reference for a uniform time stretch t -> k t (k > 0).

    The recipe on the reference's profiles (``traj.interpolation.recipe``) is replayed with limits v/k, a/k², j/k³,
    boundary velocities /k, accelerations /k² and minimum duration ·k, so the result is a
    true ruckig trajectory (time-optimal under the scaled limits), not resampled time.
    It is sampled at ``rate`` (default: the rate the reference was made with).
    """
    prof = getattr(traj, "interpolation", None)
    if not isinstance(prof, RuckigProfiles) or prof.recipe is None:
        raise ValueError(
            "stretched: the trajectory was not made by ocp.reference/reference_through"
        )
    recipe, lim = prof.recipe, prof.limits
    k = positive("stretched: k", k)
    common = dict(
        v_max=lim.velocity / k,
        a_max=lim.acceleration / k**2,
        j_max=lim.jerk / k**3,
        qd0=np.asarray(recipe["qd0"]) / k,
        qdT=np.asarray(recipe["qdT"]) / k,
        qdd0=np.asarray(recipe["qdd0"]) / k**2,
        qddT=np.asarray(recipe["qddT"]) / k**2,
        sync=recipe["sync"],
        rate=traj.meta["rate"] if rate is None else rate,
        discrete=recipe["discrete"],
        robot=robot,
    )
    if recipe["function"] == "reference":
        md = recipe.get("minimum_duration")
        out = reference(
            recipe["q0"], recipe["qT"], minimum_duration=None if md is None else md * k, **common
        )
    else:
        out = reference_through(
            recipe["waypoints"],
            mode=recipe["mode"],
            velocity_scale=recipe["velocity_scale"],
            **common,
        )
    if robot is None:
        out = out.replace(joint_names=traj.joint_names, joint_units=traj.joint_units)
        out.meta.update({k_: traj.meta[k_] for k_ in ("model", "model_digest") if k_ in traj.meta})
    return out


__all__ = [
    "RuckigProfiles",
    "pass_velocities",
    "reference",
    "reference_through",
    "stretched",
]
