"""The installed node against a pymavlink flight-controller peer on loopback UDP."""

import hashlib
import math
import time

import numpy as np
import pytest
from mavros_bridge.core import frames
from mavros_bridge.testing import Harness, free_udp_port, start_bridge
from nav_msgs.msg import Odometry
from precland_common.core.frames import PLAIN, FrameNames
from precland_common.core.rotations import euler_from_quat, quat_from_euler, rotation_from_quat
from precland_common.ros.conversions import stamp_to_ns
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from rclpy.duration import Duration
from sensor_msgs.msg import Range
from std_srvs.srv import SetBool, Trigger

KEY = hashlib.sha256(b"test key").digest()


def tf_of(h, stamp, child):
    """The /tf transform to ``child`` stamped ``stamp`` (a message's), or None."""
    return next((t for t in h.got["tf"] if t.child_frame_id == child
                 and stamp_to_ns(t.header.stamp) == stamp_to_ns(stamp)), None)


def assert_tf_is_the_odometry(h, executor, spin, odom, target_relative):
    """/tf of one /quad/odom message: map -> its child (its pose), map -> ``target_relative`` (at the
    vehicle, map axes), both with its stamp."""
    stamp, body = odom.header.stamp, odom.child_frame_id
    assert spin(executor, lambda: tf_of(h, stamp, body) and tf_of(h, stamp, target_relative), 5.0), \
        h.got["tf"][-3:]
    p_odom, q_odom = odom.pose.pose.position, odom.pose.pose.orientation
    for child, q_expected in ((body, (q_odom.x, q_odom.y, q_odom.z, q_odom.w)),
                              (target_relative, (0.0, 0.0, 0.0, 1.0))):
        t = tf_of(h, stamp, child)
        p, q = t.transform.translation, t.transform.rotation
        assert t.header.frame_id == odom.header.frame_id == "map"
        assert (p.x, p.y, p.z) == (p_odom.x, p_odom.y, p_odom.z)
        assert (q.x, q.y, q.z, q.w) == q_expected


