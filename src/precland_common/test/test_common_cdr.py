"""ros/cdr.py against rclpy's own serialization: what the raw 400 Hz paths read and write."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.envelope import Envelope
from precland_common.core.rotations import quat_from_euler
from precland_common.ros import cdr
from precland_common.ros.conversions import (
    InvalidMessage,
    message_stamp_ns,
    stamp_from_ns,
    vehicle_state_from_odometry,
)
from precland_common.testing.fuzz import WIRE_KINDS, mutate_wire
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

# Frame ids of every length mod 8 (the values' alignment depends on it), and a non-ASCII one.
FRAMES = ["", "m", "ma", "map", "odom", "world", "uav1/map", "base_link", "uav12/base_link", "kärnten"]


def _odometry(rng, frame="map", child="base_link", t_ns=1_234_567_891) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id, msg.child_frame_id = frame, child
    p, v, w = rng.normal(size=3) * 10, rng.normal(size=3), rng.normal(size=3)
    q = quat_from_euler(*rng.uniform(-0.5, 0.5, 3))
    pose, twist = msg.pose.pose, msg.twist.twist
    for part, values in ((pose.position, p), (pose.orientation, q), (twist.linear, v), (twist.angular, w)):
        for axis, value in zip("xyzw", values):
            setattr(part, axis, float(value))
    msg.pose.covariance = [float(c) for c in rng.normal(size=36)]
    msg.twist.covariance = [float(c) for c in rng.normal(size=36)]
    return msg


def _odometry_values(msg: Odometry) -> list[float]:
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return [p.x, p.y, p.z, o.x, o.y, o.z, o.w, *msg.pose.covariance,
            lin.x, lin.y, lin.z, ang.x, ang.y, ang.z, *msg.twist.covariance]


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("child", ["base_link", "", "abcdefg"])
def test_odometry_decodes_as_rclpy_serialized_it(frame, child):
    msg = _odometry(np.random.default_rng(len(frame) + 7 * len(child)), frame, child)
    d = cdr.decode(cdr.ODOMETRY, serialize_message(msg))
    assert (d.frame_id, d.strings, d.stamp_ns) == (frame, (child,), 1_234_567_891)
    assert d.values.tolist() == _odometry_values(msg)  # exactly: the same float64 bytes


@pytest.mark.parametrize("frame", FRAMES)
def test_imu_and_wrench_decode_as_rclpy_serialized_them(frame):
    rng = np.random.default_rng(len(frame))
    imu = Imu()
    imu.header.frame_id, imu.header.stamp = frame, stamp_from_ns(5_000_000_123)
    imu.orientation.x, imu.orientation.w = 0.1, float(math.sqrt(1 - 0.01))
    imu.orientation_covariance = [float(c) for c in rng.normal(size=9)]
    imu.angular_velocity.y, imu.angular_velocity_covariance[4] = 0.3, 0.01
    imu.linear_acceleration.z, imu.linear_acceleration_covariance[8] = 9.81, 0.02
    d = cdr.decode(cdr.IMU, serialize_message(imu))
    assert (d.frame_id, d.stamp_ns) == (frame, 5_000_000_123)
    assert d.values[cdr.IMU_ORIENTATION].tolist() == [0.1, 0.0, 0.0, imu.orientation.w]
    assert d.values[cdr.IMU_ORIENTATION_COVARIANCE].tolist() == list(imu.orientation_covariance)
    assert d.values[cdr.IMU_ANGULAR_VELOCITY].tolist() == [0.0, 0.3, 0.0]
    assert d.values[cdr.IMU_ANGULAR_VELOCITY_COVARIANCE][4] == 0.01
    assert d.values[cdr.IMU_LINEAR_ACCELERATION].tolist() == [0.0, 0.0, 9.81]
    assert d.values[cdr.IMU_LINEAR_ACCELERATION_COVARIANCE][8] == 0.02
    w = WrenchStamped()
    w.header.frame_id = frame
    w.wrench.force.z, w.wrench.torque.x, w.wrench.torque.z = 26.0, -0.1, 0.02
    d = cdr.decode(cdr.WRENCH_STAMPED, serialize_message(w))
    assert d.frame_id == frame and d.values.tolist() == [0.0, 0.0, 26.0, -0.1, 0.0, 0.02]


@pytest.mark.parametrize("frame", FRAMES)
def test_writer_bytes_deserialize_to_the_message(frame):
    rng = np.random.default_rng(3)
    expected = _odometry(rng, frame, "base_link", t_ns=-1)  # stamps before 0 too (sec < 0)
    fixed = np.array(_odometry_values(expected))
    writer = cdr.Writer(cdr.ODOMETRY, frame, ("base_link",), fixed)
    for t_ns in (-1, 0, 999_999_999, 1_000_000_000, 12_345_678_901_234):
        p = rng.normal(size=3)
        got = deserialize_message(writer.write(t_ns, (0, p)), Odometry)
        expected.header.stamp = stamp_from_ns(t_ns)
        expected.pose.pose.position.x, expected.pose.pose.position.y, expected.pose.pose.position.z = (
            float(c) for c in p)
        assert got == expected  # every field: what was not written kept its value
    assert cdr.time_bytes(2_500_000_000) == serialize_message(Clock(clock=stamp_from_ns(2_500_000_000)))


def test_writer_refuses_wrong_strings_values_and_chunks():
    with pytest.raises(ValueError, match="1 strings"):
        cdr.Writer(cdr.ODOMETRY, "map")
    with pytest.raises(ValueError, match="85 values"):
        cdr.Writer(cdr.ODOMETRY, "map", ("base_link",), np.zeros(84))
    writer = cdr.Writer(cdr.WRENCH_STAMPED, "base_link")
    good = writer.write(5, (0, (1.0,)))
    with pytest.raises(ValueError, match="outside"):  # checked before anything is written
        writer.write(9, (1, (2.0,)), (4, (1.0, 2.0, 3.0)))
    assert writer.write(5) == good
    for t_ns in (2**31 * 10**9, -(2**31 + 1) * 10**9):  # beyond an int32 sec
        with pytest.raises(ValueError, match="int32"):
            writer.write(t_ns)
        with pytest.raises(ValueError, match="int32"):
            cdr.time_bytes(t_ns)


def test_state_from_bytes_is_the_state_from_the_message_bit_for_bit():
    rng = np.random.default_rng(11)
    envelope = Envelope()
    for _ in range(50):
        msg = _odometry(rng, t_ns=int(rng.integers(0, 10**12)))
        a = vehicle_state_from_odometry(msg, envelope)
        b = vehicle_state_from_odometry(serialize_message(msg), envelope)
        assert a.t_s == b.t_s
        for name in ("p_W_m", "v_W_mps", "q_WB_xyzw", "w_B_radps"):
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
            assert getattr(b, name).flags.writeable  # a copy, not a view of the received bytes
        assert message_stamp_ns(msg, "odom") == message_stamp_ns(serialize_message(msg), "odom")


@pytest.mark.parametrize("field,reason", [("frame", "odom_frame"), ("nan", "odom_nonfinite"),
                                          ("quaternion", "odom_quaternion"), ("far", "odom_implausible")])
def test_bad_states_in_bytes_are_refused_for_the_same_reasons(field, reason):
    msg = _odometry(np.random.default_rng(0))
    if field == "frame":
        msg.header.frame_id = "odom"
    elif field == "nan":
        msg.twist.twist.angular.y = math.nan
    elif field == "quaternion":
        msg.pose.pose.orientation.w = 3.0
    else:
        msg.pose.pose.position.x = 1e9
    for form in (msg, serialize_message(msg)):
        with pytest.raises(InvalidMessage) as info:
            vehicle_state_from_odometry(form, Envelope())
        assert info.value.reason == reason


@pytest.mark.parametrize("kind", WIRE_KINDS)
def test_corrupted_bytes_are_refused_as_malformed(kind):
    raw = serialize_message(_odometry(np.random.default_rng(1)))
    for seed in range(20):
        bad, _ = mutate_wire(raw, np.random.default_rng(seed), kind)
        with pytest.raises(InvalidMessage) as info:
            vehicle_state_from_odometry(bad)
        assert info.value.reason in ("odom_malformed", "odom_frame")  # random bytes may parse as frames
        if kind in ("truncated", "empty", "big_endian", "string_length", "trailing"):
            assert info.value.reason == "odom_malformed", str(info.value)
    with pytest.raises(InvalidMessage) as info:
        message_stamp_ns(b"\x00\x01", "wrench")
    assert info.value.reason == "wrench_malformed"


def test_a_stamp_nanosec_beyond_a_second_is_malformed_in_either_form():
    """(sec = now - 3, nanosec = 3.5e9) summed would read as a fresh stamp: refused, by name."""
    msg = _odometry(np.random.default_rng(3))
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 3_500_000_000
    for form in (msg, serialize_message(msg)):
        for call in (lambda f: vehicle_state_from_odometry(f), lambda f: message_stamp_ns(f, "odom")):
            with pytest.raises(InvalidMessage) as info:
                call(form)
            assert info.value.reason == "odom_malformed" and "nanosec" in str(info.value)
    msg.header.stamp.nanosec = 999_999_999  # the largest valid one
    assert message_stamp_ns(serialize_message(msg), "odom") == 7_999_999_999


def test_up_to_three_padding_bytes_are_accepted():
    raw = serialize_message(_odometry(np.random.default_rng(2)))
    assert cdr.decode(cdr.ODOMETRY, raw + b"\x00\x00\x00").values.tolist() == cdr.decode(
        cdr.ODOMETRY, raw).values.tolist()
    with pytest.raises(cdr.MalformedMessage):
        cdr.decode(cdr.ODOMETRY, raw + bytes(4))
