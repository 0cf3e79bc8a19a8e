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
    with pytest.raises(conv.BadInput, match="stale"):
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


def test_status_json_is_strict_json():
    text = conv.status_json(FcuState(connected=True, autopilot="px4", mode="OFFBOARD"),
                            {"setpoint.stale": 3}, {"fcu_time_offset_s": None})
    data = json.loads(text)
    assert data["connected"] and data["mode"] == "OFFBOARD" and data["counters"] == {"setpoint.stale": 3}
