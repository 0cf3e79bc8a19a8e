"""The shared ROS conversions: the validated /quad/odom path, stamps, CameraInfo, images."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from precland_common.core.camera import CameraModel
from precland_common.core.rotations import quat_from_euler
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import (
    InvalidMessage,
    camera_info_from_model,
    camera_model_from_info,
    stamp_from_ns,
    stamp_from_s,
    stamp_to_ns,
    stamp_to_s,
    vehicle_state_from_odometry,
)


def _odom(q=(0.0, 0.0, 0.0, 1.0), frame="map", child="base_link") -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame, child
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return msg


def test_camera_info_round_trip_keeps_intrinsics_and_distortion():
    cam = CameraModel(distortion=(-0.1, 0.02, 0.001, 0.0, 0.0))
    back = camera_model_from_info(camera_info_from_model(cam))
    assert back == cam


@pytest.mark.parametrize("model,d", [("equidistant", [0.1, 0.0, 0.0, 0.0]), ("plumb_bob", [0.1, 0.2, 0.3])])
def test_unsupported_or_malformed_distortion_is_rejected(model, d):
    msg = camera_info_from_model(CameraModel())
    msg.distortion_model, msg.d = model, d
    with pytest.raises(InvalidMessage) as info:
        camera_model_from_info(msg)
    assert info.value.reason == "camera_info"


def test_uncalibrated_camera_info_is_rejected():
    msg = camera_info_from_model(CameraModel())
    msg.k = [0.0] * 9
    with pytest.raises(InvalidMessage):
        camera_model_from_info(msg)


def test_odometry_twist_is_rotated_from_flu_to_enu():
    msg = _odom(quat_from_euler(0.0, 0.0, math.pi / 2))  # nose pointing north (+y)
    msg.header.stamp = Time(sec=12, nanosec=500_000_000)
    msg.twist.twist.linear.x = 2.0  # forward in the body
    msg.twist.twist.angular.z = 0.3
    sample = vehicle_state_from_odometry(msg)
    assert sample.t_s == 12.5
    assert np.allclose(sample.v_W_mps, [0.0, 2.0, 0.0])
    assert np.allclose(sample.w_B_radps, [0.0, 0.0, 0.3])  # body rates stay in the body


@pytest.mark.parametrize("q", [(math.nan, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.5, 0.5)])
def test_nan_or_non_unit_attitude_is_rejected(q):
    with pytest.raises(InvalidMessage) as info:
        vehicle_state_from_odometry(_odom(q))
    assert info.value.reason == ("odom_nonfinite" if math.isnan(q[0]) else "odom_quaternion")




@pytest.mark.parametrize("frame, child", [("odom", "base_link"), ("map", "base_footprint"), ("", "")])
def test_odometry_in_the_wrong_frames_is_rejected(frame, child):
    with pytest.raises(InvalidMessage) as info:
        vehicle_state_from_odometry(_odom(frame=frame, child=child))
    assert info.value.reason == "odom_frame"


@pytest.mark.parametrize("field", ["position", "linear", "angular"])
def test_nan_or_inf_anywhere_in_pose_or_twist_is_rejected(field):
    msg = _odom()
    target = {"position": msg.pose.pose.position, "linear": msg.twist.twist.linear,
              "angular": msg.twist.twist.angular}[field]
    target.y = math.inf
    with pytest.raises(InvalidMessage) as info:
        vehicle_state_from_odometry(msg)
    assert info.value.reason == "odom_nonfinite"


def test_a_quaternion_within_the_tolerance_is_accepted_and_normalised():
    state = vehicle_state_from_odometry(_odom((0.0, 0.0, 0.0, 1.0009)))
    assert np.linalg.norm(state.q_WB_xyzw) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(InvalidMessage):
        vehicle_state_from_odometry(_odom((0.0, 0.0, 0.0, 1.0011)))


@pytest.mark.parametrize("t_ns", [0, 1, 999_999_999, 1_000_000_000, 12_345_678_901_234, -1, -1_500_000_000])
def test_stamps_round_trip_exactly_in_nanoseconds(t_ns):
    stamp = stamp_from_ns(t_ns)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert stamp_to_ns(stamp) == t_ns
    assert stamp_to_s(stamp) == t_ns * 1e-9
    assert stamp_to_ns(stamp_from_s(t_ns * 1e-9)) == t_ns


def test_camera_info_carries_the_frame_and_a_zero_distortion_for_the_ideal_camera():
    msg = camera_info_from_model(CameraModel())
    assert msg.header.frame_id == itf.CAMERA_OPTICAL_FRAME and msg.distortion_model == "plumb_bob"
    assert list(msg.d) == [0.0] * 5 and not camera_model_from_info(msg).has_distortion
