"""ROS message <-> core conversions: field mapping and refusal of bad input."""

import json
import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from mavros_bridge.core.fcu import FcuState
from mavros_bridge.core.telemetry import ImuSample, OdomSample, RangeSample
from nav_msgs.msg import Odometry
from precland_common.core.frames import FrameNames
from precland_common.ros.conversions import stamp_from_s
from sensor_msgs.msg import Range

from mavros_bridge import conversions as conv


def pose(frame="map", q=(0.0, 0.0, 0.0, 1.0), z=2.0):
    m = PoseStamped()
    m.header.frame_id = frame
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = q
    m.pose.position.z = z
    return m


def test_setpoint_accepted_and_normalised():
    q, z = conv.setpoint_from_pose(pose(q=(0.0, 0.0, 0.0, 1.0005)))  # within the shared 1e-3 tolerance
    assert np.allclose(q, [0, 0, 0, 1]) and z == 2.0


@pytest.mark.parametrize("msg,reason", [
    (pose(frame="odom"), "wrong_frame"),
    (pose(q=(0.0, 0.0, 0.0, 0.9)), "not_unit_quaternion"),
    (pose(q=(0.0, 0.0, 0.0, 1.005)), "not_unit_quaternion"),  # ArduCopter would refuse it too
    (pose(q=(math.nan, 0.0, 0.0, 1.0)), "not_finite"),
    (pose(z=math.inf), "not_finite"),
])
def test_setpoint_refused(msg, reason):
    with pytest.raises(conv.BadInput) as err:
        conv.setpoint_from_pose(msg)
    assert err.value.reason == reason


def test_wrench_and_target_checks():
    w = WrenchStamped()
    w.header.frame_id = "base_link"
    w.wrench.force.z = 26.0
    assert conv.thrust_from_wrench(w) == 26.0
    w.wrench.force.z = -1.0
    with pytest.raises(conv.BadInput, match="negative_thrust"):
        conv.thrust_from_wrench(w)
    w.header.frame_id = "map"
    with pytest.raises(conv.BadInput, match="wrong_frame"):
        conv.thrust_from_wrench(w)
    t = Odometry()
    t.header.frame_id = "quad_enu"
    t.pose.pose.position.x, t.pose.pose.position.z = 0.5, -2.0
    assert np.allclose(conv.target_from_odom(t), [0.5, 0.0, -2.0])
    t.pose.pose.position.x = t.pose.pose.position.z = 0.0
    with pytest.raises(conv.BadInput, match="zero_distance"):
        conv.target_from_odom(t)


def test_require_recent_both_sides():
    stamp = Time(sec=100, nanosec=0)
    assert conv.require_recent(stamp, 100.15, 0.2) == 100.0
    with pytest.raises(conv.BadInput, match="stale"):
        conv.require_recent(stamp, 100.25, 0.2)
    with pytest.raises(conv.BadInput, match="future"):
        conv.require_recent(stamp, 99.7, 0.2)  # from the future


def test_output_messages_carry_the_sample():
    stamp = stamp_from_s(5.0)
    s = OdomSample(1.0, np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 0.0, 1.0]),
                   np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.5, 0.6]), np.zeros(3))
    o = conv.odom_msg(s, stamp)
    assert (o.header.frame_id, o.child_frame_id, o.header.stamp.sec) == ("map", "base_link", 5)
    assert (o.pose.pose.position.z, o.twist.twist.linear.y, o.twist.twist.angular.x) == (3.0, 0.2, 0.4)
    imu = conv.imu_msg(ImuSample(1.0, np.array([0.0, 0.0, 9.81]), np.zeros(3), None), stamp)
    assert imu.linear_acceleration.z == pytest.approx(9.81) and imu.orientation_covariance[0] == -1.0
    r = conv.range_msg(RangeSample(1.0, 1.53, 0.1, 12.0, 0.05), stamp)
    assert (r.header.frame_id, r.radiation_type, r.min_range, r.max_range) == (
        "lidar_link", Range.INFRARED, pytest.approx(0.1), pytest.approx(12.0))
    assert r.range == pytest.approx(1.53)
    assert r.variance == 0.0  # unknown, unless the bridge is told the rangefinder's noise


