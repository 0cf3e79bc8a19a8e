"""Issue 15: the installed bridge against FcuPeer's realistic ArduCopter-like and PX4-like profiles.

Each case of the issue's "Why": telemetry after a quick FCU reboot (failed before: streams were
requested once, on connection), a lost or refused stream request, STATUSTEXT and the reasons of
refusals, the missing EKF origin, the failsafe on stale input, signing, a lossy link. Waits are
on events (messages, status reports) with generous timeouts, never on wall-clock rates.
"""

import hashlib
import math
import time

import numpy as np
import pytest
from mavros_bridge.core import frames
from mavros_bridge.fcu_peer import UNSIGNED, LinkFaults
from mavros_bridge.testing import Harness, free_udp_port, start_bridge
from precland_common.core.rotations import euler_from_quat, quat_from_euler
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from std_srvs.srv import SetBool, Trigger

KEY = hashlib.sha256(b"real fcu test key").digest()
WRONG_KEY = hashlib.sha256(b"not the key").digest()
TILT_RAD = 0.17  # ~10 deg of roll: the setpoint the vehicle must not keep flying
HOLD_MODE = {"ardupilot": "BRAKE", "px4": "LOITER"}
OFFBOARD_MODE = {"ardupilot": "GUIDED_NOGPS", "px4": "OFFBOARD"}
REFUSAL_TEXT = {"ardupilot": "Arm: ", "px4": "Arming denied"}


def realistic_peer(peer_factory, port, autopilot, **kw):
    kw.setdefault("ekf_origin_delay_s", 0.5)
    return peer_factory(port, autopilot=autopilot, profile="realistic", rates_hz={"HEARTBEAT": 4.0}, **kw)


def more_odom(h, spin, executor, n=20, timeout_s=20.0) -> bool:
    start = len(h.got["odom"])
    return spin(executor, lambda: len(h.got["odom"]) >= start + n, timeout_s)


def roll_pitch(q_wxyz) -> tuple[float, float]:
    roll, pitch, _ = euler_from_quat(frames.quat_xyzw_from_wxyz(q_wxyz))
    return roll, pitch


