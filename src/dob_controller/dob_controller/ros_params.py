"""Declare ROS parameters from a frozen parameter dataclass and build it back.

Defaults come from the dataclass, descriptions from a dict, so the YAML, the
node and the core can never disagree on a name or a default. Tuples map to
ROS arrays. Building goes through the dataclass, so its __post_init__
validation is the single check (a ParameterError names the ROS parameter).
"""

from __future__ import annotations

import dataclasses

from rcl_interfaces.msg import ParameterDescriptor

from dob_controller.core.validation import ParameterError


def _ros_value(value):
    if isinstance(value, tuple):
        return [float(v) for v in value]
    return value


def declare_dataclass(node, prefix: str, default, docs: dict, skip=()) -> None:
    for f in dataclasses.fields(default):
        if f.name in skip or dataclasses.is_dataclass(getattr(default, f.name)):
            continue
        node.declare_parameter(
            prefix + f.name, _ros_value(getattr(default, f.name)),
            ParameterDescriptor(description=docs.get(f.name, f.name)))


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


def current_values(node, names) -> dict:
    return {name: node.get_parameter(name).value for name in names}
