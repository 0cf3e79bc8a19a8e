"""One parameter path for every node: declare from core specs, validate every change through the core.

:class:`NodeParameters` declares a node's parameters from
:class:`precland_common.core.params.ParamSpec` (default, description with
unit, range, read-only flag), builds the node's core objects from them once,
and then guards every later change:

* integers are accepted for float parameters (and integer lists for float
  lists), at start-up (``-p rate_hz:=400``, a YAML ``4``) and at run time
  (``ros2 param set ... rate_hz 400``): they are stored as doubles;
* parameters the node cannot change while running are declared ``read_only``:
  rclpy refuses them with "Trying to set a read-only parameter";
* a change is validated by building the core objects from all current values
  with the change applied (the dataclasses' ``__post_init__`` is the single
  check); a refusal returns the ParameterError text, which ``ros2 param set``
  prints ("Setting parameter failed: parameter 'x': must be > 0, got -1.0");
* an accepted change is handed to the node's ``apply`` callback with the newly
  built objects, which it swaps in without resetting filter or observer state.

Start-up values that fail validation raise :class:`ParameterError` naming the
parameter (the node refuses to start), unless ``defer_errors`` is set: the
lifecycle planner starts unconfigured and reports the error when configured.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

from precland_common.core.params import ParamSpec
from precland_common.core.validation import ParameterError

_INT64_MAX = 2**63 - 1


def _is_float_spec(spec: ParamSpec) -> bool:
    return isinstance(spec.default, float)


def _is_float_list_spec(spec: ParamSpec) -> bool:
    d = spec.default
    return isinstance(d, tuple) and len(d) > 0 and all(isinstance(v, float) for v in d)


def ros_value(value):
    """A core default as a ROS parameter value (tuples -> lists; float lists stay floats)."""
    if isinstance(value, tuple):
        return [float(v) if isinstance(v, float) else v for v in value]
    return value


STATIC_TEXT = {True: "read-only after start-up",
               False: "changes only while the node is unconfigured (lifecycle)"}


def descriptor(spec: ParamSpec, static_read_only: bool = True) -> ParameterDescriptor:
    """The ROS descriptor of a spec. A non-runtime parameter is ``read_only`` (rclpy refuses it
    after start-up), or, for a lifecycle node (``static_read_only=False``), guarded by the node."""
    read_only = spec.doc.read_only or (static_read_only and not spec.doc.runtime)
    d = ParameterDescriptor(description=spec.description,
                            additional_constraints=spec.constraints(STATIC_TEXT[read_only]),
                            read_only=read_only)
    low, high = spec.doc.low, spec.doc.high
    if low is None and high is None:
        return d
    if _is_float_spec(spec):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(low) if low is not None else -math.inf,
            to_value=float(high) if high is not None else math.inf, step=0.0)]
    elif isinstance(spec.default, int) and not isinstance(spec.default, bool):
        d.integer_range = [IntegerRange(
            from_value=int(low) if low is not None else -_INT64_MAX,
            to_value=int(high) if high is not None else _INT64_MAX, step=1)]
    return d


def as_double(spec: ParamSpec, param: Parameter) -> Parameter:
    """``param`` with an integer (list) widened to double where the spec is a float (list)."""
    if _is_float_spec(spec) and param.type_ == Parameter.Type.INTEGER:
        return Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
    if _is_float_list_spec(spec) and param.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(param.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in param.value])
    return param


def _plain(value):
    """ROS parameter value -> plain Python (arrays -> tuples) for the core builders."""
    if isinstance(value, (list, tuple)) or type(value).__name__ == "array":
        return tuple(value)
    return value


class NodeParameters:
    """A node's parameters, declared from specs and kept valid (module docstring).

    One per node: rclpy concatenates what every pre-set callback returns, so a second instance
    would hand each parameter to the set twice.

    ``build(values) -> objects`` turns ``{name: value}`` into the node's core objects and
    raises ParameterError; ``apply(objects, changed_names)`` takes an accepted run-time change;
    ``refuse(changed_names) -> str | None`` may veto a change for a reason of the node's state
    (the lifecycle planner refuses configure-time parameters while configured). A lifecycle node
    passes ``static_read_only=False``: its non-runtime parameters are then not read-only but may
    change only while unconfigured (its ``refuse`` enforces it), and ``defer_errors=True``.
    """

    def __init__(self, node, specs: Iterable[ParamSpec], build: Callable[[dict], object],
                 apply: Callable[[object, set], None] | None = None,
                 refuse: Callable[[set], str | None] | None = None, defer_errors: bool = False,
                 static_read_only: bool = True):
        self._node = node
        self._static_read_only = static_read_only
        self.specs = {s.name: s for s in specs}
        self._build = build
        self._apply = apply
        self._refuse = refuse
        # Start-up values rclpy refused (wrong type, out of range), by name; each was declared
        # with its default instead, and only setting that parameter clears its error.
        self._declare_errors: dict[str, ParameterError] = {}
        self.values: dict = {}
        for spec in self.specs.values():
            self.values[spec.name] = self._declare(spec, defer_errors)
        self._refuse_unknown_overrides()
        self.objects = None
        self.startup_error: ParameterError | None = self._first_declare_error()
        if self.startup_error is None:
            try:
                self.objects = self._build_checked(self.values)
            except ParameterError as exc:
                if not defer_errors:
                    raise
                self.startup_error = exc
        node.add_pre_set_parameters_callback(self._widen)
        node.add_on_set_parameters_callback(self._on_set)

    # -- start-up -------------------------------------------------------------------------------
    def _declare(self, spec: ParamSpec, defer_errors: bool):
        node = self._node
        # Widen an integer override before rclpy type-checks it against the float default.
        # rclpy has no public accessor for the overrides (-p / --params-file) of a parameter
        # not yet declared; test_params_ros checks `-p name:=<int>` still works.
        overrides = getattr(node, "_parameter_overrides", None)
        if isinstance(overrides, dict) and spec.name in overrides:
            overrides[spec.name] = as_double(spec, overrides[spec.name])
        try:
            value = node.declare_parameter(spec.name, ros_value(spec.default),
                                           descriptor(spec, self._static_read_only)).value
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            # rclpy's own words: "Trying to set parameter 'x' to 'abc' of type 'STRING', expecting
            # type 'DOUBLE'" or "... Reason: Parameter x out of range Min: 0.0, Max: inf, value: -2.0",
            # both followed by ": x" (the parameter list of rclpy's ParameterException).
            text = str(exc).split("Reason: ", 1)[-1]
            text = text.removesuffix(f": {spec.name}").removesuffix(f": ['{spec.name}']")
            error = ParameterError(spec.name, text)
            if not defer_errors or spec.doc.read_only:  # a read-only value can never be fixed later
                raise error from None
            self._declare_errors[spec.name] = error
            value = node.declare_parameter(spec.name, ros_value(spec.default),
                                           descriptor(spec, self._static_read_only),
                                           ignore_override=True).value
        return _plain(value)

    def _refuse_unknown_overrides(self) -> None:
        """A start-up value for a parameter the node does not have is a typo, not a default to
        fly on: refused, naming it and the closest known name (always fatal, deferred or not)."""
        import difflib

        overrides = getattr(self._node, "_parameter_overrides", None)
        if not isinstance(overrides, dict):
            return
        unknown = sorted(n for n in overrides
                         if not self._node.has_parameter(n) and not n.startswith("qos_overrides."))
        if not unknown:
            return
        known = sorted(self.specs)
        hints = []
        for name in unknown:
            close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
            hints.append(f"'{name}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
        raise ParameterError(unknown[0], f"unknown parameter{'s' if len(unknown) > 1 else ''} for node "
                                         f"'{self._node.get_name()}': {', '.join(hints)}")

    def _first_declare_error(self) -> ParameterError | None:
        return next(iter(self._declare_errors.values()), None)

    def _build_checked(self, values: dict):
        """build(values); anything else than a ParameterError it raises becomes one (never a crash)."""
        try:
            return self._build(dict(values))
        except ParameterError:
            raise
        except Exception as exc:  # noqa: BLE001 - a value the core's checks missed must not crash the node
            raise ParameterError("parameters", f"the core objects cannot be built from these values "
                                               f"({type(exc).__name__}: {exc})") from exc

    def build_current(self):
        """Build the objects from the current values (the lifecycle planner's configure)."""
        if self._declare_errors:
            raise self._first_declare_error()
        self.objects = self._build_checked(self.values)
        self.startup_error = None
        return self.objects

    # -- run time -------------------------------------------------------------------------------
    def _widen(self, params: list[Parameter]) -> list[Parameter]:
        return [as_double(self.specs[p.name], p) if p.name in self.specs else p for p in params]

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: _plain(p.value) for p in params if p.name in self.specs}
        if not changes:
            return SetParametersResult(successful=True)  # use_sim_time and rclpy's own
        names = set(changes)
        if self._refuse is not None:
            reason = self._refuse(names)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        values = {**self.values, **changes}
        try:
            objects = self._build_checked(values)
            if self._apply is not None:
                # Before anything is stored: an apply that fails leaves the node as it was.
                self._apply(objects, names)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except Exception as exc:  # noqa: BLE001 - a parameter callback must never take the node down
            self._node.get_logger().error(f"could not apply {sorted(names)}: {exc!r}")
            reason = f"could not apply {', '.join(sorted(names))}: {type(exc).__name__}: {exc}"
            return SetParametersResult(successful=False, reason=reason)
        self.values, self.objects = values, objects
        for name in names:
            self._declare_errors.pop(name, None)
        self.startup_error = self._first_declare_error()
        changed = ", ".join(f"{n} = {changes[n]!r}" for n in sorted(names))
        self._node.get_logger().info(f"parameters changed: {changed}")
        return SetParametersResult(successful=True)
