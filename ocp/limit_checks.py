"""The one check of sampled motion against a :class:`models.Limits` and the joints'
:class:`models.Drive` ratings, with one record type.

Simulation reports, torque tables and (through them) experiments all find violations
here. Drive ratings are judged on the motor side (:func:`models.drives.motor_side`):
|τ_m| against ``peak_torque``, |ω_m| against ``max_speed``, each sample's |τ_m| against
the torque-speed envelope at its |ω_m|, and the RMS of τ_m over the cycle (with an
optional dwell) against ``continuous_torque``. A sample violates a bound when it is beyond it by more than ``1e-9 · max(1, |bound|)``
(float noise is not a violation).

Examples
--------
>>> from ocp.limit_checks import violations
>>> found = violations(robot.limits, traj.t, q=traj.q, qd=traj.qd, tau=traj.tau)
>>> [(v.joint, v.kind, v.excess) for v in found]
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from models.description import Limits
from models.drives import cycle_rms, envelope_torque, motor_side, ratings
from models.errors import InputError

__all__ = [
    "KINDS",
    "Violation",
    "bound_peaks",
    "bound_violations",
    "drive_violations",
    "peak_samples",
    "rms_violations",
    "violations",
]

#: Kinds of violation, in the order they are reported: the quantity and its bound.
KINDS = {
    "position_lower": "q below q_lower",
    "position_upper": "q above q_upper",
    "effort": "|τ| above effort (actuated joints)",
    "velocity": "|q̇| above velocity",
    "acceleration": "|q̈| above acceleration",
    "jerk": "|d³q/dt³| above jerk",
    "passive": "a passive joint that would need torque",
    "motor_torque": "|τ_m| above the drive's peak_torque",
    "motor_speed": "|ω_m| above the drive's max_speed",
    "motor_envelope": "|τ_m| above the drive's torque-speed curve at |ω_m|",
    "motor_rms": "RMS τ_m over the cycle above the drive's continuous_torque",
    "path_lower": "a path constraint below its lower bound",
    "path_upper": "a path constraint above its upper bound",
}


@dataclass(frozen=True)
class Violation:
    """The samples of one joint (or one row of a path constraint) beyond one bound.

    ``joint`` names the joint, or for the kinds ``path_lower``/``path_upper`` the path
    constraint (``"name"``, ``"name[i]"`` for row i of a vector one); ``kind`` is a key of
    :data:`KINDS`; ``limit`` the bound [SI]; ``worst`` the (signed)
    value at the worst sample; ``excess`` how far beyond the bound it is there (> 0) and
    ``excess_ratio`` = excess / |limit| (inf for a zero bound); ``t_first``, ``t_last`` and
    ``t_worst`` [s] the first, last and worst offending sample times; ``n_samples`` how many
    samples offend.
    """

    joint: str
    kind: str
    limit: float
    worst: float
    excess: float
    excess_ratio: float
    t_first: float
    t_last: float
    t_worst: float
    n_samples: int

    def as_dict(self) -> dict:
        """The record as a JSON-ready dict."""
        return asdict(self)


def _excess(data: np.ndarray, bound: np.ndarray, side: float):
    """(j, bound, excess (N,), bad (N,)) of every limited joint: side 0 checks
    |data| <= bound, ±1 checks side·data <= side·bound."""
    for j in np.flatnonzero(np.isfinite(bound)):
        b = bound[j]
        excess = np.abs(data[:, j]) - b if side == 0.0 else side * (data[:, j] - b)
        yield j, b, excess, excess > 1e-9 * max(1.0, abs(b))


def _scan(kind: str, data: np.ndarray, bound: np.ndarray, side: float, t, names) -> list:
    """Violations of one kind (see :func:`_excess`)."""
    out = []
    for j, b, excess, bad in _excess(data, bound, side):
        if not bad.any():
            continue
        out.append(_violation(names[j], kind, lambda iw, b=b: float(b), data[:, j], excess, bad, t))
    return out


def _violation(joint: str, kind: str, limit_at, data, excess, bad, t) -> Violation:
    """The record of one joint's run of samples ``bad`` (N,) beyond a bound: the worst is
    where ``excess`` (N,) is largest; ``limit_at(i)`` is the bound at sample i."""
    ib = np.flatnonzero(bad)
    iw = int(np.argmax(excess))
    e, b = float(excess[iw]), limit_at(iw)
    return Violation(
        joint=joint,
        kind=kind,
        limit=b,
        worst=float(data[iw]),
        excess=e,
        excess_ratio=e / abs(b) if b != 0 else float("inf"),
        t_first=float(t[ib[0]]),
        t_last=float(t[ib[-1]]),
        t_worst=float(t[iw]),
        n_samples=int(ib.size),
    )


def violations(
    limits: Limits,
    t: np.ndarray,
    *,
    q: np.ndarray | None = None,
    qd: np.ndarray | None = None,
    qdd: np.ndarray | None = None,
    jerk: np.ndarray | None = None,
    tau: np.ndarray | None = None,
    actuated: np.ndarray | None = None,
    passive: bool = False,
    drives: list | None = None,
    dwell: float = 0.0,
) -> list[Violation]:
    """Every bound of ``limits`` that the samples break, one :class:`Violation` per
    (kind, joint), in the order of :data:`KINDS` and then of the joints.

    Parameters
    ----------
    limits : the bounds (n joints).
    t : (N,) sample times [s].
    q, qd, qdd, jerk, tau : (N, n) samples [SI]; a quantity left None is not checked.
    actuated : (n,) bool; effort bounds apply to actuated joints only (default: all).
    passive : also report passive joints (``~actuated``) whose τ is not zero (beyond
        ``1e-9 · max(1, max |τ|)``), as kind ``"passive"``.
    drives : n entries, a :class:`models.Drive` or None: also judge the drive ratings
        (needs ``tau`` and ``qd``; see :func:`drive_violations`).
    dwell : [s] >= 0, a dwell at the end of the cycle for the RMS rating.
    """
    names = limits.joint_names
    out: list[Violation] = []
    for kind, data, bound, side in _checks("violations", limits, q, qd, qdd, jerk, tau, actuated):
        out += _scan(kind, data, bound, side, t, names)
    if passive and tau is not None and actuated is not None and not np.all(actuated):
        act = np.asarray(actuated, dtype=bool)
        floor = 1e-9 * max(1.0, float(np.abs(tau).max()))
        out += _scan(
            "passive", np.asarray(tau, dtype=float), np.where(act, np.inf, floor), 0.0, t, names
        )
    if drives is not None and tau is not None and qd is not None:
        m = motor_side(drives, tau, qd)
        out += drive_violations(drives, t, m["motor_torque"], m["motor_speed"], names, dwell=dwell)
    return out


def rms_violations(
    names: list[str], t: np.ndarray, x: np.ndarray, rating: np.ndarray, *, dwell: float = 0.0
) -> list[Violation]:
    """Kind ``motor_rms``: columns whose RMS over the cycle (and ``dwell`` [s] holding the
    last sample, :func:`models.drives.cycle_rms`) is above ``rating`` (n,) (inf: none).

    ``worst`` is the RMS, ``t_worst`` the time of the largest |x| (the sample that weighs
    most), ``t_first``/``t_last`` the cycle's ends and ``n_samples`` all of its samples.
    """
    t = np.asarray(t, dtype=float)
    out: list[Violation] = []
    rating = np.asarray(rating, dtype=float)
    if not np.isfinite(rating).any() or not t.size:
        return out
    x = np.asarray(x, dtype=float)
    rms = cycle_rms(t, x, dwell)
    for j in np.flatnonzero(np.isfinite(rating)):
        e = float(rms[j] - rating[j])
        if e > 1e-9 * max(1.0, rating[j]):
            out.append(
                Violation(
                    joint=names[j],
                    kind="motor_rms",
                    limit=float(rating[j]),
                    worst=float(rms[j]),
                    excess=e,
                    excess_ratio=e / rating[j],
                    t_first=float(t[0]),
                    t_last=float(t[-1]),
                    t_worst=float(t[int(np.argmax(np.abs(x[:, j])))]),
                    n_samples=int(t.size),
                )
            )
    return out


def drive_violations(
    drives: list,
    t: np.ndarray,
    motor_torque: np.ndarray,
    motor_speed: np.ndarray,
    names: list[str],
    *,
    dwell: float = 0.0,
) -> list[Violation]:
    """The drive ratings that motor-side samples break, one :class:`Violation` per
    (kind, joint), kinds ``motor_torque``, ``motor_speed``, ``motor_envelope``, ``motor_rms``.

    Parameters
    ----------
    drives : n entries, a :class:`models.Drive` or None (not judged).
    t : (N,) sample times [s].
    motor_torque, motor_speed : (N, n) τ_m [N·m] and ω_m [rad/s]
        (:func:`models.drives.motor_side`; NaN columns of joints without a drive).
    names : the n joint names.
    dwell : [s] >= 0, the dwell after the cycle that the RMS includes
        (:func:`models.drives.cycle_rms`).

    Notes
    -----
    For ``motor_envelope`` the record's ``limit`` is the curve's torque at the worst
    sample (``worst`` is τ_m there). For ``motor_rms`` ``worst`` is the RMS, ``t_worst`` the
    time of the largest |τ_m| (the sample that weighs most), ``t_first``/``t_last`` the
    cycle's ends and ``n_samples`` all of its samples.
    """
    t = np.asarray(t, dtype=float)
    tm = np.nan_to_num(np.asarray(motor_torque, dtype=float))
    wm = np.nan_to_num(np.asarray(motor_speed, dtype=float))
    out = _scan("motor_torque", tm, ratings(drives, "peak_torque"), 0.0, t, names)
    out += _scan("motor_speed", wm, ratings(drives, "max_speed"), 0.0, t, names)
    for j, d in enumerate(drives):  # the envelope: a bound per sample
        if d is None or d.torque_speed is None:
            continue
        env = envelope_torque(d.torque_speed, wm[:, j])
        excess = np.abs(tm[:, j]) - env
        bad = excess > 1e-9 * np.maximum(1.0, env)
        if not bad.any():
            continue
        limit_at = lambda iw, env=env: float(env[iw])  # noqa: E731 (the curve at sample iw)
        out.append(_violation(names[j], "motor_envelope", limit_at, tm[:, j], excess, bad, t))
    cont = ratings(drives, "continuous_torque")
    out += rms_violations(names, t, tm, cont, dwell=dwell)
    return out


def peak_samples(
    limits: Limits,
    t: np.ndarray,
    *,
    near: float = 0.0,
    breaks: np.ndarray | None = None,
    actuated: np.ndarray | None = None,
    **quantities: np.ndarray | None,
) -> list[tuple[float, str, int]]:
    """The worst sample of every run of consecutive samples beyond a bound (what
    :func:`violations` reports, one sample per run, kind and joint).

    Parameters
    ----------
    limits, t, actuated : as for :func:`violations`.
    near : also count samples within ``near · max(1, |bound|)`` of a bound (>= 0).
    breaks : (B,) times [s] that end a run (e.g. mesh nodes: one sample per interval).
    **quantities : q, qd, qdd, jerk, tau as for :func:`violations`.

    Returns
    -------
    list of (t [s], kind, joint index), sorted by time (may be empty).
    """
    unknown = set(quantities) - {"q", "qd", "qdd", "jerk", "tau"}
    if unknown:
        raise TypeError(f"peak_samples: unknown quantities {sorted(unknown)}")
    get = quantities.get
    t = np.asarray(t, dtype=float)
    cut = _cuts(t, breaks)
    found = []
    checks = _checks(
        "peak_samples", limits, get("q"), get("qd"), get("qdd"), get("jerk"), get("tau"), actuated
    )
    for kind, data, bound, side in checks:
        for j, b, excess, bad in _excess(data, bound, side):
            if near > 0:
                bad = bad | (excess > -near * max(1.0, abs(b)))
            found += [(tp, kind, int(j)) for tp in _run_peaks(t, cut, excess, bad)]
    return sorted(found)


def _cuts(t: np.ndarray, breaks: np.ndarray | None) -> np.ndarray:
    """(N,) bool: the samples that start a new run (the first after each break time)."""
    cut = np.zeros(t.size, dtype=bool)
    if breaks is not None and t.size:
        idx = np.searchsorted(t, np.asarray(breaks, dtype=float), side="right")
        cut[idx[(idx > 0) & (idx < t.size)]] = True
    return cut


def _run_peaks(t: np.ndarray, cut: np.ndarray, excess: np.ndarray, bad: np.ndarray) -> list:
    """Times [s] of the worst sample of each run of consecutive ``bad`` samples."""
    if not bad.any():
        return []
    start = bad & (np.concatenate([[True], ~bad[:-1]]) | cut)
    run = np.cumsum(start) - 1
    out = []
    for r in range(int(run[bad].max()) + 1):
        members = np.flatnonzero(bad & (run == r))
        out.append(float(t[members[np.argmax(excess[members])]]))
    return out


def _bound_checks(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> list:
    """(kind, data, bound, side) of path-constraint rows: values (N, k), bounds (k,)."""
    v = np.asarray(values, dtype=float)
    return [
        ("path_lower", v, np.asarray(lower, float), -1.0),
        ("path_upper", v, np.asarray(upper, float), 1.0),
    ]


def bound_violations(
    names: list[str], t: np.ndarray, values: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> list[Violation]:
    """Path-constraint rows beyond their bounds, one :class:`Violation` per (kind, row),
    with the same 1e-9 rule as the limits.

    Parameters
    ----------
    names : list of str, length k
        Row names (the constraint's name, ``"name[i]"`` for a vector one).
    t : (N,) sample times [s].
    values : (N, k) the rows at the samples [their unit].
    lower, upper : (k,) bounds (±inf for none).
    """
    out: list[Violation] = []
    for kind, data, bound, side in _bound_checks(values, lower, upper):
        out += _scan(kind, data, bound, side, t, names)
    return out


def bound_peaks(
    t: np.ndarray,
    values: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    near: float = 0.0,
    breaks: np.ndarray | None = None,
) -> list[tuple[float, str, int]]:
    """:func:`peak_samples` for path-constraint rows: (t [s], kind, row index) of the worst
    sample of every run beyond a bound (or within ``near`` · max(1, |bound|) of it)."""
    t = np.asarray(t, dtype=float)
    cut = _cuts(t, breaks)
    found = []
    for kind, data, bound, side in _bound_checks(values, lower, upper):
        for j, b, excess, bad in _excess(data, bound, side):
            if near > 0:
                bad = bad | (excess > -near * max(1.0, abs(b)))
            found += [(tp, kind, int(j)) for tp in _run_peaks(t, cut, excess, bad)]
    return sorted(found)


def _checks(where: str, limits: Limits, q, qd, qdd, jerk, tau, actuated) -> list:
    """(kind, data (N, n), bound (n,), side) of every quantity given, in :data:`KINDS` order."""
    if not isinstance(limits, Limits):
        raise InputError.wrong_type(
            f"{where}: limits", limits, "a models.Limits", rule="a models.Limits"
        )
    n = limits.n_dof
    act = np.ones(n, dtype=bool) if actuated is None else np.asarray(actuated, dtype=bool)
    checks = [
        ("position_lower", q, limits.q_lower, -1.0),
        ("position_upper", q, limits.q_upper, 1.0),
        ("effort", tau, np.where(act, limits.effort, np.inf), 0.0),
        ("velocity", qd, limits.velocity, 0.0),
        ("acceleration", qdd, limits.acceleration, 0.0),
        ("jerk", jerk, limits.jerk, 0.0),
    ]
    return [(k, np.asarray(d, dtype=float), b, s) for k, d, b, s in checks if d is not None]
