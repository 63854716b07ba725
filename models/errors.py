"""The one exception base of the toolkit and its input-error type.

Every exception that :mod:`models` and :mod:`ocp` define derives from :class:`RobotOcpError`.
Errors about bad input are :class:`InputError`, a ``ValueError`` that carries the
``field`` it is about, the offending ``value`` and the ``rule`` that value breaks, so that a
caller (the spec adapter, a GUI) can point at the input without parsing the message.
Runtime failures (a compiler missing, an unsafe cache, an integrator giving up) keep their
own subclasses.

Examples
--------
>>> from models.errors import InputError
>>> e = InputError("link 'upper_arm': inertia not positive definite",
...                field="link 'upper_arm': inertia", value=None, rule="positive definite")
>>> isinstance(e, ValueError), e.field
(True, "link 'upper_arm': inertia")

Most messages read ``"<field> <rule>, got <value>"``; :meth:`InputError.broken` builds those:

>>> e = InputError.broken("Problem: T", -1.0, "must be > 0")
>>> str(e), e.field, e.value, e.rule
('Problem: T must be > 0, got -1.0', 'Problem: T', -1.0, 'must be > 0')
"""

from __future__ import annotations

from typing import Any

__all__ = ["RobotOcpError", "InputError"]

_REPR: Any = object()  # default of InputError.broken(got=...): show repr(value)


class RobotOcpError(Exception):
    """Base of every exception raised on purpose by :mod:`models` and :mod:`ocp`."""