def test_px4_end_to_end(start_node, rclpy_context, executor, spin, peer_factory):
    port = free_udp_port()
    proc = start_bridge(start_node, port, "link_timeout_s:=1.0", "hover_throttle:=0.4",
                        "setpoint_timeout_s:=0.2", "setpoint_rate_hz:=50.0")
    h = Harness(rclpy_context, executor)
    peer = peer_factory(port, autopilot="px4", rates_hz={"HEARTBEAT": 4.0})
    assert spin(executor, lambda: all(h.got[k] for k in ("odom", "imu", "range")), 15.0), proc.output()

    # FCU -> ROS: values against the hand-converted peer state.
    odom, imu, rng = h.got["odom"][-1], h.got["imu"][-1], h.got["range"][-1]
    assert (odom.header.frame_id, odom.child_frame_id) == ("map", "base_link")
    p = odom.pose.pose.position
    assert (p.x, p.y, p.z) == pytest.approx((1.0, 3.0, 2.0))
    q = odom.pose.pose.orientation
    assert euler_from_quat([q.x, q.y, q.z, q.w]) == pytest.approx([0.1, 0.2, math.pi / 2 - 0.3], abs=1e-6)
    w = odom.twist.twist.angular
    assert (w.x, w.y, w.z) == pytest.approx((0.1, -0.2, -0.3), abs=1e-6)
    v_B = rotation_from_quat([q.x, q.y, q.z, q.w]).T @ np.array([0.5, 1.0, 0.2])
    v = odom.twist.twist.linear
    assert (v.x, v.y, v.z) == pytest.approx(tuple(v_B), abs=1e-5)
    a = imu.linear_acceleration
    assert imu.header.frame_id == "base_link"
    assert (a.x, a.y, a.z) == pytest.approx((0.1, -0.2, 9.81), abs=1e-5)
    assert (rng.header.frame_id, rng.radiation_type) == ("lidar_link", Range.INFRARED)
    assert rng.range == pytest.approx(1.53)
    assert rng.variance == pytest.approx(0.02 ** 2)  # range_noise_std_m of the installed config
    assert_tf_is_the_odometry(h, executor, spin, odom, "quad_enu")  # /tf: map -> base_link, quad_enu
    # Stamps: ROS time, FCU boot time mapped through the estimated offset (loopback delay ~ms).
    ros_now = h.node.get_clock().now().nanoseconds * 1e-9
    stamp = odom.header.stamp.sec + odom.header.stamp.nanosec * 1e-9
    assert 0.0 <= ros_now - stamp < 0.5
    assert spin(executor, lambda: h.last_status().get("autopilot") == "px4", 5)

    # ROS -> FCU: SET_ATTITUDE_TARGET stream (PX4: normalised thrust through the hover point).
    h.sending = True
    assert spin(executor, lambda: len(peer.messages("SET_ATTITUDE_TARGET")) >= 10, 10.0)
    sat = peer.messages("SET_ATTITUDE_TARGET")[-1][1]
    q_NF = frames.quat_xyzw_from_wxyz(sat.q)
    assert euler_from_quat(q_NF) == pytest.approx([0.17, 0.0, math.pi / 2], abs=1e-6)
    assert (sat.type_mask, sat.target_system, sat.thrust) == (7, 1, pytest.approx(0.4))
    arrivals = [t for t, _ in peer.messages("SET_ATTITUDE_TARGET")]
    assert np.median(np.diff(arrivals[-10:])) == pytest.approx(0.02, abs=0.008)

    # LANDING_TARGET in PX4's local NED: vehicle (3, 1, -2) + relative (1.0, 0.5, 2.0).
    h.target_r = (0.5, 1.0, -2.0)
    assert spin(executor, lambda: len(peer.messages("LANDING_TARGET")) >= 3, 5.0)
    lt = peer.messages("LANDING_TARGET")[-1][1]
    assert (lt.frame, lt.position_valid) == (mavlink.MAV_FRAME_LOCAL_NED, 1)
    assert (lt.x, lt.y, lt.z, lt.distance) == pytest.approx((4.0, 1.5, 0.0, math.sqrt(5.25)), abs=1e-5)
    assert abs(lt.time_usec * 1e-6 - peer.boot_time_s()) < 0.5  # mapped back to FCU boot time
    h.target_r = None

    # TIMESYNC requests are answered with our clock in FCU boot time (PX4 offset ~ 0).
    ts1 = peer.send_timesync_request()
    assert spin(executor, lambda: any(m.ts1 == ts1 for _, m in peer.messages("TIMESYNC")), 3.0)
    reply = next(m for _, m in peer.messages("TIMESYNC") if m.ts1 == ts1)
    assert abs(reply.tc1 - ts1) * 1e-9 < 0.05

    # Services report the FCU's COMMAND_ACK.
    res = h.call(executor, spin, SetBool, "/mavros_bridge/arm", SetBool.Request(data=True))
    assert res.success and "ACCEPTED" in res.message and peer.state.armed
    peer.deny_modes = {"PRECLAND"}
    res = h.call(executor, spin, Trigger, "/mavros_bridge/set_mode/land", Trigger.Request())
    assert not res.success and "DENIED" in res.message
    res = h.call(executor, spin, Trigger, "/mavros_bridge/set_mode/offboard", Trigger.Request())
    assert res.success and peer.mode() == "OFFBOARD"
    assert spin(executor, lambda: h.last_status().get("armed") and h.last_status()["mode"] == "OFFBOARD", 5)

    # Stale input stops the stream (how soon, setpoint_timeout_s, is measured on an injected
    # clock in test_setpoint_stream_stops_on_stale_inputs; wall-clock bounds flake under load).
    def stopped():
        counters = h.last_status().get("counters", {})
        return sum(v for k, v in counters.items() if k.startswith("stream.stopped."))

    stopped_before = stopped()
    h.sending = False
    assert spin(executor, lambda: stopped() > stopped_before, 10.0), h.last_status()  # it says why
    # ... and sends nothing while stopped: between two later status reports (the count grows each
    # period it sends nothing), not one setpoint more. Events, not a wall-clock gap.
    s1 = stopped()
    assert spin(executor, lambda: stopped() > s1, 10.0)
    n_stopped, s2 = len(peer.messages("SET_ATTITUDE_TARGET")), stopped()
    assert spin(executor, lambda: stopped() > s2, 10.0)
    assert len(peer.messages("SET_ATTITUDE_TARGET")) == n_stopped
    # NaN setpoints are rejected and counted, and never restart the stream.
    n_before = len(peer.messages("SET_ATTITUDE_TARGET"))
    h.setpoint_q = np.array([float("nan"), 0.0, 0.0, 1.0])
    h.sending = True
    assert spin(executor, lambda: h.last_status().get("counters", {}).get("setpoint.not_finite", 0) > 10, 5)
    assert len(peer.messages("SET_ATTITUDE_TARGET")) == n_before
    # Valid values with stamps 1 s old: stale, refused, counted.
    h.setpoint_q = quat_from_euler(0.17, 0.0, 0.0)
    h.stamp_offset_s = -1.0
    assert spin(executor, lambda: h.last_status().get("counters", {}).get("setpoint.stale", 0) > 10, 5)
    assert h.last_status()["counters"].get("wrench.stale", 0) > 10
    assert len(peer.messages("SET_ATTITUDE_TARGET")) == n_before
    h.sending = False
    h.stamp_offset_s = 0.0

    # Fuzzed, truncated and wrong-CRC datagrams: counted, survived, telemetry continues.
    rng_fuzz = np.random.default_rng(3)
    good = peer.link.mav.attitude_quaternion_encode(0, 1, 0, 0, 0, 0, 0, 0).pack(peer.link.mav)
    for i in range(300):
        if i % 3 == 0:
            peer.send_raw(rng_fuzz.bytes(int(rng_fuzz.integers(1, 280))))
        elif i % 3 == 1:
            peer.send_raw(good[: int(rng_fuzz.integers(1, len(good)))])
        else:
            bad = bytearray(good)
            bad[-2] ^= 0x5A
            peer.send_raw(bytes(bad))
    n_odom = len(h.got["odom"])
    assert spin(executor, lambda: len(h.got["odom"]) > n_odom + 20, 5.0)
    assert spin(executor, lambda: h.last_status().get("link", {}).get("bad_data", 0) >= 100, 3.0)
    assert proc.poll() is None

    # Link loss: FCU silent -> /mavros_bridge/connected false (after link_timeout_s: measured on
    # an injected clock in test_fcu_monitor_tracks_heartbeat_and_detects_link_loss).
    peer.silent = True
    assert spin(executor, lambda: h.got["connected"][-1] is False, 10.0)
    assert spin(executor, lambda: h.last_status()["link_losses"] == 1, 5.0)
    peer.silent = False
    assert spin(executor, lambda: h.got["connected"][-1] is True, 3.0)
    assert proc.poll() is None


