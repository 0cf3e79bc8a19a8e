"""Checks used by the frozen parameter dataclasses of every package.

Each raises :class:`ParameterError` naming the offending parameter, so a node
can refuse to configure with a message a user can act on.
"""

from __future__ import annotations

import math
from collections.abc import Iterable


class ParameterError(ValueError):
    """A parameter value is invalid; ``name`` is the parameter's name."""

    def __init__(self, name: str, message: str):
        super().__init__(f"parameter '{name}': {message}")
        self.name, self.message = name, message

    def __reduce__(self):
        # Picklable with both arguments: a campaign worker raising one must not kill the pool.
        return (type(self), (self.name, self.message))


def require_finite(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise ParameterError(name, f"must be a finite number, got {value!r}")


def require_positive(name: str, value: float) -> None:
    require_finite(name, value)
    if value <= 0.0:
        raise ParameterError(name, f"must be > 0, got {value!r}")


def require_non_negative(name: str, value: float) -> None:
    require_finite(name, value)
    if value < 0.0:
        raise ParameterError(name, f"must be >= 0, got {value!r}")


def require_in_range(name: str, value: float, low: float, high: float) -> None:
    require_finite(name, value)
    if not low <= value <= high:
        raise ParameterError(name, f"must be in [{low}, {high}], got {value!r}")


def require_all_positive(name: str, values: Iterable[float]) -> None:
    values = tuple(values)
    for i, value in enumerate(values):
        require_positive(f"{name}[{i}]", value)