class InputError(RobotOcpError, ValueError):
    """Bad input to a public entry point.

    Parameters
    ----------
    message : the full message, as printed (e.g. ``"Problem: T must be > 0, got -1"``).
    field : what the input is (``"Problem: T"``, ``"joint 'j1': limit velocity"``).
    value : the value given (or the offending entry of it).
    rule : the rule it breaks, in words (``"must be > 0"``).
    """

    def __init__(
        self, message: str, *, field: str | None = None, value: Any = None, rule: str | None = None
    ):
        super().__init__(message)
        self.field = field
        self.value = value
        self.rule = rule

    @classmethod
    def _made(
        cls, message: str, field: str, value: Any, rule: str | None, default: str
    ) -> InputError:
        """The InputError of ``message`` with ``rule``, or ``default`` when it is None."""
        return cls(message, field=field, value=value, rule=default if rule is None else rule)

    @classmethod
    def broken(cls, field: str, value: Any, rule: str, *, got: Any = _REPR) -> InputError:
        """The InputError ``f"{field} {rule}, got {got}"`` about ``field``, ``value`` and ``rule``.

        ``got`` is what the message shows after "got" (formatted with ``str``, e.g.
        ``type(value).__name__`` or ``f"shape {a.shape}"``); by default ``repr(value)``.
        """
        shown = f"{value!r}" if got is _REPR else f"{got}"
        return cls(f"{field} {rule}, got {shown}", field=field, value=value, rule=rule)

    @classmethod
    def at(cls, field: str, detail: str, value: Any, rule: str) -> InputError:
        """The InputError ``f"{field}: {detail}"``: a message that names the field first."""
        return cls(f"{field}: {detail}", field=field, value=value, rule=rule)

    @classmethod
    def unknown(
        cls,
        where: str,
        kind: str,
        value: Any,
        known: Any,
        *,
        field: str,
        listed: str = "known",
        rule: str | None = None,
    ) -> InputError:
        """The InputError ``f"{where}: unknown {kind} '{value}' ({listed}: {known})"``.

        ``rule`` defaults to ``f"must be one of {known}"``.
        """
        message = f"{where}: unknown {kind} '{value}' ({listed}: {known})"
        return cls._made(message, field, value, rule, f"must be one of {known}")

    @classmethod
    def not_one_of(cls, field: str, value: Any, choices: Any) -> InputError:
        """The InputError ``f"{field} must be one of {choices}, got {value!r}"`` (rule
        ``f"one of {choices}"``)."""
        return cls(
            f"{field} must be one of {choices}, got {value!r}",
            field=field,
            value=value,
            rule=f"one of {choices}",
        )

    @classmethod
    def wrong_type(
        cls, field: str, value: Any, expected: str, *, rule: str | None = None
    ) -> InputError:
        """The InputError ``f"{field} must be {expected}, got {type(value).__name__}"``.

        ``rule`` defaults to ``f"must be {expected}"``.
        """
        message = f"{field} must be {expected}, got {type(value).__name__}"
        return cls._made(message, field, value, rule, f"must be {expected}")

    @classmethod
    def not_numeric(
        cls, field: str, value: Any, *, rule: str = "numeric", show: bool = True, note: str = ""
    ) -> InputError:
        """The InputError ``f"{field} must be numeric{note}, got {value!r}"`` (without the
        ``", got ..."`` when not ``show``)."""
        got = f", got {value!r}" if show else ""
        return cls(f"{field} must be numeric{note}{got}", field=field, value=value, rule=rule)

    @classmethod
    def bad_shape(
        cls, field: str, value: Any, shape: Any, got: Any, *, rule: str | None = None
    ) -> InputError:
        """The InputError ``f"{field} must have shape {shape}, got {got}"``.

        ``got`` is the text after "got" (``a.shape`` or ``f"shape {a.shape}"``); ``rule``
        defaults to ``f"must have shape {shape}"``.
        """
        message = f"{field} must have shape {shape}, got {got}"
        return cls._made(message, field, value, rule, f"must have shape {shape}")

    @classmethod
    def of(cls, where: str, name: str, detail: str, value: Any, rule: str) -> InputError:
        """The InputError ``f"{where}: {detail}"`` about the field ``f"{where}: {name}"``."""
        return cls(f"{where}: {detail}", field=f"{where}: {name}", value=value, rule=rule)

    @classmethod
    def no_such(
        cls, where: str, kind: str, value: Any, known: Any, *, field: str, listed: str, rule: str
    ) -> InputError:
        """The InputError ``f"{where}: {kind} '{value}' does not exist ({listed}: {known})"``."""
        message = f"{where}: {kind} '{value}' does not exist ({listed}: {known})"
        return cls(message, field=field, value=value, rule=rule)

    @classmethod
    def joint_count(cls, field: str, what: str, got: int, n: int) -> InputError:
        """The InputError ``f"{what} has {got} joints, the model has {n}"`` about ``field``
        (value ``got``, rule ``f"{n} joints, as the model"``)."""
        message = f"{what} has {got} joints, the model has {n}"
        return cls(message, field=field, value=got, rule=f"{n} joints, as the model")

    @classmethod
    def not_both(
        cls,
        where: str | None,
        first: str,
        second: str,
        *,
        field: str,
        rule: str = "not both",
        value: Any = None,
    ) -> InputError:
        """The InputError ``f"{where}: give {first} or {second}, not both"`` (no ``where: ``
        when ``where`` is None)."""
        message = f"give {first} or {second}, not both"
        message = message if where is None else f"{where}: {message}"
        return cls(message, field=field, value=value, rule=rule)

    @classmethod
    def not_dynamics(cls, field: str, value: Any, *, rule: str | None = None) -> InputError:
        """:meth:`wrong_type` for a ``models.Dynamics`` argument: ``f"{field} must be a
        models.Dynamics (from models.derive), got {type(value).__name__}"``."""
        return cls.wrong_type(field, value, "a models.Dynamics (from models.derive)", rule=rule)

    @classmethod
    def no_parameters(
        cls,
        where: str,
        model: str,
        value: Any,
        *,
        hint: str = "",
        rule: str = "only for a model with parameters",
    ) -> InputError:
        """The InputError ``f"{where}: model '{model}' has no parameters{hint}, but p was
        given"`` about ``f"{where}: p"``."""
        message = f"{where}: model '{model}' has no parameters{hint}, but p was given"
        return cls(message, field=f"{where}: p", value=value, rule=rule)
