"""Frozen parameter dataclasses <-> flat ROS parameter values, and their documentation (no ROS).

One builder for every package: dotted names (``prefix + field``, nested
dataclasses add ``field.``), values coerced to the type of the default
(integers are accepted for float fields, lists become tuples, booleans must
be booleans), and a :class:`ParameterError` that names the ROS parameter.
The dataclass's ``__post_init__`` is the single validation.

Every ROS parameter is also described by a :class:`Doc`: its meaning, its
unit (derived from the name's suffix, :func:`unit_of`), an optional range
(what ``ros2 param describe`` shows and rclpy checks before our own
validation) and whether it may change while the node runs. A
:class:`ParamSpec` is the flat result: name, default, doc. The ROS side
(``precland_common.ros.params``) declares parameters from these specs;
``load_params_file`` reads the same config/*.yaml files the nodes read.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from precland_common.core.validation import ParameterError


# -- building dataclasses from flat values ------------------------------------------------------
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


def coerce(default, value, name: str):
    """``value`` as the type of ``default``; ParameterError naming ``name`` if it cannot be."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(name, f"must be true/false, got {value!r}")
        return value
    if isinstance(default, int):
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value != int(value)):
            raise ParameterError(name, f"must be an integer, got {value!r}")
        return int(value)
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(name, f"must be a number, got {value!r}")
        return float(value)
    if isinstance(default, tuple):
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            raise ParameterError(name, f"must be a list, got {value!r}")
        if default and all(isinstance(d, float) for d in default):
            return tuple(coerce(0.0, v, f"{name}[{i}]") for i, v in enumerate(value))
        return tuple(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ParameterError(name, f"must be a string, got {value!r}")
        return value
    return value


def _field_default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _construct(cls, kwargs: dict, prefix: str):
    """cls(**kwargs) with its validation errors named as dotted ROS parameters (``prefix`` + field)."""
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        if exc.name.startswith(prefix) or "." in exc.name:
            raise
        raise ParameterError(prefix + exc.name, str(exc).split(": ", 1)[-1]) from None
    except TypeError as exc:
        raise ParameterError(prefix.rstrip(".") or "parameters", str(exc)) from None


def build(default, values: dict, prefix: str = ""):
    """A copy of ``default`` with the dotted ``values`` applied; validation errors name the parameter."""
    kwargs = {}
    for f in dataclasses.fields(default):
        name = prefix + f.name
        v = getattr(default, f.name)
        if dataclasses.is_dataclass(v):
            kwargs[f.name] = build(v, values, name + ".")
        elif name in values:
            kwargs[f.name] = coerce(v, values[name], name)
    return _construct(lambda **kw: dataclasses.replace(default, **kw), kwargs, prefix)


def build_dataclass(cls, values: dict, prefix: str, **extra):
    """cls from the ``prefix``-ed values over the field defaults; ``extra`` fields are fixed (not parameters).

    Built in one go, so the defaults are never validated against ``extra`` on their own (a
    user's rate_hz of 100 Hz with matching gains must not be refused for the default gains).
    """
    kwargs = dict(extra)
    for f in dataclasses.fields(cls):
        if f.name in extra:
            continue
        name = prefix + f.name
        default = _field_default(f)
        if dataclasses.is_dataclass(default):
            kwargs[f.name] = build(default, values, name + ".")
        elif name in values and default is not dataclasses.MISSING:
            kwargs[f.name] = coerce(default, values[name], name)
    return _construct(cls, kwargs, prefix)


# -- parameter files --------------------------------------------------------------------------
def _flatten_tree(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten_tree(value, name + "."))
        else:
            out[name] = value
    return out


def node_section_keys(data, node_name: str, namespace: str = "/") -> list[str]:
    """The sections of a parameter file that rclpy applies to ``node_name`` in ``namespace``,
    wildcard first (the node's own then override it), as rcl matches them: '/**', '/**/<node>'
    (any namespace: our config files), '<node>' and '/<node>' (root namespace only), and
    '<namespace>/<node>'. A bare '<node>:' key is NOT applied to a node in a namespace."""
    if not isinstance(data, dict):
        return []
    ns = "/" + namespace.strip("/")
    full = f"{ns.rstrip('/')}/{node_name}"
    ordered = ["/**", f"/**/{node_name}"] + ([node_name, f"/{node_name}"] if ns == "/" else [full])
    return [k for k in ordered if k in data]


def load_params_file(path: Path, node_name: str) -> dict:
    """Flat ``{dotted.name: value}`` of ``node_name``'s ros__parameters in a ROS 2 parameter file.

    The in-process closed loop and the benchmarks read the same config/*.yaml as the nodes,
    through this one reader, so a tuned value can never differ between `ros2 run` and a campaign.
    """
    import yaml  # python3-yaml; imported here so the rest of the module needs numpy only

    data = yaml.safe_load(Path(path).read_text()) or {}
    sections = [data[key] for key in node_section_keys(data, node_name)]
    sections = [s["ros__parameters"] for s in sections if isinstance(s, dict) and "ros__parameters" in s]
    if not sections:
        raise KeyError(f"{path}: no '/**/{node_name}: ros__parameters:' section")
    out = {}
    for section in sections:
        out.update(_flatten_tree(section))
    return out


# -- documentation, units, ranges --------------------------------------------------------------
# Name suffix -> unit, longest suffix first (the project writes units into names: STYLE.md).
_UNIT_SUFFIXES = (
    ("_dn_at_1m", "DN px^2"), ("_px_m2", "px m^2"), ("_rad2ps2", "rad^2/s^2"), ("_m2ps2", "m^2/s^2"),
    ("_per_s2", "1/s^2"), ("_per_s", "1/s"), ("_radps2", "rad/s^2"), ("_radps", "rad/s"),
    ("_degps", "deg/s"), ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_kgm2", "kg m^2"), ("_kg", "kg"),
    ("_hz", "Hz"), ("_deg", "deg"), ("_rad", "rad"), ("_m2", "m^2"), ("_px", "px"), ("_dn", "DN"),
    ("_n", "N"), ("_s", "s"), ("_m", "m"),
)
DIMENSIONLESS = "-"


def unit_of(name: str) -> str | None:
    """Unit written into a parameter name's suffix (``descent_rate_max_mps`` -> m/s), else None."""
    leaf = name.rsplit(".", 1)[-1]
    for suffix, unit in _UNIT_SUFFIXES:
        if leaf.endswith(suffix):
            return unit
    return None


@dataclass(frozen=True)
class Doc:
    """What a user needs to know about one parameter.

    ``low``/``high``: inclusive bounds a valid value lies in (None: unbounded on that side);
    the dataclass's own validation may be stricter (e.g. > 0 where low is 0). ``runtime``:
    the node applies a change while running, without resetting any filter or observer state;
    otherwise the parameter is read-only after start-up (a lifecycle node may instead allow it
    while unconfigured; ``read_only`` forbids that too). ``unit``: overrides the unit derived
    from the name (``-`` for dimensionless numbers).
    """

    text: str
    low: float | None = None
    high: float | None = None
    runtime: bool = False
    unit: str | None = None
    choices: tuple = ()
    read_only: bool = False  # read once at start-up, whatever the node's lifecycle


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: object
    doc: Doc

    @property
    def unit(self) -> str | None:
        if self.doc.unit is not None:
            return self.doc.unit
        return unit_of(self.name)

    @property
    def description(self) -> str:
        unit = self.unit
        return f"{self.doc.text} [{unit}]" if unit and unit != DIMENSIONLESS else self.doc.text

    def constraints(self, static_text: str = "read-only after start-up") -> str:
        """Human-readable validity, for ParameterDescriptor.additional_constraints."""
        d = self.doc
        parts = []
        if d.choices:
            parts.append("one of: " + ", ".join(str(c) for c in d.choices))
        if d.low is not None and d.high is not None:
            parts.append(f"in [{d.low:g}, {d.high:g}]")
        elif d.low is not None:
            parts.append(f">= {d.low:g}")
        elif d.high is not None:
            parts.append(f"<= {d.high:g}")
        parts.append("can change at run time" if d.runtime else static_text)
        return "; ".join(parts)


def specs(default, docs: dict, prefix: str = "", skip=()) -> list[ParamSpec]:
    """One ParamSpec per leaf field of the dataclass instance ``default`` (nested: dotted names).

    ``docs`` maps field names (without ``prefix``) to a Doc or a plain description string;
    a field without an entry is an error, so no parameter goes undocumented.
    """
    out = []
    for name, value in flatten(default).items():
        if name in skip:
            continue
        doc = docs.get(name)
        if doc is None:
            raise KeyError(f"parameter '{prefix}{name}' has no description")
        out.append(ParamSpec(prefix + name, value, Doc(doc) if isinstance(doc, str) else doc))
    return out
