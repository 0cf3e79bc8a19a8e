"""The health pieces every node shares: rate meter, input rates, rejection counts, /diagnostics names."""

import pytest
from precland_common.core.health import (
    ERROR,
    OK,
    WARN,
    CountDelta,
    Expectation,
    HealthItem,
    RateMeter,
    StatusSchedule,
    input_rates,
    rejections,
    worst,
)
from precland_common.ros import interfaces as itf


def _lockstep(meter, t0_ns, t1_ns, step_ns=2_500_000):
    for t_ns in range(t0_ns, t1_ns, step_ns):
        meter.tick(t_ns * 1e-9)


def test_rate_meter_counts_messages_per_second_of_the_given_clock():
    """Times are passed in (synthetic lockstep sim times, no clock read): the rates asserted are
    arithmetic on them, exact whatever the machine's load."""
    meter = RateMeter(itf.QUAD_ODOM)
    assert meter.read(5.0).rate_hz is None and meter.read(5.0).count == 0  # nothing yet
    _lockstep(meter, 0, 500_000_000)
    reading = meter.read(0.5)
    assert reading.rate_hz is None and reading.count == 200  # less than a whole second since the first
    for s in range(1, 8):  # 2.5 ms steps: 400 in any whole second, the step at s counted or not yet
        _lockstep(meter, max(s - 1, 0) * 10**9 + (500_000_000 if s == 1 else 2_500_000), s * 10**9)
        assert meter.read(float(s)).rate_hz == 400.0
        meter.tick(s * 1.0)
        assert meter.read(float(s)).rate_hz == 400.0
    assert meter.read(7.0).silent_s == 0.0
    late = meter.read(9.5)
    assert late.rate_hz == 0.0 and late.silent_s == 2.5 and late.count == 2801


def test_rate_meter_starts_again_when_the_clock_jumps_back():
    meter = RateMeter(itf.CAMERA_IMAGE)
    _lockstep(meter, 10_000_000_000, 12_000_000_000, 20_000_000)
    assert meter.read(12.0).rate_hz == 50.0
    meter.tick(0.02)  # a simulator restarted
    assert meter.read(0.5).rate_hz is None and meter.read(0.5).count == 101


def test_status_schedule_at_least_every_period_and_on_a_change_at_most_every_interval():
    ms = 1_000_000
    s = StatusSchedule(period_s=1.0, min_interval_s=0.1)
    assert s.due(0, changed=False)  # nothing sent yet
    s.sent(500 * ms)
    assert not s.due(599 * ms, changed=True)  # a change waits out the interval
    assert s.due(600 * ms, changed=True)
    assert not s.due(1499 * ms, changed=False)  # unchanged: once per period
    assert s.due(1500 * ms, changed=False)
    assert s.due(400 * ms, changed=False)  # a clock that went back: due at once


def test_input_rates_say_which_input_is_missing_slow_or_silent():
    meter = RateMeter(itf.QUAD_ODOM)
    absent = input_rates({"odom": (meter.read(3.0), Expectation(200.0, 400.0, consequence="too slow"))})
    assert absent.level == WARN
    assert absent.message == f"nothing on {itf.QUAD_ODOM} yet (expected 400 Hz): too slow"
    optional = input_rates({"range": (meter.read(3.0), Expectation(required=False))})
    assert optional.level == OK and optional.message == "range none yet"
    _lockstep(meter, 0, 2_000_000_000, 10_000_000)  # 100 Hz
    slow = input_rates({"odom": (meter.read(2.0), Expectation(200.0, 400.0, consequence="too slow"))})
    assert slow.level == WARN
    assert slow.message == f"{itf.QUAD_ODOM} at 100 Hz, below the 200 Hz needed: too slow"
    assert slow.values["odom.rate_hz"] == 100.0 and slow.values["odom.expected_hz"] == 400.0
    fine = input_rates({"odom": (meter.read(2.0), Expectation(50.0))})
    assert fine.level == OK and fine.message == "odom 100 Hz (at least 50 Hz)"
    silent = input_rates({"odom": (meter.read(4.5), Expectation(50.0, consequence="frames are refused"))})
    assert silent.level == WARN and silent.message == f"{itf.QUAD_ODOM} silent for 2.5 s: frames are refused"


def test_rejections_warn_only_on_what_grew_and_name_internal_faults():
    delta = CountDelta()
    assert delta.update({"odom_frame": 2}) == {"odom_frame": 2}
    assert delta.update({"odom_frame": 2, "range_nan": 1}) == {"range_nan": 1}
    assert delta.update({"odom_frame": 2, "range_nan": 1}) == {}

    quiet = rejections({"odom_frame": 2}, {})
    assert quiet.level == OK
    assert quiet.message == "nothing rejected in the last second (odom_frame 2 since the start)"
    assert quiet.values == {"odom_frame": 2}
    warn = rejections({"odom_frame": 3}, {"odom_frame": 1})
    assert warn.level == WARN
    assert warn.message.startswith("rejected in the last second: odom_frame 1: a sender")
    fault = rejections({"odom_frame": 3, "step_error": 1, "filter_reset_linalg": 1},
                       {"step_error": 1, "odom_frame": 1}, errors=("filter_reset_linalg",))
    assert fault.level == ERROR and "internal fault in the last second: step_error 1" in fault.message
    assert rejections({"filter_reset_linalg": 1}, {"filter_reset_linalg": 1},
                      errors=("filter_reset_linalg",)).level == ERROR
    assert rejections({"range_no_return": 9}, {"range_no_return": 9}, quiet=("range_no_return",)).level == OK
    assert worst([quiet, warn, fault]) == ERROR and worst([]) == OK


def test_diagnostic_array_names_each_status_after_the_node():
    from builtin_interfaces.msg import Time
    from precland_common.ros.diagnostics import diagnostic_array, status_level, status_values

    items = [HealthItem("link", WARN, "no FCU heartbeat yet", {"heartbeats": 0, "offset_s": 0.1234567,
                                                                "origin": None})]
    msg = diagnostic_array(items, Time(sec=3), "uav1/mavros_bridge", "fcu system 1")
    (status,) = msg.status
    assert status.name == "uav1/mavros_bridge: link" and status.hardware_id == "fcu system 1"
    assert status_level(status) == WARN and status.message == "no FCU heartbeat yet"
    assert status_values(status) == {"heartbeats": "0", "offset_s": "0.123457", "origin": ""}
    assert msg.header.stamp.sec == 3


@pytest.mark.parametrize("namespace, prefix", [("/", "mavros_bridge"), ("/uav1", "uav1/mavros_bridge")])
def test_a_node_publishes_its_items_under_its_fully_qualified_name(rclpy_context, executor, spin,
                                                                   namespace, prefix):
    import rclpy
    from precland_common.ros.diagnostics import Diagnostics, find_status, subscribe

    node = rclpy.create_node("mavros_bridge", namespace=namespace, context=rclpy_context)
    reader = rclpy.create_node("diagnostics_reader", context=rclpy_context)
    executor.add_node(node)
    executor.add_node(reader)
    got = []
    sub = subscribe(reader, got)
    diagnostics = Diagnostics(node)
    assert diagnostics.name == prefix
    assert spin(executor, lambda: sub.get_publisher_count() > 0, 10.0)
    item = HealthItem("link", ERROR, "FCU link lost")
    assert spin(executor, lambda: diagnostics.publish([item], node.get_clock().now().to_msg()) or
                find_status(got, f"{prefix}: link") is not None, 10.0)
    assert find_status(got, f"{prefix}: link").message == "FCU link lost"
    node.destroy_node()
    reader.destroy_node()
