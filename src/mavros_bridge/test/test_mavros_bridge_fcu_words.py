"""Core of issue 15: stream management, STATUSTEXT, failsafe, ACK matching, health (no ROS, no clock)."""

import math

import numpy as np
import pytest
from mavros_bridge.core import commands, health
from mavros_bridge.core.fcu import CommandTracker, FcuState
from mavros_bridge.core.statustext import CHUNK_TIMEOUT_S, StatusTextAssembler
from mavros_bridge.core.streams import StreamManager
from mavros_bridge.core.telemetry import TelemetryAssembler
from precland_common.core.rotations import euler_from_quat, quat_from_euler
from pymavlink.dialects.v20 import ardupilotmega as mavlink

MAV = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def from_fcu(msg, system=1, component=1):
    """A message as the parser hands it over (source ids set)."""
    raw = msg.pack(mavlink.MAVLink(None, srcSystem=system, srcComponent=component))
    return mavlink.MAVLink(None).decode(bytearray(raw))


def manager(**kw):
    return StreamManager({"ATTITUDE_QUATERNION": (31, 100.0), "LOCAL_POSITION_NED": (32, 50.0),
                          "HIGHRES_IMU": (105, 0.0)}, **kw)


# --- streams
def test_only_streams_with_a_rate_are_managed_and_requested_one_at_a_time():
    m = manager()
    assert sorted(m.streams) == ["ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"]
    m.request_all(0.0)
    first = m.next_request(0.0)
    second = m.next_request(0.0)
    assert {first.name, second.name} == set(m.streams) and m.next_request(0.0) is None
    # SET_MESSAGE_INTERVAL's param2 from the configured rates (a unit conversion, not a timing)
    assert {first.name: first.interval_us, second.name: second.interval_us} == {
        "ATTITUDE_QUATERNION": 10_000.0, "LOCAL_POSITION_NED": 20_000.0}


def test_refused_request_is_retried_with_doubling_back_off_up_to_the_maximum():
    m = manager(retry_initial_s=1.0, retry_max_s=4.0)
    m.request_all(0.0)
    t, times = 0.0, []
    for _ in range(5):
        s = None
        while s is None or s.name != "LOCAL_POSITION_NED":
            s = m.next_request(t)
            if s is None:
                t += 0.01
            elif s.name != "LOCAL_POSITION_NED":
                m.on_result(s.name, True, "ACCEPTED", t)
        times.append(t)
        m.on_result(s.name, False, "MAV_RESULT_DENIED", t)
    gaps = np.diff(times)
    assert gaps == pytest.approx([1.0, 2.0, 4.0, 4.0], abs=0.02)
    assert m.unavailable() == ["LOCAL_POSITION_NED"]
    assert m.report(t)["LOCAL_POSITION_NED"]["last_result"] == "MAV_RESULT_DENIED"


def test_a_stream_that_goes_silent_is_requested_again_and_arrivals_reset_it():
    m = manager(silence_periods=5.0, silence_min_s=1.0)
    m.request_all(0.0)
    for s in (m.next_request(0.0), m.next_request(0.0)):
        m.on_result(s.name, True, "ACCEPTED", 0.0)
    for k in range(100):  # 1 s of attitude at 100 Hz, position never comes (no EKF origin)
        m.on_message(31, 0.01 * k)
    assert m.report(0.99)["ATTITUDE_QUATERNION"]["state"] == "ok"
    assert m.report(0.99)["ATTITUDE_QUATERNION"]["observed_hz"] == pytest.approx(50.0, abs=1.0)  # 2 s window
    assert [s.name for s in m.check(1.05)] == ["LOCAL_POSITION_NED"]  # accepted 1 s ago, nothing since
    assert m.check(1.9) == []  # attitude: 5 periods = 0.05 s < 1 s minimum
    assert [s.name for s in m.check(2.0)] == ["ATTITUDE_QUATERNION"]
    again = m.next_request(2.0)
    assert again.name == "ATTITUDE_QUATERNION" and m.re_requests == 1  # at once: it was streaming
    m.on_message(31, 2.1)
    assert m.report(2.1)["ATTITUDE_QUATERNION"]["state"] == "ok"


