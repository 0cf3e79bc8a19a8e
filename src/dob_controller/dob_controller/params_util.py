"""Build a frozen parameter dataclass from flat ROS parameter values (no ROS)."""

from __future__ import annotations

import dataclasses

from dob_controller.core.validation import ParameterError


def build_dataclass(cls, values: dict, prefix: str, **extra):
    """cls(**values) with a ParameterError that names the ROS parameter (prefix + field)."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in extra:
            kwargs[f.name] = extra[f.name]
        elif prefix + f.name in values:
            value = values[prefix + f.name]
            kwargs[f.name] = tuple(value) if isinstance(value, (list, tuple)) or (
                hasattr(value, "tolist") and not isinstance(value, str)) else value
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        message = str(exc).split(": ", 1)[-1]
        raise ParameterError(prefix + exc.name, message) from None
