"""Limit verdicts of a torque table: one :class:`JointVerdict` per joint, gathered in a
:class:`LimitCheck` (what :meth:`ocp.tables.table.TorqueTable.check` returns)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class JointVerdict:
    """Limit verdict of one joint. ``violations``: :class:`ocp.limit_checks.Violation`
    records of kind "effort", "velocity", "passive" or a drive rating ("motor_torque",
    "motor_speed", "motor_envelope", "motor_rms"). ``motor``: with a drive, its peak
    |τ_m| [N·m], RMS τ_m [N·m] and peak |ω_m| [rad/s] with their ratings (None: none)."""

    joint: str
    ok: bool
    peak_torque: float
    effort_limit: float
    peak_velocity: float
    velocity_limit: float
    violations: tuple = ()
    motor: dict | None = None

    def _motor_text(self) -> str:
        m = self.motor
        if m is None:
            return ""
        of = lambda r: "" if r is None else f" of {r:.4g}"  # noqa: E731
        return (
            f"; motor: peak |τ_m| {m['peak_torque']:.4g}{of(m['peak_torque_rating'])}, "
            f"RMS {m['rms_torque']:.4g}{of(m['continuous_torque'])}, "
            f"peak |ω_m| {m['peak_speed']:.4g}{of(m['max_speed'])}"
        )

    def message(self) -> str:
        if self.ok:
            return (
                f"{self.joint}: ok (peak |τ| {self.peak_torque:.4g} of {self.effort_limit:.4g}, "
                f"peak |q̇| {self.peak_velocity:.4g} of {self.velocity_limit:.4g}"
                f"{self._motor_text()})"
            )
        parts = []
        for v in self.violations:
            if v.kind == "passive":
                parts.append(
                    f"passive joint needs |τ| up to {abs(v.worst):.4g} at t = {v.t_worst:.4g} s"
                )
                continue
            if v.kind == "motor_rms":
                parts.append(
                    f"motor_rms: RMS τ_m {v.worst:.4g} above the continuous rating "
                    f"{v.limit:.4g} by {v.excess:.4g} ({100 * v.excess_ratio:.2f} %) over the "
                    f"cycle (largest |τ_m| at t = {v.t_worst:.4g} s)"
                )
                continue
            parts.append(
                f"{v.kind} limit {v.limit:.4g} exceeded by {v.excess:.4g} "
                f"({100 * v.excess_ratio:.2f} %) at t = {v.t_worst:.4g} s "
                f"(beyond it from {v.t_first:.4g} to {v.t_last:.4g} s, {v.n_samples} samples)"
            )
        return f"{self.joint}: " + "; ".join(parts)


@dataclass(frozen=True)
class LimitCheck:
    """Verdicts of :meth:`TorqueTable.check`: ``ok`` and one :class:`JointVerdict` per joint."""

    ok: bool
    joints: tuple
    binding: dict = field(default_factory=dict)

    @property
    def violations(self) -> list[dict]:
        return [v.as_dict() for j in self.joints for v in j.violations]

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        head = "all joints within their limits" if self.ok else "limits exceeded"
        b = self.binding
        if b and np.isfinite(b.get("ratio", -np.inf)):
            head += (
                f" (binding: {b['kind']} of joint '{b['joint']}' at "
                f"{100 * b['ratio']:.2f} % of its limit, t = {b['t']:.4g} s)"
            )
        return head + "\n" + "\n".join("  " + j.message() for j in self.joints)


__all__ = ["JointVerdict", "LimitCheck"]