def test_a_reboot_or_reconnect_requests_every_stream_again():
    m = manager()
    m.request_all(0.0)
    for s in (m.next_request(0.0), m.next_request(0.0)):
        m.on_result(s.name, True, "ACCEPTED", 0.0)
        m.on_message(s.msg_id, 0.1)
    m.request_all(5.0)
    assert {m.next_request(5.0).name, m.next_request(5.0).name} == set(m.streams)


# --- STATUSTEXT
def test_single_and_chunked_statustext_reassemble_with_severity():
    a = StatusTextAssembler()
    [one] = a.feed(from_fcu(MAV.statustext_encode(2, b"PreArm: Need Position Estimate")), 1.0)
    assert (one.text, one.severity_name, one.log_level) == ("PreArm: Need Position Estimate", "CRITICAL", 40)
    long_text = "EKF3 IMU0 is using GPS; " * 5  # 120 characters: chunks of 50, 50, 20
    chunks = [long_text[i:i + 50] for i in range(0, len(long_text), 50)]
    out = []
    for seq, chunk in enumerate(chunks):
        out += a.feed(from_fcu(MAV.statustext_encode(6, chunk.encode(), 7, seq)), 2.0)
    assert [t.text for t in out] == [long_text] and out[0].log_level == 20


def test_a_chunked_text_without_its_end_is_delivered_incomplete_after_the_timeout():
    a = StatusTextAssembler()
    assert a.feed(from_fcu(MAV.statustext_encode(4, b"x" * 50, 9, 0)), 0.0) == []
    assert a.expire(CHUNK_TIMEOUT_S / 2) == []
    [late] = a.expire(CHUNK_TIMEOUT_S + 0.1)
    assert late.text == "x" * 50 + "..." and a.incomplete == 1


def test_texts_since_a_command_keep_only_warnings_and_worse():
    a = StatusTextAssembler()
    a.feed(from_fcu(MAV.statustext_encode(2, b"PreArm: old")), 0.5)
    a.feed(from_fcu(MAV.statustext_encode(6, b"info only")), 1.5)
    a.feed(from_fcu(MAV.statustext_encode(2, b"PreArm: Need Position Estimate")), 1.6)
    assert [t.text for t in a.since(1.0)] == ["PreArm: Need Position Estimate"]


# --- failsafe
LEVEL_THRUST = 0.5
TILTED = quat_from_euler(0.2, -0.1, 1.0)


def stale():
    return commands.StreamDecision(None, "setpoint_stale")


def test_stale_input_while_flying_sends_level_attitude_then_stops_and_asks_for_hold():
    f = commands.Failsafe("hold", level_s=1.0)
    decision, role = f.step(stale(), True, TILTED, LEVEL_THRUST, 10.0)
    assert role == "hold" and decision.target is not None
    q = decision.target.q_wxyz  # NED/FRD: level means roll = pitch = 0, same heading
    roll, pitch, _ = euler_from_quat(np.array([q[1], q[2], q[3], q[0]]))
    assert abs(roll) < 1e-9 and abs(pitch) < 1e-9 and decision.target.thrust == LEVEL_THRUST
    decision, role = f.step(stale(), True, TILTED, LEVEL_THRUST, 10.9)
    assert decision.target is not None and role is None  # the mode is asked for once
    assert f.step(stale(), True, TILTED, LEVEL_THRUST, 11.1)[0].target is None  # level_s over
    assert f.step(stale(), True, TILTED, LEVEL_THRUST, 12.0)[0].reason.startswith("failsafe_done")
    assert f.engagements == 1


def test_failsafe_ends_when_the_fcu_leaves_the_setpoint_mode_and_when_input_returns():
    f = commands.Failsafe("land", level_s=5.0)
    assert f.step(stale(), True, TILTED, LEVEL_THRUST, 0.0)[1] == "land"
    assert f.step(stale(), False, TILTED, LEVEL_THRUST, 0.1)[0].target is None  # now in LAND
    fresh = commands.StreamDecision(commands.attitude_target(TILTED, 0.6), "ok")
    assert f.step(fresh, True, TILTED, LEVEL_THRUST, 0.2) == (fresh, None) and f.engaged_s is None


@pytest.mark.parametrize("action,flying", [("none", True), ("hold", False)])
def test_no_failsafe_when_off_or_when_the_fcu_does_not_fly_our_setpoints(action, flying):
    f = commands.Failsafe(action, level_s=1.0)
    decision, role = f.step(stale(), flying, TILTED, LEVEL_THRUST, 0.0)
    assert decision.target is None and role is None and f.engagements == 0


