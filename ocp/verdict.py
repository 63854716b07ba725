"""The verdict on a result: named checks, each with its value, its limit and whether it
passed, and ``ok`` only when every check passed.

A solve's verdict (:attr:`ocp.Solution.verdict`) has the checks ``converged``,
``residual`` (dynamics residual between the nodes within the tolerance), ``limits``
(every limit held on the dense samples) and, when the horizon is free, ``T at bound``.
The CLI and sweeps print a case's status from it: ``ok``, or the names of the checks
that failed.

Examples
--------
>>> sol = ocp.solve(problem)
>>> sol.verdict.ok, sol.verdict.status  # (True, 'ok') or e.g. (False, 'limits')
>>> print(sol.verdict)                  # one line per check
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

__all__ = ["Check", "Verdict"]

#: How a failed check whose name says what passing means reads in a status.
_FAILED_AS = {"converged": "not converged", "faster": "slower than its input"}


@dataclass(frozen=True)
class Check:
    """One named check of a result.

    Attributes
    ----------
    name : str
        What is checked (e.g. ``"residual"``).
    passed : bool
        Whether it held.
    value : float
        The measured value (e.g. the relative residual; NaN when not measured).
    limit : float
        What the value had to stay within (NaN when the check is a yes/no).
    message : str
        One plain sentence: what was measured against what, and what to do if it failed.
    """

    name: str
    passed: bool
    value: float = math.nan
    limit: float = math.nan
    message: str = ""

    def as_dict(self) -> dict:
        """The check as a JSON-ready dict (NaN becomes None)."""
        out = asdict(self)
        for k in ("value", "limit"):
            if not math.isfinite(out[k]):
                out[k] = None if math.isnan(out[k]) else str(out[k])
        return out


@dataclass(frozen=True)
class Verdict:
    """Every check of a result; true in a boolean context when all passed.

    Attributes
    ----------
    checks : tuple of Check
        In the order they were made.
    """

    checks: tuple = ()

    @property
    def ok(self) -> bool:
        """True when every check passed."""
        return all(c.passed for c in self.checks)

    @property
    def failed(self) -> tuple:
        """The checks that did not pass."""
        return tuple(c for c in self.checks if not c.passed)

    @property
    def status(self) -> str:
        """``"ok"``, or what failed, joined by ``", "`` (e.g. ``"limits"``): each failed
        check's name, except that a failed ``converged`` check reads ``"not converged"``."""
        if self.ok:
            return "ok"
        return ", ".join(_FAILED_AS.get(c.name, c.name) for c in self.failed)

    @property
    def message(self) -> str:
        """``"ok"`` or the failed checks' messages, one sentence each, joined by ``"; "``."""
        return "ok" if self.ok else "; ".join(c.message for c in self.failed)

    def __getitem__(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(f"no check {name!r}; the checks are {[c.name for c in self.checks]}")

    def __contains__(self, name: object) -> bool:
        return any(c.name == name for c in self.checks)

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        lines = [f"verdict: {self.status}"]
        lines += [f"  {'ok  ' if c.passed else 'FAIL'} {c.name}: {c.message}" for c in self.checks]
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """{"ok", "status", "checks": [...]}, JSON-ready."""
        return {
            "ok": self.ok,
            "status": self.status,
            "checks": [c.as_dict() for c in self.checks],
        }

    @classmethod
    def from_dict(cls, data: dict) -> Verdict:
        """The Verdict of :meth:`as_dict`'s ``data`` (None is NaN, "inf" is infinity)."""

        def number(v) -> float:
            return math.nan if v is None else float(v)

        return cls(
            tuple(
                Check(
                    str(c["name"]),
                    bool(c["passed"]),
                    number(c.get("value")),
                    number(c.get("limit")),
                    str(c.get("message", "")),
                )
                for c in data.get("checks", ())
            )
        )
