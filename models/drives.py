"""The motor drive of a joint: gearbox, rotor, winding and ratings (:class:`Drive`).

Conventions (SI; motor-side quantities carry the subscript m):

* ``gear_ratio`` r > 0 is ω_m / q̇: the motor turns r times as fast as the joint
  (rad/s per rad/s, or rad/s per m/s for a prismatic joint, e.g. 2π / lead of a screw).
* Efficiency η of the gearbox, as in the usual gear-train model (Siciliano, Sciavicco,
  Villani, Oriolo, *Robotics: Modelling, Planning and Control*, Springer 2009, §5.2 and
  §6.2; the back-driving form as in the gearhead data of Harmonic Drive AG's and maxon's
  catalogues, which quote a separate, lower efficiency when the load drives the motor):

  - driving (the motor delivers power to the joint, τ_j·q̇ >= 0), and holding at rest:
    τ_m = τ_j / (r·η);
  - back-driven (the joint delivers power to the motor, τ_j·q̇ < 0): τ_m = τ_j·η_b / r,
    with η_b = ``back_efficiency`` (default: ``efficiency``).

  τ_j is the joint torque of the model's inverse dynamics (friction and armature included).
* ω_m = r·q̇; current i = τ_m / k_t (k_t = ``torque_constant`` [N·m/A]); electrical power
  P_el = i²·R + τ_m·ω_m [W] (copper losses plus the motor's mechanical power;
  R = ``resistance`` [Ω], the winding resistance seen by the torque-producing current).
* The rotor's inertia J_m [kg·m²] reflects to the joint as r²·J_m. It adds to the joint's
  own ``armature`` (which then models what else turns with the joint: gearbox, brake), so
  the diagonal of M gains ``armature + r²·J_m`` (:attr:`models.Joint.total_armature`).
* Ratings, motor side: ``peak_torque`` bounds |τ_m| at every sample, ``continuous_torque``
  bounds the RMS of τ_m over the cycle, ``max_speed`` bounds |ω_m|, and the torque-speed
  envelope ``torque_speed`` bounds |τ_m| by a function of |ω_m| (the same in all four
  quadrants): points (ω, τ) with ω increasing from 0, linear in between and constant past
  the last point, or the linear form ``{"stall_torque": τ_s, "no_load_speed": ω_0}``,
  τ(ω) = τ_s·(1 − ω/ω_0), stored as the two points (0, τ_s), (ω_0, 0).

None means "not given": a drive without ``torque_constant`` has no current, one without a
rating is not judged by it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from models.errors import InputError
from models.validation import finite_number

__all__ = [
    "DRIVE_FIELDS",
    "MOTOR_SERIES",
    "Drive",
    "cycle_rms",
    "envelope_lines",
    "envelope_torque",
    "joint_side_bounds",
    "motor_side",
    "ratings",
]

#: Fields of :class:`Drive`: name -> (unit, meaning).
DRIVE_FIELDS = {
    "gear_ratio": ("1", "r = ω_m / q̇ (> 0)"),
    "efficiency": ("1", "η when the motor drives, in (0, 1]"),
    "back_efficiency": ("1", "η_b when back-driven, in (0, 1] (default: efficiency)"),
    "rotor_inertia": ("kg*m^2", "J_m, the rotor's inertia (reflected as r²·J_m)"),
    "torque_constant": ("N*m/A", "k_t: i = τ_m / k_t"),
    "resistance": ("ohm", "winding resistance R: copper losses i²R"),
    "peak_torque": ("N*m", "bound on |τ_m| at every sample"),
    "continuous_torque": ("N*m", "bound on the RMS of τ_m over the cycle"),
    "max_speed": ("rad/s", "bound on |ω_m|"),
    "torque_speed": (
        "rad/s, N*m",
        "envelope |τ_m| <= τ(|ω_m|): points [[ω, τ], ...] or {stall_torque, no_load_speed}",
    ),
}


def _bad(what: str, key: str, value: Any, rule: str) -> InputError:
    return InputError.broken(f"{what}: drive {key}", value, rule)


def _optional_positive(what: str, key: str, value: Any) -> float | None:
    if value is None:
        return None
    v = finite_number(f"{what}: drive {key}", value)
    if not v > 0:
        raise _bad(what, key, v, "must be > 0 (None for not given)")
    return v


def _curve(what: str, value: Any) -> tuple | None:
    """The envelope as a tuple of (ω, τ) points, checked."""
    if value is None:
        return None
    key = "torque_speed"
    if isinstance(value, dict):
        known = {"stall_torque", "no_load_speed"}
        if set(value) != known:
            raise _bad(what, key, value, f"as a dict must have exactly the keys {sorted(known)}")
        ts = _optional_positive(what, f"{key}['stall_torque']", value["stall_torque"])
        w0 = _optional_positive(what, f"{key}['no_load_speed']", value["no_load_speed"])
        if ts is None or w0 is None:
            raise _bad(what, key, value, "needs a stall_torque and a no_load_speed")
        return ((0.0, ts), (w0, 0.0))
    if isinstance(value, (str, bytes)):
        raise _bad(what, key, value, "must be points [[ω, τ], ...] or a dict")
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise _bad(what, key, value, "must be points [[ω, τ], ...] of numbers") from None
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 2:
        raise _bad(what, key, value, "must be at least two points [ω, τ]")
    if not np.all(np.isfinite(a)):
        raise _bad(what, key, value, "must be finite")
    if a[0, 0] != 0.0 or np.any(np.diff(a[:, 0]) <= 0):
        raise _bad(what, key, value, "speeds must start at 0 and increase")
    if np.any(a[:, 1] < 0) or a[0, 1] <= 0:
        raise _bad(what, key, value, "torques must be >= 0, the first > 0")
    return tuple((float(w), float(t)) for w, t in a)


@dataclass(frozen=True)
class Drive:
    """The motor drive of one joint (module docstring: conventions and citations).

    Parameters
    ----------
    gear_ratio : r = ω_m / q̇ (> 0) [1, or rad/m for a prismatic joint].
    efficiency : η in (0, 1] when the motor drives the joint (default 1).
    back_efficiency : η_b in (0, 1] when the joint back-drives the motor (None: η).
    rotor_inertia : J_m >= 0 [kg·m²]; r²·J_m enters the dynamics as armature.
    torque_constant : k_t > 0 [N·m/A] (None: no current is computed).
    resistance : R >= 0 [Ω] of the winding (copper losses i²R).
    peak_torque, continuous_torque : ratings of |τ_m| and of its RMS [N·m] (None: none).
    max_speed : rating of |ω_m| [rad/s] (None: none).
    torque_speed : the envelope |τ_m| <= τ(|ω_m|): ((ω, τ), ...) points [rad/s, N·m], or
        ``{"stall_torque": τ_s, "no_load_speed": ω_0}`` (stored as two points).

    Raises
    ------
    models.errors.InputError
        naming the field, the value and the rule broken.

    Examples
    --------
    >>> d = Drive(gear_ratio=100.0, rotor_inertia=1e-5, torque_constant=0.1, resistance=0.5)
    >>> d.reflected_inertia
    0.1
    """

    gear_ratio: float
    efficiency: float = 1.0
    back_efficiency: float | None = None
    rotor_inertia: float = 0.0
    torque_constant: float | None = None
    resistance: float = 0.0
    peak_torque: float | None = None
    continuous_torque: float | None = None
    max_speed: float | None = None
    torque_speed: Any = None
    joint: str = ""  # only for messages; not part of the description

    def __post_init__(self):
        what = f"joint '{self.joint}'" if self.joint else "Drive"
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        r = finite_number(f"{what}: drive gear_ratio", self.gear_ratio)
        if not r > 0:
            raise _bad(what, "gear_ratio", r, "must be > 0")
        set_("gear_ratio", r)
        for k in ("efficiency", "back_efficiency"):
            v = getattr(self, k)
            if v is None:
                continue
            v = finite_number(f"{what}: drive {k}", v)
            if not 0.0 < v <= 1.0:
                raise _bad(what, k, v, "must be in (0, 1]")
            set_(k, v)
        for k in ("rotor_inertia", "resistance"):
            set_(k, finite_number(f"{what}: drive {k}", getattr(self, k), minimum=0.0))
        for k in ("torque_constant", "peak_torque", "continuous_torque", "max_speed"):
            set_(k, _optional_positive(what, k, getattr(self, k)))
        set_("torque_speed", _curve(what, self.torque_speed))
        if (
            self.peak_torque is not None
            and self.continuous_torque is not None
            and self.continuous_torque > self.peak_torque
        ):
            raise _bad(
                what,
                "continuous_torque",
                self.continuous_torque,
                f"must be <= peak_torque ({self.peak_torque})",
            )

    # ---------------------------------------------------------------- derived
    @property
    def reflected_inertia(self) -> float:
        """r²·J_m [kg·m² or kg]: the rotor's inertia seen at the joint."""
        return self.gear_ratio**2 * self.rotor_inertia

    @property
    def eta_back(self) -> float:
        """η_b: the back-driving efficiency (``efficiency`` when not given)."""
        return self.efficiency if self.back_efficiency is None else self.back_efficiency

    def named(self, joint: str) -> Drive:
        """The same drive, with errors naming ``joint``."""
        return Drive(**{**self.as_dict(), "joint": joint})

    def as_dict(self) -> dict:
        """JSON-ready fields (the envelope as lists); the inverse of ``Drive(**d)``."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "joint"}
        if out["torque_speed"] is not None:
            out["torque_speed"] = [list(p) for p in out["torque_speed"]]
        return out

    def __eq__(self, other) -> bool:
        if not isinstance(other, Drive):
            return NotImplemented
        return self.as_dict() == other.as_dict()

    def __hash__(self) -> int:
        return hash(repr(sorted(self.as_dict().items())))


def envelope_torque(curve: tuple | None, speed: np.ndarray) -> np.ndarray:
    """The envelope's torque bound [N·m] at motor speeds ``speed`` [rad/s] (any shape; |ω|
    is used), inf where there is no curve (None)."""
    speed = np.abs(np.asarray(speed, dtype=float))
    if curve is None:
        return np.full(speed.shape, math.inf)
    w, t = np.array(curve, dtype=float).T
    return np.interp(speed, w, t)


#: |q̇| [rad/s or m/s] up to which a joint is at rest, and its drive counted as driving
#: (holding a load takes τ/(r·η)): float noise of a sampled stop (q̇ = −1e-16) must not
#: switch the efficiency.
REST_SPEED = 1e-9

#: Motor-side series of :func:`motor_side`: name -> unit.
MOTOR_SERIES = {
    "motor_torque": "N*m",
    "motor_speed": "rad/s",
    "current": "A",
    "electrical_power": "W",
}


def motor_side(drives: list, tau: np.ndarray, qd: np.ndarray) -> dict[str, np.ndarray]:
    """Motor torque, speed, current and electrical power of joint samples.

    Parameters
    ----------
    drives : n entries, a :class:`Drive` or None (a joint without a drive: NaN columns).
    tau : (N, n) joint torques τ_j [N·m or N].
    qd : (N, n) joint velocities q̇ [rad/s or m/s].

    Returns
    -------
    dict of (N, n) arrays (:data:`MOTOR_SERIES`)
        ``motor_torque`` τ_m = τ_j/(r·η) where τ_j·q̇ >= 0 (driving) or the joint is at
        rest (|q̇| <= :data:`REST_SPEED`), τ_j·η_b/r where τ_j·q̇ < 0 (back-driven) [N·m]; ``motor_speed`` ω_m = r·q̇ [rad/s]; ``current``
        i = τ_m/k_t [A] (NaN without k_t); ``electrical_power`` P_el = i²R + τ_m·ω_m [W]
        (the i²R term is 0 when R = 0, NaN when R > 0 and k_t is not given).
    """
    tau = np.asarray(tau, dtype=float)
    qd = np.asarray(qd, dtype=float)
    out = {k: np.full(tau.shape, np.nan) for k in MOTOR_SERIES}
    for j, d in enumerate(drives):
        if d is None:
            continue
        r = d.gear_ratio
        driving = (tau[:, j] * qd[:, j] >= 0.0) | (np.abs(qd[:, j]) <= REST_SPEED)
        tm = np.where(driving, tau[:, j] / (r * d.efficiency), tau[:, j] * d.eta_back / r)
        wm = r * qd[:, j]
        out["motor_torque"][:, j] = tm
        out["motor_speed"][:, j] = wm
        if d.torque_constant is not None:
            i = tm / d.torque_constant
            out["current"][:, j] = i
            copper = i * i * d.resistance
        else:
            copper = 0.0 if d.resistance == 0.0 else np.nan
        out["electrical_power"][:, j] = copper + tm * wm
    return out


def _trapezoid(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """∫ y dt over axis 0 by the trapezoidal rule on the samples (0 for one sample)."""
    if t.size < 2:
        return np.zeros(y.shape[1:])
    dt = np.diff(t)
    return np.einsum("k,k...->...", dt, 0.5 * (y[1:] + y[:-1]))


def cycle_rms(t: np.ndarray, x: np.ndarray, dwell: float = 0.0) -> np.ndarray:
    """RMS over a repeated cycle of samples ``x`` (N, n) at times ``t`` (N,) [s].

    sqrt((∫ x² dt + dwell·x_end²) / (T + dwell)), the integral by the trapezoidal rule on
    the samples and T = t_end − t_0: the cycle, then a dwell [s] (>= 0) holding the last
    sample (a rest-to-rest cycle ends at rest, where the last τ_m is the holding torque).
    A single sample with no dwell gives |x|.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    T = float(t[-1] - t[0]) + dwell
    if T <= 0:
        return np.abs(x[-1])
    return np.sqrt((_trapezoid(x * x, t) + dwell * x[-1] ** 2) / T)


