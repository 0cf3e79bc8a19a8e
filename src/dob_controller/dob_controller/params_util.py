"""Frozen parameter dataclasses <-> flat ROS parameter values (no ROS).

One builder for every package: dotted names (``prefix + field``, nested
dataclasses add ``field.``), values coerced to the type of the default
(``int`` stays an integer, lists become tuples, booleans must be booleans),
and a :class:`ParameterError` that names the ROS parameter.
"""

from __future__ import annotations

import dataclasses

from dob_controller.core.validation import ParameterError


def flatten(obj, prefix: str = "") -> dict:
    """Dotted name -> value of every leaf field of a (nested) dataclass instance."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out.update(flatten(v, prefix + f.name + "."))
        else:
            out[prefix + f.name] = v
    return out


def _coerce(default, value, name: str):
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(name, f"must be true/false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
            raise ParameterError(name, f"must be an integer, got {value!r}")
        return int(value)
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(name, f"must be a number, got {value!r}")
        return float(value)
    if isinstance(default, tuple):
        if isinstance(value, str) or not hasattr(value, "__len__"):
            raise ParameterError(name, f"must be a list, got {value!r}")
        return tuple(value)
    if isinstance(default, str):
        return str(value)
    return value


def build(default, values: dict, prefix: str = ""):
    """A copy of ``default`` with the dotted ``values`` applied; validation errors name the parameter."""
    kwargs = {}
    for f in dataclasses.fields(default):
        name = prefix + f.name
        v = getattr(default, f.name)
        if dataclasses.is_dataclass(v):
            kwargs[f.name] = build(v, values, name + ".")
        elif name in values:
            kwargs[f.name] = _coerce(v, values[name], name)
    try:
        return dataclasses.replace(default, **kwargs)
    except ParameterError as exc:
        if exc.name.startswith(prefix) or "." in exc.name:
            raise
        raise ParameterError(prefix + exc.name, str(exc).split(": ", 1)[-1]) from None
    except TypeError as exc:
        raise ParameterError(prefix.rstrip(".") or "parameters", str(exc)) from None


def build_dataclass(cls, values: dict, prefix: str, **extra):
    """cls with the ``prefix``-ed values applied; ``extra`` fields are fixed (not parameters)."""
    values = {k: v for k, v in values.items() if not (k.startswith(prefix) and k[len(prefix):] in extra)}
    return build(cls(**extra), values, prefix)
