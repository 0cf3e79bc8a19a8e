"""NodeParameters on a real rclpy node: declaration from specs, the start-up and run-time checks."""

from dataclasses import dataclass

import pytest
from precland_common.core.params import Doc, build_dataclass, specs
from precland_common.core.validation import ParameterError, require_positive
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter


@dataclass(frozen=True)
class Gains:
    gain_per_s: float = 2.0
    rate_hz: float = 100.0
    limits_m: tuple = (1.0, 2.0)
    attempts: int = 3

    def __post_init__(self):
        require_positive("gain_per_s", self.gain_per_s)
        require_positive("rate_hz", self.rate_hz)
        if not 0 <= self.attempts <= 10:
            raise ParameterError("attempts", "must be in [0, 10]")


DOCS = {"gain_per_s": Doc("loop gain", low=0.0, runtime=True), "rate_hz": Doc("loop rate", low=0.0),
        "limits_m": Doc("limits", runtime=True),
        "attempts": Doc("tries", low=0, high=10, unit="-", runtime=True)}


def build(values):
    return build_dataclass(Gains, values, "")


def make(rclpy_context, overrides=(), **kw):
    import rclpy
    from precland_common.ros.params import NodeParameters

    node = rclpy.create_node("params_test", context=rclpy_context,
                             parameter_overrides=[Parameter(n, value=v) for n, v in overrides])
    applied = []
    params = NodeParameters(node, specs(Gains(), DOCS), build, apply=lambda obj, names: applied.append(
        (obj, names)), **kw)
    return node, params, applied


def test_integers_are_accepted_for_floats_at_start_up_and_at_run_time(rclpy_context):
    node, params, applied = make(rclpy_context, [("gain_per_s", 4), ("limits_m", [3, 4])])
    try:
        assert node.get_parameter("gain_per_s").type_ == Parameter.Type.DOUBLE
        assert params.objects.gain_per_s == 4.0 and params.objects.limits_m == (3.0, 4.0)
        result = node.set_parameters([Parameter("gain_per_s", value=7)])[0]
        assert result.successful, result.reason
        assert node.get_parameter("gain_per_s").value == 7.0
        assert node.get_parameter("gain_per_s").type_ == Parameter.Type.DOUBLE
        assert applied[-1][0].gain_per_s == 7.0 and applied[-1][1] == {"gain_per_s"}
    finally:
        node.destroy_node()


def test_a_nonsensical_change_is_refused_with_the_reason_and_nothing_changes(rclpy_context):
    node, params, applied = make(rclpy_context)
    try:
        # rclpy's range check (the descriptor), then the core's own validation (0 is the range's
        # edge, but the dataclass wants > 0), then the type check.
        for value, why in ((-1.0, "gain_per_s out of range"), (float("nan"), "gain_per_s out of range"),
                           (0.0, "parameter 'gain_per_s': must be > 0"), ("abc", "Wrong parameter type")):
            result = node.set_parameters([Parameter("gain_per_s", value=value)])[0]
            assert not result.successful and why in result.reason, result.reason
        assert node.get_parameter("gain_per_s").value == 2.0 and params.objects.gain_per_s == 2.0
        result = node.set_parameters([Parameter("attempts", value=11)])[0]  # rclpy's range check first
        assert not result.successful and "attempts" in result.reason
        assert applied == []
    finally:
        node.destroy_node()


def test_a_read_only_parameter_says_so(rclpy_context):
    node, _, applied = make(rclpy_context)
    try:
        result = node.set_parameters([Parameter("rate_hz", value=200.0)])[0]
        assert not result.successful and "read-only" in result.reason
        assert applied == []
    finally:
        node.destroy_node()