def test_ardupilot_signed_link(start_node, rclpy_context, executor, spin, peer_factory, tmp_path):
    key_file = tmp_path / "signing.key"
    key_file.write_text(KEY.hex())
    port = free_udp_port()
    proc = start_bridge(start_node, port, f"signing_key_file:={key_file}", "link_timeout_s:=1.0")
    h = Harness(rclpy_context, executor)
    peer = peer_factory(port, autopilot="ardupilot", rates_hz={"HEARTBEAT": 4.0})
    # Unsigned FCU: every frame refused, never connected.
    assert spin(executor, lambda: h.last_status().get("link", {}).get("bad_signature", 0) > 50, 15.0), \
        proc.output()
    assert not h.got["odom"] and h.last_status()["connected"] is False
    # Same FCU, now signing with our key: accepted.
    peer.link.enable_signing(KEY, link_id=2, accept_unsigned=False, now_unix_s=time.time())
    assert spin(executor, lambda: h.got["odom"] and h.last_status().get("autopilot") == "ardupilot", 10.0)
    # The bridge's own messages are signed (the peer only accepts signed ones now).
    assert peer.link.stats["bad_signature"] == 0 and peer.messages("HEARTBEAT")

    # No setpoint stream yet: the offboard (GUIDED_NOGPS) switch is refused before asking the FCU.
    res = h.call(executor, spin, Trigger, "/mavros_bridge/set_mode/offboard", Trigger.Request())
    assert not res.success and "setpoint stream" in res.message
    assert not [m for _, m in peer.messages("COMMAND_LONG") if m.command == mavlink.MAV_CMD_DO_SET_MODE]
    # ArduCopter default: thrust is a climb rate; 1 m below the 3 m setpoint -> 0.5 + 0.5 * 1/2.5.
    h.altitude_sp = 3.0
    h.sending = True
    assert spin(executor, lambda: len(peer.messages("SET_ATTITUDE_TARGET")) >= 5, 10.0)
    assert peer.messages("SET_ATTITUDE_TARGET")[-1][1].thrust == pytest.approx(0.7, abs=1e-6)
    # LANDING_TARGET in ArduPilot's body FRD frame.
    h.target_r = (0.5, 1.0, -2.0)
    assert spin(executor, lambda: len(peer.messages("LANDING_TARGET")) >= 3, 5.0)
    lt = peer.messages("LANDING_TARGET")[-1][1]
    assert lt.frame == mavlink.MAV_FRAME_BODY_FRD and lt.distance == pytest.approx(math.sqrt(5.25))
    los = np.array([-math.tan(lt.angle_y), math.tan(lt.angle_x), 1.0]) * lt.z
    assert np.allclose(los, [lt.x, lt.y, lt.z], atol=1e-5)
    res = h.call(executor, spin, Trigger, "/mavros_bridge/set_mode/offboard", Trigger.Request())
    assert res.success and peer.mode() == "GUIDED_NOGPS"
    assert proc.poll() is None


