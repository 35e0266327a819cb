"""Validation helpers shared by the actuator parameter dataclasses (private).

Each helper reads one field of a frozen dataclass, coerces it to ``float`` and raises
:class:`~hydroarm.errors.ParameterError` naming the class, the field, the expected range and the
bad value.
"""

from __future__ import annotations

import math
import numbers

from hydroarm.errors import ParameterError


def real(owner: object, name: str) -> float:
    """Coerce ``owner.name`` to a finite float, or raise ParameterError."""
    value = getattr(owner, name)
    where = f"{type(owner).__name__}.{name}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{where} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{where} must be finite, got {value!r}")
    object.__setattr__(owner, name, v)
    return v


def positive(owner: object, name: str, unit: str) -> float:
    """``owner.name`` as a float > 0."""
    v = real(owner, name)
    if not v > 0.0:
        raise ParameterError(f"{type(owner).__name__}.{name} must be > 0 [{unit}], got {v!r}")
    return v


def nonnegative(owner: object, name: str, unit: str) -> float:
    """``owner.name`` as a float >= 0."""
    v = real(owner, name)
    if not v >= 0.0:
        raise ParameterError(f"{type(owner).__name__}.{name} must be >= 0 [{unit}], got {v!r}")
    return v


def fail(owner: object, message: str) -> None:
    """Raise ParameterError prefixed with the class name."""
    raise ParameterError(f"{type(owner).__name__}: {message}")


class Replaceable:
    """Mixin: ``obj.replace(field=value, ...)`` returns a validated modified copy."""

    __slots__ = ()

    def replace(self, **changes: object):
        """A copy with some fields changed (validated again); unknown names raise."""
        import dataclasses

        names = [f.name for f in dataclasses.fields(self)]  # type: ignore[arg-type]
        unknown = sorted(set(changes) - set(names))
        if unknown:
            raise ParameterError(
                f"{type(self).__name__} has no field(s) {unknown}; valid fields: {names}"
            )
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]
