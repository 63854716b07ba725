"""The drives' ratings as constraints of a :class:`~ocp.Problem` (:class:`DriveLimits`).

``constraints=[ocp.DriveLimits()]`` imposes, for every joint whose :class:`models.Drive`
has the rating:

* peak torque and maximum speed, as the joint-side bounds |τ| <= r·η·τ_peak and
  |q̇| <= ω_max/r (:func:`models.drives.joint_side_bounds`) folded into the Problem's
  limits (so they are enforced and checked at 1 kHz as every limit is);
* the torque-speed envelope, as a path constraint: for each line τ = c + s·ω (s <= 0) of
  a concave envelope, |τ_m| − s·|ω_m| <= c, i.e. the four rows ±τ_m ± |s|·ω_m <= c;
* the continuous rating, as one integral row per joint:
  ∫ τ_m² dt + dwell·τ_m(T)² <= τ_c²·(T + dwell), by the method's own quadrature (the
  one of the cost), so the RMS over the cycle and a dwell holding the final pose
  is within τ_c.

τ_m is taken as τ/(r·η), the driving case: the larger of the two conventions of
:mod:`models.drives`, so these constraints are conservative where the joint back-drives.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as cs
import numpy as np

from models.drives import envelope_lines, joint_side_bounds
from models.errors import InputError
from models.validation import positive

__all__ = ["DriveLimits", "RMSRows", "drive_bounds", "envelope_function", "rms_rows"]


@dataclass(frozen=True)
class DriveLimits:
    """The drives' ratings as constraints (see the module docstring).

    Parameters
    ----------
    peak, speed, envelope, rms : bool
        Which ratings to impose (all by default): peak torque, maximum speed, the
        torque-speed envelope, the continuous (RMS) rating.
    dwell : float
        [s] >= 0: a dwell after the motion, holding the final pose, that the RMS includes.
    """

    peak: bool = True
    speed: bool = True
    envelope: bool = True
    rms: bool = True
    dwell: float = 0.0

    def __post_init__(self):
        for k in ("peak", "speed", "envelope", "rms"):
            v = getattr(self, k)
            if not isinstance(v, (bool, np.bool_)):
                raise InputError.broken(f"DriveLimits: {k}", v, "must be True or False")
        object.__setattr__(
            self, "dwell", positive("DriveLimits: dwell", self.dwell, allow_zero=True)
        )


@dataclass(frozen=True)
class RMSRows:
    """The integral rows of the continuous ratings: joints, 1/(r·η) and τ_c [N·m] each,
    and the dwell [s]."""

    joints: tuple
    scale: tuple
    rating: tuple
    dwell: float


def _drives(where: str, robot) -> list:
    if not robot.has_drives:
        raise InputError(
            f"{where}: the robot '{robot.name}' has no drives (give its joints a models.Drive)",
            field=where,
            value=None,
            rule="a robot with drives",
        )
    return robot.drives


def drive_bounds(robot, c: DriveLimits) -> dict:
    """The Limits changes (``effort``, ``velocity`` (n,)) of the peak and speed ratings."""
    eff, vel = joint_side_bounds(_drives("Problem: DriveLimits", robot))
    out = {}
    if c.peak:
        out["effort"] = eff
    if c.speed:
        out["velocity"] = vel
    return out


def envelope_function(robot, c: DriveLimits):
    """(function(q, qd, qdd, tau, t), upper (k,)) of the envelope rows, or None if no
    driven, actuated joint has an envelope (or ``c.envelope`` is False)."""
    if not c.envelope:
        return None
    rows = []  # (joint, r, 1/(r η), |s|, c)
    for j, (joint, d) in enumerate(zip(robot.joints, _drives("Problem: DriveLimits", robot))):
        if d is None or not joint.actuated:
            continue
        for s, b in envelope_lines(d):
            rows.append((j, d.gear_ratio, 1.0 / (d.gear_ratio * d.efficiency), -s, b))
    if not rows:
        return None
    upper = np.repeat([b for *_, b in rows], 4)

    def envelope(q, qd, qdd, tau, t):
        out = []
        for j, r, k, s, _ in rows:
            tm, wm = k * tau[j], r * qd[j]
            out += [tm + s * wm, tm - s * wm, -tm + s * wm, -tm - s * wm]
        return cs.vertcat(*out)

    return envelope, upper


def rms_rows(robot, c: DriveLimits) -> RMSRows | None:
    """The continuous ratings to impose, or None."""
    if not c.rms:
        return None
    drives = _drives("Problem: DriveLimits", robot)
    sel = [
        j
        for j, (joint, d) in enumerate(zip(robot.joints, drives))
        if d is not None and joint.actuated and d.continuous_torque is not None
    ]
    if not sel:
        return None
    return RMSRows(
        tuple(sel),
        tuple(1.0 / (drives[j].gear_ratio * drives[j].efficiency) for j in sel),
        tuple(drives[j].continuous_torque for j in sel),
        c.dwell,
    )