@pytest.mark.parametrize("param,expected,code", [
    ("thrust_mode:=throttle", "parameter 'thrust_mode'", 2),  # 2: refused parameters, as every node
    ("signing_key_file:=/nonexistent/key", "parameter 'signing_key_file'", 2),
    ("connection_url:=serial:/dev/nonexistent-fcu:57600", "cannot open the MAVLink link", 1),
    ("frame_prefix:=/uav1", "parameter 'frame_prefix'", 2),
])
def test_bad_start_up_exits_nonzero_with_a_clear_message(start_node, param, expected, code):
    proc = start_bridge(start_node, free_udp_port(), param)
    deadline = time.monotonic() + 15.0
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # waiting for process exit, not for ROS discovery
    assert proc.poll() == code
    assert expected in proc.output()


# --- issue 16: single hostile messages and calls (each of these failed before the hardening)
def target_odom(node, x, y=0.0, z=-2.0, stamp_offset_s=0.0, frame="quad_enu"):
    t = Odometry()
    t.header.stamp = (node.get_clock().now() + Duration(seconds=stamp_offset_s)).to_msg()
    t.header.frame_id, t.child_frame_id = frame, "landing_target"
    t.pose.pose.position.x, t.pose.pose.position.y, t.pose.pose.position.z = x, y, z
    return t


def counter(h, name):
    return h.last_status().get("counters", {}).get(name, 0)


