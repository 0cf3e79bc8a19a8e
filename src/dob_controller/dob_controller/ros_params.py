"""Declare ROS parameters from a frozen parameter dataclass and build it back.

Defaults come from the dataclass, descriptions from a dict, so the YAML, the
node and the core can never disagree on a name or a default. Tuples map to
ROS arrays. Building back is dob_controller.params_util.build_dataclass
(no ROS), so its __post_init__ validation is the single check.
"""

from __future__ import annotations

import dataclasses

from rcl_interfaces.msg import ParameterDescriptor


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