def test_level_action_sends_level_without_asking_for_a_mode():
    decision, role = commands.Failsafe("level", 1.0).step(stale(), True, TILTED, LEVEL_THRUST, 0.0)
    assert decision.target is not None and role is None


def test_unknown_failsafe_action_is_refused():
    with pytest.raises(ValueError, match="failsafe action"):
        commands.Failsafe("panic", 1.0)


# --- COMMAND_ACK matching
def test_command_ack_addressed_to_another_component_is_not_ours():
    results = []
    t = CommandTracker(own_system_id=1, own_component_id=191)
    t.start(400, 0.0, 2.0, results.append)
    to_gcs = from_fcu(MAV.command_ack_encode(400, mavlink.MAV_RESULT_DENIED, 0, 0, 255, 190))
    assert not t.on_ack(to_gcs) and t.foreign_acks == 1 and results == []
    to_us = from_fcu(MAV.command_ack_encode(400, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 1, 191))
    assert t.on_ack(to_us) and results == [mavlink.MAV_RESULT_ACCEPTED]


def test_command_ack_without_target_fields_is_accepted():
    results = []
    t = CommandTracker(own_system_id=1, own_component_id=191)
    t.start(176, 0.0, 2.0, results.append)
    assert t.on_ack(from_fcu(MAV.command_ack_encode(176, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 0, 0)))
    assert results == [mavlink.MAV_RESULT_ACCEPTED]


# --- range marked invalid
def test_distance_sensor_marked_invalid_is_dropped_and_counted():
    tel = TelemetryAssembler(0.5, 0.05)
    good = from_fcu(MAV.distance_sensor_encode(1000, 10, 1200, 150, 0, 0, 25, 0, signal_quality=0))
    bad = from_fcu(MAV.distance_sensor_encode(1010, 10, 1200, 150, 0, 0, 25, 0, signal_quality=1))
    assert tel.handle(good).range_m == pytest.approx(1.5)
    assert tel.handle(bad) is None and tel.rejected["range_invalid_signal"] == 1


# --- health
def test_health_names_the_missing_local_position_and_the_silent_streams():
    fcu = FcuState(connected=True, system_id=1, autopilot="ardupilot", mode="STABILIZE", heartbeats=5)
    m = manager()
    m.request_all(0.0)
    for s in (m.next_request(0.0), m.next_request(0.0)):
        m.on_result(s.name, True, "ACCEPTED", 0.0)
    for k in range(200):
        m.on_message(31, 0.01 * k)
    m.check(2.0)
    items = {i.name: i for i in health.bridge_health(
        fcu, {}, 3.0, m.report(2.0), 0, True, False, 0.01, {}, False, "setpoint_stale", False, 0)}
    assert items["ekf_origin"].level == health.WARN and "EKF has no origin" in items["ekf_origin"].message
    assert items["streams"].level == health.WARN and "LOCAL_POSITION_NED (silent" in items["streams"].message
    assert items["link"].level == health.OK and items["time_sync"].level == health.OK
    down = {i.name: i for i in health.bridge_health(
        FcuState(heartbeats=3, link_losses=1), {}, 3.0, {}, 0, False, False, None, {}, False, "link_down",
        False, 0)}
    assert down["link"].level == health.ERROR and "lost" in down["link"].message
    assert down["time_sync"].level == health.WARN
    assert all(math.isfinite(float(v)) for v in items["streams"].values.values()
               if isinstance(v, (int, float)))


def test_duplicated_and_reordered_telemetry_is_dropped_but_a_reboot_is_taken():
    tel = TelemetryAssembler(0.5, 0.05)

    def rng(t_ms, cm=150, orientation=25):
        return from_fcu(MAV.distance_sensor_encode(t_ms, 10, 1200, cm, 0, 0, orientation, 0))

    assert tel.handle(rng(2000)) is not None
    assert tel.handle(rng(2000)) is None and tel.rejected["duplicate"] == 1  # the same frame twice
    assert tel.handle(rng(2100)) is not None
    assert tel.handle(rng(2050)) is None and tel.rejected["out_of_order"] == 1  # held back on the link
    assert tel.handle(rng(2100, orientation=0)) is None  # another (forward) sensor: not ours, not "late"
    assert tel.rejected["duplicate"] == 1
    assert tel.handle(rng(40)) is not None  # 2 s back: the FCU rebooted