def test_landing_target_beyond_float32_does_not_kill_the_node(start_node, rclpy_context, executor, spin,
                                                              peer_factory, param_client):
    """x = 1e39 killed the node (OverflowError in pymavlink); 1e30 and 3e38 went to the FCU."""
    port = free_udp_port()
    proc = start_bridge(start_node, port)
    h = Harness(rclpy_context, executor)
    peer = peer_factory(port, autopilot="px4", rates_hz={"HEARTBEAT": 4.0})
    assert spin(executor, lambda: h.got["odom"] and h.last_status().get("connected"), 15.0), proc.output()
    for x in (1e39, 1e30, 3e38, -1e39):
        # Each one counted: the target topic keeps the last message only, so on a busy machine a
        # message sent while the node is busy can be replaced by the next; resend until counted
        # (this test sent 12 at a fixed 20 ms pace and once saw 11 under load).
        before = counter(h, "landing_target.implausible")
        for _ in range(20):
            h.pub_target.publish(target_odom(h.node, x))
            if spin(executor, lambda b=before: counter(h, "landing_target.implausible") > b, 0.5):
                break
        else:
            raise AssertionError(f"x = {x} never counted: {h.last_status()}")
    assert proc.poll() is None, proc.output()
    assert peer.messages("LANDING_TARGET") == []
    # Good targets still go out, and the bound is a run-time parameter.
    h.pub_target.publish(target_odom(h.node, 0.5))
    assert spin(executor, lambda: len(peer.messages("LANDING_TARGET")) == 1, 5.0)
    ok, reason = param_client("mavros_bridge").set("envelope.max_target_distance_m", "1.0")
    assert ok, reason
    before = counter(h, "landing_target.implausible")
    h.pub_target.publish(target_odom(h.node, 0.5))  # 2.06 m away: now beyond the envelope
    assert spin(executor, lambda: counter(h, "landing_target.implausible") > before, 5.0)
    assert len(peer.messages("LANDING_TARGET")) == 1 and proc.poll() is None


def test_heartbeat_from_another_component_does_not_take_over(start_node, rclpy_context, executor, spin,
                                                            peer_factory):
    """A HEARTBEAT from the FCU's system with another component made the bridge drop the FCU's telemetry."""
    port = free_udp_port()
    proc = start_bridge(start_node, port)
    h = Harness(rclpy_context, executor)
    peer = peer_factory(port, autopilot="px4", rates_hz={"HEARTBEAT": 4.0})
    assert spin(executor, lambda: h.got["odom"] and h.last_status().get("autopilot") == "px4", 15.0), \
        proc.output()
    mav = peer.link.mav
    for _ in range(5):  # an autopilot-looking heartbeat from component 2 of system 1
        peer.inject(mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                         0, 0, mavlink.MAV_STATE_ACTIVE), component_id=2)
    assert spin(executor, lambda: peer.pending() == 0, 5.0)
    n = len(h.got["odom"])
    assert spin(executor, lambda: len(h.got["odom"]) > n + 50, 5.0), h.last_status()
    assert spin(executor, lambda: counter(h, "heartbeat.not_fcu") >= 5, 5.0), h.last_status()
    assert h.last_status()["autopilot"] == "px4" and proc.poll() is None