def stream(h, name):
    return h.last_status().get("streams", {}).get(name, {})


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_telemetry_comes_back_after_a_reboot_shorter_than_the_link_timeout(
        start_node, rclpy_context, executor, spin, peer_factory, autopilot):
    """Before issue 15 the streams were requested once, on connection: after a 1 s reboot the FCU
    (intervals forgotten) sent only heartbeats, the link never looked lost, /quad/odom stayed silent."""
    port = free_udp_port()
    proc = start_bridge(start_node, port)  # link_timeout_s 3 s
    h = Harness(rclpy_context, executor)
    peer = realistic_peer(peer_factory, port, autopilot, reboot_duration_s=1.0)
    assert more_odom(h, spin, executor), (proc.output(), h.last_status())
    peer.reboot(1.0)
    assert spin(executor, lambda: peer.reboots >= 1 and not peer.rebooting(), 10.0)
    assert more_odom(h, spin, executor, n=50), (h.last_status().get("streams"), proc.output()[-3000:])
    status = h.last_status()
    assert status["link_losses"] == 0  # shorter than link_timeout_s: the link never looked lost
    assert stream(h, "ATTITUDE_QUATERNION")["requests"] >= 2  # asked again after the reboot
    assert stream(h, "ATTITUDE_QUATERNION")["state"] == "ok" and proc.poll() is None


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_lost_and_refused_stream_requests_are_retried_and_reported_by_name(
        start_node, rclpy_context, executor, spin, peer_factory, autopilot):
    port = free_udp_port()
    proc = start_bridge(start_node, port, "command_ack_timeout_s:=0.5", "stream_retry_initial_s:=0.2",
                        "stream_retry_max_s:=0.8")
    h = Harness(rclpy_context, executor)
    peer = realistic_peer(peer_factory, port, autopilot)
    peer.drop_commands = 3  # the first three requests are lost on the link: no ACK
    peer.refuse_message_ids = {mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR}  # this FCU has no rangefinder
    assert more_odom(h, spin, executor), (proc.output(), h.last_status())
    assert peer.commands_dropped == 3
    assert spin(executor, lambda: h.last_status().get("streams_unavailable") == ["DISTANCE_SENSOR"], 10.0), \
        h.last_status().get("streams")
    # ArduPilot DENIED, PX4 FAILED (fcu_peer's sources)
    assert stream(h, "DISTANCE_SENSOR")["last_result"] in ("MAV_RESULT_DENIED", "MAV_RESULT_FAILED")

    def range_requests():
        return len([m for _, m in peer.messages("COMMAND_LONG")
                    if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
                    and int(m.param1) == mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR])

    n = range_requests()
    assert spin(executor, lambda: range_requests() > n, 10.0)  # still asked now and then: the FCU may gain it
    diag = lambda: h.diagnostic("streams")  # noqa: E731
    assert spin(executor, lambda: diag() is not None and "DISTANCE_SENSOR" in diag().message, 5.0)
    assert diag().level == b"\x01" and proc.poll() is None
    assert h.got["range"] == [] and stream(h, "ATTITUDE_QUATERNION")["observed_hz"] > 0


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_fcu_texts_reach_ros_and_a_refused_arm_says_why(start_node, rclpy_context, executor, spin,
                                                        peer_factory, autopilot):
    port = free_udp_port()
    proc = start_bridge(start_node, port)
    h = Harness(rclpy_context, executor)
    peer = realistic_peer(peer_factory, port, autopilot, ekf_origin_delay_s=3600.0)  # no origin here
    assert spin(executor, lambda: h.got["imu"] and h.last_status().get("connected"), 15.0), proc.output()
    # Attitude streams, local position never: /quad/odom is silent and the bridge says why.
    ekf = lambda: h.diagnostic("ekf_origin")  # noqa: E731
    assert spin(executor, lambda: ekf() is not None and "EKF has no origin" in ekf().message, 10.0), \
        h.last_status().get("health")
    assert ekf().level == b"\x01" and h.got["odom"] == []
    res = h.call(executor, spin, SetBool, "/mavros_bridge/arm", SetBool.Request(data=True))
    assert not res.success and REFUSAL_TEXT[autopilot] in res.message, res.message
    assert spin(executor, lambda: any(REFUSAL_TEXT[autopilot] in t for t in h.texts()), 5.0)
    refusal = next(m for m in h.got["statustext"] if REFUSAL_TEXT[autopilot] in m.msg)
    assert refusal.level == 40  # MAV_SEVERITY_CRITICAL -> ERROR
    # A long text arrives whole, from its MAVLink 2 chunks, at its severity.
    long_text = "EKF3 IMU0 stopped aiding: " + "GPS glitch " * 8  # 114 characters, 3 chunks
    peer.statustext(long_text, mavlink.MAV_SEVERITY_WARNING)
    assert spin(executor, lambda: long_text in h.texts(), 5.0), h.texts()
    assert next(m for m in h.got["statustext"] if m.msg == long_text).level == 30
    # Both in the node's own log at their severities (a second severity from one logging call
    # site used to raise in rclpy and end the callback).
    assert spin(executor, lambda: f"FCU WARNING: {long_text}" in proc.output(), 5.0), proc.output()[-2000:]
    assert "[ERROR]" in next(line for line in proc.output().splitlines() if REFUSAL_TEXT[autopilot] in line)
    assert "Logger severity" not in proc.output()
    assert proc.poll() is None


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_odometry_starts_when_the_ekf_origin_arrives(start_node, rclpy_context, executor, spin, peer_factory,
                                                     autopilot):
    port = free_udp_port()
    proc = start_bridge(start_node, port)
    h = Harness(rclpy_context, executor)
    assert spin(executor, lambda: h.got["status"], 15.0), proc.output()  # discovered: WARN will be seen
    realistic_peer(peer_factory, port, autopilot, ekf_origin_delay_s=3.0)
    ekf = lambda: h.diagnostic("ekf_origin")  # noqa: E731
    assert spin(executor, lambda: ekf() is not None and ekf().level == b"\x01", 15.0), proc.output()
    assert more_odom(h, spin, executor)
    assert spin(executor, lambda: ekf().level == b"\x00", 5.0) and proc.poll() is None


