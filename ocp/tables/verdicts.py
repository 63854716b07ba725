"""Limit verdicts of a torque table: one :class:`JointVerdict` per joint, gathered in a
:class:`LimitCheck` (what :meth:`ocp.tables.table.TorqueTable.check` returns)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JointVerdict:
    """Limit verdict of one joint. ``violations``: :class:`ocp.limit_checks.Violation`
    records of kind "effort", "velocity" or "passive"."""

    joint: str
    ok: bool
    peak_torque: float
    effort_limit: float
    peak_velocity: float
    velocity_limit: float
    violations: tuple = ()

    def message(self) -> str:
        if self.ok:
            return (
                f"{self.joint}: ok (peak |τ| {self.peak_torque:.4g} of {self.effort_limit:.4g}, "
                f"peak |q̇| {self.peak_velocity:.4g} of {self.velocity_limit:.4g})"
            )
        parts = []
        for v in self.violations:
            if v.kind == "passive":
                parts.append(
                    f"passive joint needs |τ| up to {abs(v.worst):.4g} at t = {v.t_worst:.4g} s"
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

    @property
    def violations(self) -> list[dict]:
        return [v.as_dict() for j in self.joints for v in j.violations]

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        head = "all joints within their limits" if self.ok else "limits exceeded"
        return head + "\n" + "\n".join("  " + j.message() for j in self.joints)


__all__ = ["JointVerdict", "LimitCheck"]