def test_future_stamped_inputs_are_refused_as_future(start_node, rclpy_context, executor, spin, peer_factory):
    """With setpoint_timeout_s 1 s, setpoints stamped 0.5 s ahead were taken (and looked fresh).

    On a bridge with frame_prefix uav1/ (issue 18): its outputs are in uav1/ frames, and inputs in
    uav1/base_link and uav1/quad_enu pass the frame check (the stamp check comes after it) while
    the plain names are wrong frames.
    """
    port = free_udp_port()
    proc = start_bridge(start_node, port, "setpoint_timeout_s:=1.0", "frame_prefix:=uav1/")
    h = Harness(rclpy_context, executor, FrameNames.from_parameter("uav1/"))
    peer = peer_factory(port, autopilot="px4", rates_hz={"HEARTBEAT": 4.0})
    assert spin(executor, lambda: all(h.got[k] for k in ("odom", "imu", "range"))
                and h.last_status().get("connected"), 15.0), proc.output()
    odom = h.got["odom"][-1]
    assert (odom.header.frame_id, odom.child_frame_id) == ("map", "uav1/base_link")
    assert (h.got["imu"][-1].header.frame_id, h.got["range"][-1].header.frame_id) == (
        "uav1/base_link", "uav1/lidar_link")
    assert_tf_is_the_odometry(h, executor, spin, odom, "uav1/quad_enu")  # map -> uav1/base_link, ...
    h.stamp_offset_s = 0.5
    h.sending = True

    def targets_refused(reason, frame):
        h.pub_target.publish(target_odom(h.node, 0.5, stamp_offset_s=0.3, frame=frame))  # depth 1: resend
        return counter(h, f"landing_target.{reason}") >= 5

    assert spin(executor, lambda: targets_refused("future", "uav1/quad_enu"), 5.0), h.last_status()
    assert spin(executor, lambda: targets_refused("wrong_frame", "quad_enu"), 5.0), h.last_status()
    assert spin(executor, lambda: counter(h, "setpoint.future") > 10 and counter(h, "wrench.future") > 10,
                5.0), h.last_status()
    assert peer.messages("SET_ATTITUDE_TARGET") == [] and peer.messages("LANDING_TARGET") == []
    h.stamp_offset_s = 0.0  # good stamps, but the wrench in the plain base_link: no thrust, no stream
    h.frames = PLAIN
    assert spin(executor, lambda: counter(h, "wrench.wrong_frame") > 10, 5.0), h.last_status()
    assert peer.messages("SET_ATTITUDE_TARGET") == []
    h.frames = FrameNames.from_parameter("uav1/")  # ... in uav1/base_link: the stream starts
    assert spin(executor, lambda: len(peer.messages("SET_ATTITUDE_TARGET")) >= 5, 5.0)
    assert proc.poll() is None


def test_sixty_concurrent_service_calls_are_all_answered(start_node, rclpy_context, executor, spin,
                                                        peer_factory):
    """40 of 60 concurrent calls never reached the handlers (rclpy's default request queue of 10)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    port = free_udp_port()
    proc = start_bridge(start_node, port)
    h = Harness(rclpy_context, executor)
    peer_factory(port, autopilot="px4", rates_hz={"HEARTBEAT": 4.0})
    assert spin(executor, lambda: h.last_status().get("connected"), 15.0), proc.output()
    # The clients of one service share its reply topic: with rclpy's default depth of 10 a client
    # in a burst of 60 replies can lose its own (a client-side limit, not the bridge's).
    deep = QoSProfile(depth=256, reliability=ReliabilityPolicy.RELIABLE)
    clients = [h.node.create_client(SetBool, "/mavros_bridge/arm", qos_profile=deep) if i % 2 else
               h.node.create_client(Trigger, "/mavros_bridge/set_mode/hold", qos_profile=deep)
               for i in range(60)]
    assert spin(executor, lambda: all(c.service_is_ready() for c in clients), 30.0)
    futures = [c.call_async(SetBool.Request(data=True) if i % 2 else Trigger.Request())
               for i, c in enumerate(clients)]
    assert spin(executor, lambda: all(f.done() for f in futures), 30.0), \
        f"{sum(not f.done() for f in futures)} of 60 calls never answered"
    answers = [f.result() for f in futures]
    assert any(a.success for a in answers)  # the FCU accepted some; the rest were told why not
    assert all(a.success or "busy" in a.message for a in answers), [a.message for a in answers]
    assert spin(executor, lambda: counter(h, "services.arm.answered") == 30
                and counter(h, "services.set_mode_hold.answered") == 30, 5.0), h.last_status()
    assert counter(h, "services.arm.calls") == 30 and proc.poll() is None