def test_a_frame_prefix_names_every_vehicle_frame_and_leaves_map_shared():
    """Issue 18: frame_prefix uav1/ (map stays shared); the plain names are wrong frames."""
    frames = FrameNames.from_parameter("uav1/")
    stamp = stamp_from_s(5.0)
    s = OdomSample(1.0, np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)]),
                   np.zeros(3), np.zeros(3), np.zeros(3))
    o = conv.odom_msg(s, stamp, frames)
    assert (o.header.frame_id, o.child_frame_id) == ("map", "uav1/base_link")
    imu = conv.imu_msg(ImuSample(1.0, np.zeros(3), np.zeros(3), None), stamp, frames)
    rng = conv.range_msg(RangeSample(1.0, 1.53, 0.1, 12.0, 0.05), stamp, frames, noise_std_m=0.02)
    assert (imu.header.frame_id, rng.header.frame_id) == ("uav1/base_link", "uav1/lidar_link")
    assert rng.variance == pytest.approx(0.02 ** 2)  # float32
    w = WrenchStamped()
    w.header.frame_id, w.wrench.force.z = "uav1/base_link", 26.0
    assert conv.thrust_from_wrench(w, frames=frames) == 26.0
    target = Odometry()
    target.header.frame_id, target.pose.pose.position.z = "uav1/quad_enu", -2.0
    assert np.allclose(conv.target_from_odom(target, frames=frames), [0.0, 0.0, -2.0])
    assert conv.setpoint_from_pose(pose(), frames=frames)[1] == 2.0  # map: never prefixed
    w.header.frame_id, target.header.frame_id = "base_link", "quad_enu"
    for check in (lambda: conv.thrust_from_wrench(w, frames=frames),
                  lambda: conv.target_from_odom(target, frames=frames)):
        with pytest.raises(conv.BadInput, match="wrong_frame"):
            check()


def test_status_json_is_strict_json():
    text = conv.status_json(FcuState(connected=True, autopilot="px4", mode="OFFBOARD"),
                            {"setpoint.stale": 3}, {"fcu_time_offset_s": None})
    data = json.loads(text)
    assert data["connected"] and data["mode"] == "OFFBOARD" and data["counters"] == {"setpoint.stale": 3}


# --- issue 16: plausibility and future stamps (each failed before the hardening)
def target(x=0.5, y=0.0, z=-2.0, vx=0.0):
    t = Odometry()
    t.header.frame_id = "quad_enu"
    t.pose.pose.position.x, t.pose.pose.position.y, t.pose.pose.position.z = x, y, z
    t.twist.twist.linear.x = vx
    return t


@pytest.mark.parametrize("x", [1e30, 3e38, 1e39, 150.0])
def test_landing_target_beyond_the_envelope_is_refused(x):
    """1e30 and 3e38 went to the FCU as LANDING_TARGET; 1e39 killed the node in pymavlink."""
    with pytest.raises(conv.BadInput) as err:
        conv.target_from_odom(target(x=x))
    assert err.value.reason == "implausible"


def test_landing_target_bounds_come_from_the_envelope():
    from precland_common.core.envelope import Envelope

    assert np.allclose(conv.target_from_odom(target(x=90.0)), [90.0, 0.0, -2.0])
    with pytest.raises(conv.BadInput, match="implausible"):
        conv.target_from_odom(target(x=90.0), Envelope(max_target_distance_m=50.0))
    with pytest.raises(conv.BadInput, match="implausible"):
        conv.target_from_odom(target(vx=1e30))  # relative velocity
    with pytest.raises(conv.BadInput, match="not_finite"):
        conv.target_from_odom(target(vx=math.nan))


def test_setpoint_altitude_and_thrust_beyond_the_envelope_are_refused():
    with pytest.raises(conv.BadInput, match="implausible"):
        conv.setpoint_from_pose(pose(z=1e6))
    with pytest.raises(conv.BadInput, match="implausible"):
        conv.setpoint_from_pose(pose(z=-1e6))
    w = WrenchStamped()
    w.header.frame_id = "base_link"
    w.wrench.force.z = 1e30
    with pytest.raises(conv.BadInput, match="implausible"):
        conv.thrust_from_wrench(w, max_thrust_n=56.0)


def test_future_stamps_are_refused_as_future_whatever_the_age_limit():
    """A landing target 0.3 s ahead passed the old symmetric check (limit 0.5 s)."""
    stamp = Time(sec=100, nanosec=300_000_000)
    with pytest.raises(conv.BadInput) as err:
        conv.require_recent(stamp, 100.0, 0.5)
    assert err.value.reason == "future"
    assert conv.require_recent(stamp, 100.15, 0.5) == pytest.approx(100.3)  # 0.15 s ahead: tolerated
    with pytest.raises(conv.BadInput) as err:
        conv.require_recent(Time(sec=3700), 100.0, 10.0)
    assert err.value.reason == "future"