def ratings(drives: list, key: str) -> np.ndarray:
    """(n,) the drive field ``key`` (a rating: ``peak_torque``, ``continuous_torque``,
    ``max_speed``) per joint, inf where a joint has no drive or no such rating."""
    vals = [None if d is None else getattr(d, key) for d in drives]
    return np.array([np.inf if v is None else v for v in vals], dtype=float)


def joint_side_bounds(drives: list) -> tuple[np.ndarray, np.ndarray]:
    """(effort, velocity) (n,) joint-side bounds that keep every drive within its peak
    torque and maximum speed: |τ_j| <= r·η·τ_peak (the driving case, the stricter one:
    back-driven, τ_m = τ_j·η_b/r allows |τ_j| up to r·τ_peak/η_b) and |q̇| <= ω_max/r;
    inf where a joint has no drive or no such rating."""
    n = len(drives)
    effort, velocity = np.full(n, np.inf), np.full(n, np.inf)
    for j, d in enumerate(drives):
        if d is None:
            continue
        if d.peak_torque is not None:
            effort[j] = d.gear_ratio * d.efficiency * d.peak_torque
        if d.max_speed is not None:
            velocity[j] = d.max_speed / d.gear_ratio
    return effort, velocity


def envelope_lines(d: Drive) -> list[tuple[float, float]]:
    """The torque-speed envelope of a drive as lines (slope s <= 0, intercept c > 0) with
    τ(ω) = min over lines of c + s·ω on ω >= 0, for a concave envelope (the linear form
    and the usual "flat, then falling" curves); [] without an envelope.

    Raises
    ------
    InputError
        When the envelope is not concave and non-increasing (it then is no intersection of
        half-planes: give it as a concave curve).
    """
    if d.torque_speed is None:
        return []
    w, t = np.array(d.torque_speed, dtype=float).T
    slopes = np.diff(t) / np.diff(w)
    if np.any(slopes > 0) or np.any(np.diff(slopes) > 1e-12 * max(1.0, abs(slopes).max())):
        raise InputError.broken(
            f"joint '{d.joint}': drive torque_speed" if d.joint else "Drive: torque_speed",
            [list(p) for p in d.torque_speed],
            "must be concave and non-increasing to be a constraint",
        )
    return [(float(s), float(ti - s * wi)) for s, wi, ti in zip(slopes, w[:-1], t[:-1])]