def fly_tilted_in_offboard(h, executor, spin, peer, autopilot):
    """Stream a tilted setpoint, engage the offboard mode and arm; returns when the vehicle flies it."""
    h.setpoint_q = quat_from_euler(TILT_RAD, 0.0, 0.0)
    h.sending = True
    # PX4 takes OFFBOARD only after >= 2 Hz setpoints for 1 s: wait for 60 of them (1.2 s at 50 Hz).
    assert spin(executor, lambda: len(peer.messages("SET_ATTITUDE_TARGET")) >= 60, 15.0)
    # The bridge refuses the mode while its stream is stopped (setpoint_timeout_s of wall clock,
    # 0.2 s here): a starved test process can leave such a gap. Asked again once it streams.
    for _ in range(5):
        assert spin(executor, lambda: h.last_status().get("streaming"), 10.0), h.last_status()
        res = h.call(executor, spin, Trigger, "/mavros_bridge/set_mode/offboard", Trigger.Request())
        if res.success or "setpoint stream not running" not in res.message:
            break
    assert res.success, res.message
    res = h.call(executor, spin, SetBool, "/mavros_bridge/arm", SetBool.Request(data=True))
    assert res.success, res.message
    mode = OFFBOARD_MODE[autopilot]
    assert spin(executor, lambda: peer.flies() == "setpoint" and peer.mode() == mode, 10.0)
    # ... and the bridge knows it: its view of mode and arming comes with the FCU's heartbeats,
    # which a loaded machine delivers late, and only a vehicle it sees flying its setpoints gets
    # the stale-input failsafe (a test that stopped before saw "stream stopped", no failsafe).
    flying = lambda s: s.get("armed") and s.get("mode") == mode and s.get("streaming")  # noqa: E731
    assert spin(executor, lambda: flying(h.last_status()), 10.0), h.last_status()
    q, _, _ = peer.attitude_target()
    assert abs(roll_pitch(q)[0]) == pytest.approx(TILT_RAD, abs=1e-3)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_stale_input_while_flying_levels_and_holds_instead_of_the_last_setpoint(
        start_node, rclpy_context, executor, spin, peer_factory, autopilot):
    port = free_udp_port()
    proc = start_bridge(start_node, port, "setpoint_timeout_s:=0.2")  # failsafe_action hold (default)
    h = Harness(rclpy_context, executor)
    peer = realistic_peer(peer_factory, port, autopilot)
    assert more_odom(h, spin, executor), proc.output()
    fly_tilted_in_offboard(h, executor, spin, peer, autopilot)
    n_before = len(peer.messages("SET_ATTITUDE_TARGET"))
    t_stop = time.monotonic()
    h.sending = False  # the planner dies
    assert spin(executor, lambda: peer.mode() == HOLD_MODE[autopilot], 10.0), (peer.mode(),
                                                                            proc.output()[-2000:])
    # Before the hold mode came, the stream sent only level attitudes after the last tilted one ...
    sent = [m for _, m in peer.messages("SET_ATTITUDE_TARGET")[n_before - 1:]]
    last_tilted = max(i for i, m in enumerate(sent) if abs(roll_pitch(m.q)[0]) > 0.1)
    after = sent[last_tilted + 1:]
    assert after, "no level setpoint was sent"
    assert all(max(abs(a) for a in roll_pitch(m.q)) < 1e-3 for m in after)
    # ArduCopter: climb rate 0 (thrust 0.5); PX4: the hover throttle (hover_throttle 0.5 by default).
    assert all(m.thrust == pytest.approx(0.5) for m in after)
    # ... and the FCU's own setpoint-loss timeout (GUID_TIMEOUT, COM_OF_LOSS_T) never had to act.
    since_stop = [e for e in peer.flights() if e.t_s >= t_stop]
    assert not any(e.flies == "level_hold" for e in since_stop) and peer.failsafes == [], since_stop
    assert spin(executor, lambda: h.last_status().get("failsafe", {}).get("engagements") == 1, 5.0)
    # The stream then stops (the vehicle is in its hold mode).
    assert spin(executor, lambda: not h.last_status().get("streaming", True), 5.0)
    assert proc.poll() is None


