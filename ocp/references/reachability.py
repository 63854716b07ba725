"""Time-optimal path parameterisation by reachability analysis (TOPP-RA), in numpy.

The problem is posed in b = ṡ² and a = s̈ on a grid s_0 < ... < s_N with a constant on
each interval, so b is exactly linear in s there: b_{i+1} = b_i + 2 Δ_i a_i. A joint
quantity that is affine in (a, b), x = X(s) a + Y(s) b + Z(s) (q̈ = q' a + q'' b; the
rigid-body torque τ = A a + B b + C), is bounded at *both* ends of every interval with the
interval's a: at s_i with (a_i, b_i) and at s_{i+1} with (a_i, b_i + 2 Δ_i a_i). Each stage
i is then a polygon P_i in (a_i, b_i), and (Pham & Pham, T-RO 2018):

* backward pass: the controllable sets K_i = {b : ∃a, (a, b) ∈ P_i, b + 2Δ_i a ∈ K_{i+1}}
  are intervals, found by projecting the stage polygon on the b axis. In two variables
  the projection is exact by Fourier-Motzkin elimination of a: every pair of an upper and a
  lower bound on a gives one bound on b. The pairs among a stage's own constraints are
  formed for all stages at once (vectorised); only the two constraints from K_{i+1} are
  paired stage by stage.
* forward pass: from b_0, take the largest a_i that keeps b_{i+1} in K_{i+1}. This greedy
  choice is time-optimal for the discretised problem.

Each stage costs a few numpy operations on arrays of about 8n entries (n joints), so a
100-interval UR5 path is a few milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Infeasible", "StageConstraints", "solve_reachability"]

#: The largest b = ṡ² considered (where nothing bounds the path speed, e.g. a dwell).
B_MAX = 1e12


class Infeasible(Exception):
    """No parameterisation meets the constraints; ``stage`` is the first grid interval
    (from the end) whose controllable set is empty, ``side`` says which bound failed."""

    def __init__(self, stage: int, message: str):
        super().__init__(message)
        self.stage = stage


@dataclass
class StageConstraints:
    """The stage polygons in Fourier-Motzkin normal form, each array (N, ·): upper bounds
    on a, ``a <= gu − bu·b``; lower bounds, ``a >= bl·b − gl``; bounds without a,
    ``zb·b <= zg``; and the (N,) interval lengths ``delta``."""

    bu: np.ndarray
    gu: np.ndarray
    bl: np.ndarray
    gl: np.ndarray
    zb: np.ndarray
    zg: np.ndarray
    delta: np.ndarray


def _project(a, y, z, lim, bu, bl, gu, gl, zb, zg) -> None:
    """Append the bounds of |a·s̈ + y·b + z| <= lim on b = ṡ² (the rows where a != 0 bound
    s̈ from above and below, b's coefficient ±y/|a|; rows where a = 0 bound b alone)."""
    live = (a != 0) & np.isfinite(lim)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(live, y / a, 0.0)
        sg = np.sign(a)
        bu.append(r)
        bl.append(-r)
        gu.append(np.where(live, (lim - sg * z) / np.abs(a), np.inf))
        gl.append(np.where(live, (lim + sg * z) / np.abs(a), np.inf))
    flat = (a == 0) & np.isfinite(lim)
    zb += [np.where(flat, y, 0.0), np.where(flat, -y, 0.0)]
    zg += [np.where(flat, lim - z, 1.0), np.where(flat, lim + z, 1.0)]


def stage_constraints(
    delta: np.ndarray,
    X: list[np.ndarray],
    Y: list[np.ndarray],
    Z: list[np.ndarray],
    L: list[np.ndarray],
    bmax: np.ndarray,
) -> StageConstraints:
    """The stage polygons from node quantities |X a + Y b + Z| ≤ L.

    Parameters
    ----------
    delta : (N,) interval lengths Δ_i = s_{i+1} − s_i (> 0).
    X, Y, Z, L : lists of (N+1, n) node arrays, one entry per kind of bound (e.g.
        acceleration, torque); L may hold inf (no bound).
    bmax : (N+1,) the largest b at each node (velocity limits), <= :data:`B_MAX`.

    Notes
    -----
    At the node of side e (0: s_i, 1: s_{i+1}) a bound reads ±(α a + Y b) ≤ L ∓ Z with
    α = X + 2Δ e Y. For α ≠ 0 one sign bounds a from above and the other from below:
    a ≤ (L − σZ)/|α| − (Y/α) b and a ≥ −(Y/α) b − (L + σZ)/|α|, σ = sign α. For α = 0 both
    bound b alone.
    """
    N = delta.size
    d2 = (2.0 * delta)[:, None]
    bu, gu, bl, gl, zb, zg = [], [], [], [], [], []
    for Xk, Yk, Zk, Lk in zip(X, Y, Z, L):
        for side in (0, 1):
            sl = slice(side, N + side)
            y, z, lim = Yk[sl], Zk[sl], Lk[sl]
            _project(Xk[sl] + side * d2 * y, y, z, lim, bu, bl, gu, gl, zb, zg)
    bm = np.minimum(bmax, B_MAX)
    inv = 1.0 / d2
    bu.append(inv)  # b + 2Δa <= bmax_{i+1}
    gu.append(bm[1:, None] * inv)
    bl.append(-inv)  # b + 2Δa >= 0
    gl.append(np.zeros((N, 1)))
    zb += [np.ones((N, 1)), -np.ones((N, 1))]  # 0 <= b <= bmax_i
    zg += [bm[:-1, None], np.zeros((N, 1))]
    return StageConstraints(
        np.hstack(bu),
        np.hstack(gu),
        np.hstack(bl),
        np.hstack(gl),
        np.hstack(zb),
        np.hstack(zg),
        delta,
    )


def _interval(c: np.ndarray, d: np.ndarray, axis=-1) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of {b : c b <= d} along ``axis`` (lo > hi: empty)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = d / c
    hi = np.min(np.where(c > 0, r, np.inf), axis=axis)
    lo = np.max(np.where(c < 0, r, -np.inf), axis=axis)
    bad = np.any((c == 0) & (d < 0), axis=axis)
    lo = np.where(bad, np.inf, lo)
    return lo, hi


def solve_reachability(
    sc: StageConstraints, b0: float, bN: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The time-optimal (b, a) on the grid: b (N+1,) = ṡ², a (N,) = s̈, and the
    controllable sets K (N+1, 2). Raises :class:`Infeasible`."""
    bu, gu, bl, gl, delta = sc.bu, sc.gu, sc.bl, sc.gl, sc.delta
    N = delta.size
    # the stage's own projection: pairs (upper, lower) and the constraints without a
    c = bu[:, :, None] + bl[:, None, :]
    d = gu[:, :, None] + gl[:, None, :]
    lo_s, hi_s = _interval(c.reshape(N, -1), d.reshape(N, -1))
    lo_z, hi_z = _interval(sc.zb, sc.zg)
    lo_s = np.maximum(np.maximum(lo_s, lo_z), 0.0)
    hi_s = np.minimum(hi_s, hi_z)
    if np.any(lo_s > hi_s * (1 + 1e-12) + 1e-14):
        i = int(np.flatnonzero(lo_s > hi_s * (1 + 1e-12) + 1e-14)[-1])
        raise Infeasible(i, f"grid interval {i} admits no path speed at all")

    # The two constraints from K_{i+1} = [lo1, hi1]: b + 2Δa <= hi1 (an upper bound on a)
    # paired with the stage's lower bounds gives (inv + bl) b <= hi1 inv + gl, and
    # b + 2Δa >= lo1 paired with its upper bounds (bu − inv) b <= gu − lo1 inv. Each row
    # is a bound on b, linear in (hi1, lo1, 1): bound = P @ (hi1, lo1, 1) / c.
    inv = 1.0 / (2.0 * delta)
    c1 = inv[:, None] + bl
    c2 = bu - inv[:, None]
    c_all = np.concatenate([c1, c2], axis=1)  # (N, 2m)
    coef = np.zeros((N, c_all.shape[1], 3))
    m = bl.shape[1]
    coef[:, :m, 0] = inv[:, None]
    coef[:, :m, 2] = gl
    coef[:, m:, 1] = -inv[:, None]
    coef[:, m:, 2] = gu
    with np.errstate(divide="ignore", invalid="ignore"):
        coef = coef / c_all[:, :, None]
    pos, neg = c_all > 0, c_all < 0
    fin = np.isfinite(coef).all(axis=2)  # a row whose offset is inf bounds nothing
    P_hi = np.where((pos & fin)[:, :, None], coef, [0.0, 0.0, np.inf])
    P_lo = np.where((neg & fin)[:, :, None], coef, [0.0, 0.0, -np.inf])

    K = np.empty((N + 1, 2))
    K[N] = bN, bN
    v = np.ones(3)
    for i in range(N - 1, -1, -1):
        v[1], v[0] = K[i + 1]  # (hi1, lo1, 1)
        hi = min(float((P_hi[i] @ v).min()), hi_s[i])
        lo = max(float((P_lo[i] @ v).max()), lo_s[i])
        if lo > hi * (1 + 1e-12) + 1e-14:
            raise Infeasible(i, f"the controllable set of grid interval {i} is empty")
        K[i] = lo, max(lo, hi)
    if not (K[0, 0] * (1 - 1e-9) - 1e-12 <= b0 <= K[0, 1] * (1 + 1e-9) + 1e-12):
        raise Infeasible(
            0,
            f"the start path velocity² {b0:g} is outside its controllable set "
            f"[{K[0, 0]:g}, {K[0, 1]:g}]",
        )
    # forward pass: the largest a_i (its upper bounds gu − bu b, and b_{i+1} <= hi1)
    b = np.empty(N + 1)
    b[0] = b0
    d2 = 2.0 * delta
    for i in range(N):
        lo1, hi1 = K[i + 1]
        bi = b[i]
        a_hi = min((hi1 - bi) * inv[i], float((gu[i] - bu[i] * bi).min()))
        b[i + 1] = min(max(bi + d2[i] * a_hi, lo1, 0.0), hi1)
    b[N] = bN
    a = np.diff(b) * inv
    return b, a, K


def max_path_speed_squared(
    X: list[np.ndarray], Y: list[np.ndarray], Z: list[np.ndarray], L: list[np.ndarray]
) -> np.ndarray:
    """(M,) the largest b = ṡ² at each of M path points for which some a = s̈ meets every
    |X a + Y b + Z| <= L there (the "maximum velocity curve" of those bounds; arrays
    (M, n) per kind of bound), by the same projection as the stages; <= :data:`B_MAX`."""
    bu, gu, bl, gl, zb, zg = [], [], [], [], [], []
    for x, y, z, lim in zip(X, Y, Z, L):
        _project(x, y, z, lim, bu, bl, gu, gl, zb, zg)
    bu, gu, bl, gl = (np.hstack(v) for v in (bu, gu, bl, gl))
    M = bu.shape[0]
    c = (bu[:, :, None] + bl[:, None, :]).reshape(M, -1)
    d = (gu[:, :, None] + gl[:, None, :]).reshape(M, -1)
    _, hi = _interval(c, d)
    _, hi_z = _interval(np.hstack(zb), np.hstack(zg))
    return np.clip(np.minimum(hi, hi_z), 0.0, B_MAX)