def test_descriptors_carry_description_unit_range_and_read_only(rclpy_context):
    node, _, _ = make(rclpy_context)
    try:
        d = node.describe_parameter("gain_per_s")
        assert d.description == "loop gain [1/s]" and not d.read_only
        assert d.type == ParameterType.PARAMETER_DOUBLE
        assert d.floating_point_range[0].from_value == 0.0
        assert "can change at run time" in d.additional_constraints
        assert node.describe_parameter("rate_hz").read_only
        assert node.describe_parameter("attempts").integer_range[0].to_value == 10
    finally:
        node.destroy_node()


def test_a_bad_start_up_value_raises_naming_the_parameter(rclpy_context):
    with pytest.raises(ParameterError) as err:
        make(rclpy_context, [("gain_per_s", -3.0)])
    assert err.value.name == "gain_per_s"
    with pytest.raises(ParameterError) as err:
        make(rclpy_context, [("rate_hz", "fast")])
    assert err.value.name == "rate_hz"


def test_deferred_start_up_errors_are_reported_when_building_and_cleared_by_a_fix(rclpy_context):
    node, params, _ = make(rclpy_context, [("rate_hz", "fast")], defer_errors=True, static_read_only=False)
    try:
        assert params.objects is None and params.startup_error.name == "rate_hz"
        with pytest.raises(ParameterError, match="rate_hz"):
            params.build_current()
        assert node.set_parameters([Parameter("gain_per_s", value=3.0)])[0].successful
        with pytest.raises(ParameterError, match="rate_hz"):  # still the bad start-up value
            params.build_current()
        assert node.set_parameters([Parameter("rate_hz", value=50)])[0].successful
        assert params.build_current().rate_hz == 50.0
    finally:
        node.destroy_node()


def test_every_bad_start_up_value_is_kept_until_that_parameter_is_set(rclpy_context):
    node, params, _ = make(rclpy_context, [("rate_hz", "fast"), ("gain_per_s", "slow")], defer_errors=True,
                           static_read_only=False)
    try:
        assert node.set_parameters([Parameter("rate_hz", value=50.0)])[0].successful
        with pytest.raises(ParameterError, match="gain_per_s"):  # not silently its default
            params.build_current()
        assert node.set_parameters([Parameter("gain_per_s", value=3.0)])[0].successful
        assert params.build_current().gain_per_s == 3.0
    finally:
        node.destroy_node()


def test_an_exception_the_core_did_not_foresee_is_a_refusal_not_a_crash(rclpy_context):
    import rclpy
    from precland_common.ros.params import NodeParameters

    def build_that_overflows(values):
        gains = build(values)
        if gains.gain_per_s > 1e100:
            raise OverflowError("math range error")
        return gains

    node = rclpy.create_node("params_test", context=rclpy_context)
    calls = []

    def apply(obj, names):
        if obj.gain_per_s == 13.0:
            raise ValueError("cannot apply 13")
        calls.append(obj.gain_per_s)

    try:
        NodeParameters(node, specs(Gains(), DOCS), build_that_overflows, apply=apply)
        result = node.set_parameters([Parameter("gain_per_s", value=1e110)])[0]
        assert not result.successful and "OverflowError" in result.reason
        result = node.set_parameters([Parameter("gain_per_s", value=13.0)])[0]
        assert not result.successful and "could not apply gain_per_s" in result.reason
        assert node.get_parameter("gain_per_s").value == 2.0  # nothing stored
        assert node.set_parameters([Parameter("gain_per_s", value=4.0)])[0].successful and calls == [4.0]
    finally:
        node.destroy_node()


def test_the_node_may_veto_a_change(rclpy_context):
    node, _, applied = make(rclpy_context,
                            refuse=lambda names: "busy flying" if "limits_m" in names else None)
    try:
        result = node.set_parameters([Parameter("limits_m", value=[5.0, 6.0])])[0]
        assert not result.successful and result.reason == "busy flying"
        assert node.set_parameters([Parameter("gain_per_s", value=5.0)])[0].successful
        assert len(applied) == 1
    finally:
        node.destroy_node()