def test_without_the_failsafe_arducopter_flies_the_last_setpoint_until_its_timeout(
        start_node, rclpy_context, executor, spin, peer_factory):
    """The control case of the test above (failsafe_action none = the bridge before issue 15)."""
    port = free_udp_port()
    proc = start_bridge(start_node, port, "setpoint_timeout_s:=0.2", "failsafe_action:=none")
    h = Harness(rclpy_context, executor)
    peer = realistic_peer(peer_factory, port, "ardupilot", guid_timeout_s=1.0)
    assert more_odom(h, spin, executor), proc.output()
    fly_tilted_in_offboard(h, executor, spin, peer, "ardupilot")
    h.sending = False
    assert spin(executor, lambda: peer.flies() == "level_hold", 10.0)
    tilted = [e for e in peer.flights() if e.flies == "setpoint"][-1]
    assert abs(roll_pitch(tilted.q_wxyz)[0]) == pytest.approx(TILT_RAD, abs=1e-3)  # flown to the end
    assert peer.mode() == "GUIDED_NOGPS" and proc.poll() is None


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_signed_link_drops_unsigned_and_wrongly_signed_fcu_frames(start_node, rclpy_context, executor, spin,
                                                                  peer_factory, tmp_path, autopilot):
    key_file = tmp_path / "signing.key"
    key_file.write_text(KEY.hex())
    port = free_udp_port()
    proc = start_bridge(start_node, port, f"signing_key_file:={key_file}")
    h = Harness(rclpy_context, executor)
    peer = realistic_peer(peer_factory, port, autopilot)
    peer.link.enable_signing(KEY, link_id=1, accept_unsigned=False, now_unix_s=time.time())
    assert more_odom(h, spin, executor), proc.output()
    bad_before = h.last_status()["link"].get("bad_signature", 0)
    mav = peer.link.mav
    for i in range(20):
        peer.inject(mav.statustext_encode(mavlink.MAV_SEVERITY_CRITICAL, f"spoofed unsigned {i}".encode()),
                    signing_key=UNSIGNED)
        peer.inject(mav.statustext_encode(mavlink.MAV_SEVERITY_CRITICAL, f"spoofed wrong key {i}".encode()),
                    signing_key=WRONG_KEY)
    peer.inject(mav.statustext_encode(mavlink.MAV_SEVERITY_INFO, b"signed marker"))  # with our key
    assert spin(executor, lambda: "signed marker" in h.texts(), 10.0), h.texts()
    assert not [t for t in h.texts() if t.startswith("spoofed")]
    assert spin(executor, lambda: h.last_status()["link"].get("bad_signature", 0) >= bad_before + 40, 5.0)
    assert proc.poll() is None


def test_a_lossy_link_that_drops_duplicates_and_reorders_still_gives_ordered_telemetry(
        start_node, rclpy_context, executor, spin, peer_factory):
    port = free_udp_port()
    proc = start_bridge(start_node, port, "command_ack_timeout_s:=0.5")
    h = Harness(rclpy_context, executor)
    peer = realistic_peer(peer_factory, port, "px4", seed=7,
                          link_faults=LinkFaults(drop=0.05, duplicate=0.05, reorder=0.05))
    assert more_odom(h, spin, executor, n=200, timeout_s=30.0), (proc.output(), h.last_status())
    faults = peer.link_fault_counts
    assert min(faults["dropped"], faults["duplicated"], faults["reordered"]) > 0, faults
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in h.got["odom"]]
    assert np.all(np.diff(stamps) > 0)  # no repeated or late sample published
    rejected = h.last_status()["rejected"]
    assert rejected.get("telemetry.duplicate", 0) + rejected.get("telemetry.out_of_order", 0) > 0
    assert all(math.isfinite(s) for s in stamps) and proc.poll() is None
