"""Messages <-> core types: frames, units, layouts and rejections."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from dob_controller.core.rotations import quat_from_euler
from ir_beacon_tracker.conversions import (
    InvalidMessage,
    camera_info_from_model,
    camera_model_from_info,
    image_from_array,
    image_to_array,
    stamp_ns,
    target_odom_msg,
    vehicle_sample_from_odom,
)
from ir_beacon_tracker.core.camera import CameraModel
from ir_beacon_tracker.core.tracker import TargetEstimate
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image

from dob_controller import interfaces as itf


def test_camera_info_round_trip_keeps_intrinsics_and_distortion():
    cam = CameraModel(distortion=(-0.1, 0.02, 0.001, 0.0, 0.0))
    back = camera_model_from_info(camera_info_from_model(cam, itf.CAMERA_OPTICAL_FRAME))
    assert back == cam


@pytest.mark.parametrize("model,d", [("equidistant", [0.1, 0.0, 0.0, 0.0]), ("plumb_bob", [0.1, 0.2, 0.3])])
def test_unsupported_or_malformed_distortion_is_rejected(model, d):
    msg = camera_info_from_model(CameraModel(), itf.CAMERA_OPTICAL_FRAME)
    msg.distortion_model, msg.d = model, d
    with pytest.raises(InvalidMessage) as info:
        camera_model_from_info(msg)
    assert info.value.reason == "camera_info"


def test_uncalibrated_camera_info_is_rejected():
    msg = camera_info_from_model(CameraModel(), itf.CAMERA_OPTICAL_FRAME)
    msg.k = [0.0] * 9
    with pytest.raises(InvalidMessage):
        camera_model_from_info(msg)


def test_image_with_row_padding_is_read_without_the_padding():
    img = np.arange(200 * 320, dtype=np.uint32).reshape(200, 320).astype(np.uint8)
    msg = Image(height=200, width=320, encoding="mono8", step=336)
    padded = np.zeros((200, 336), np.uint8)
    padded[:, :320] = img
    msg.data = padded.tobytes()
    assert np.array_equal(image_to_array(msg), img)
    assert np.array_equal(image_to_array(image_from_array(img, Time(), "camera_optical")), img)


@pytest.mark.parametrize("encoding,step,n_bytes,reason", [("bgr8", 960, 192000, "encoding"),
                                                          ("mono16", 640, 128000, "encoding"),
                                                          ("mono8", 320, 1000, "image_size"),
                                                          ("mono8", 100, 64000, "image_size")])
def test_bad_images_are_rejected_with_their_reason(encoding, step, n_bytes, reason):
    msg = Image(height=200, width=320, encoding=encoding, step=step)
    msg.data = bytes(n_bytes)
    with pytest.raises(InvalidMessage) as info:
        image_to_array(msg)
    assert info.value.reason == reason


def test_odometry_twist_is_rotated_from_flu_to_enu():
    msg = Odometry()
    msg.header.stamp = Time(sec=12, nanosec=500_000_000)
    q = quat_from_euler(0.0, 0.0, math.pi / 2)  # nose pointing north (+y)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    msg.twist.twist.linear.x = 2.0  # forward in the body
    msg.twist.twist.angular.z = 0.3
    sample = vehicle_sample_from_odom(msg)
    assert sample.t_s == 12.5
    assert np.allclose(sample.v_W_mps, [0.0, 2.0, 0.0])
    assert np.allclose(sample.w_B_radps, [0.0, 0.0, 0.3])  # body rates stay in the body


@pytest.mark.parametrize("q", [(math.nan, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.5, 0.5)])
def test_nan_or_non_unit_attitude_is_rejected(q):
    msg = Odometry()
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    with pytest.raises(InvalidMessage) as info:
        vehicle_sample_from_odom(msg)
    assert info.value.reason == "odom_attitude"


def test_target_odometry_layout_matches_the_contract():
    P_p = np.diag([0.01, 0.02, 0.03])
    P_v = np.diag([0.1, 0.2, 0.3])
    est = TargetEstimate(1.0, np.array([1.0, -2.0, -3.0]), np.array([0.5, 0.0, 0.0]),
                         np.array([2.5, 1.0, 0.0]), P_p, P_v)
    stamp = Time(sec=7, nanosec=20_000_000)
    msg = target_odom_msg(est, stamp)
    assert stamp_ns(msg.header.stamp) == 7_020_000_000
    assert (msg.header.frame_id, msg.child_frame_id) == (itf.TARGET_RELATIVE_FRAME, itf.TARGET_FRAME)
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    assert (p.x, p.y, p.z) == (1.0, -2.0, -3.0)
    assert (v.x, v.y, v.z) == (0.5, 0.0, 0.0)  # relative velocity, not the target's own
    assert msg.pose.pose.orientation.w == 1.0
    cov_p = np.array(msg.pose.covariance).reshape(6, 6)
    cov_v = np.array(msg.twist.covariance).reshape(6, 6)
    assert np.array_equal(cov_p[:3, :3], P_p) and np.array_equal(cov_v[:3, :3], P_v)
    assert np.all(np.diag(cov_p)[3:] == 1e6) and np.all(cov_p[:3, 3:] == 0.0)


@pytest.mark.parametrize("turn_rate, var", [(0.6, 0.01), (None, math.inf)])
def test_turn_rate_goes_in_angular_z_and_the_planner_reads_it_back(turn_rate, var):
    from landing_planner.conversions import target_from_odom

    est = TargetEstimate(1.0, np.array([1.0, -2.0, -3.0]), np.array([0.5, 0.0, 0.0]),
                         np.array([2.5, 1.0, 0.0]), np.eye(3) * 0.01, np.eye(3) * 0.1,
                         turn_rate_radps=turn_rate, turn_rate_var_rad2ps2=var)
    msg = target_odom_msg(est, Time(sec=1))
    cov_v = np.array(msg.twist.covariance).reshape(6, 6)
    if turn_rate is None:
        assert msg.twist.twist.angular.z == 0.0 and cov_v[5, 5] == itf.UNKNOWN_VARIANCE
    else:
        assert msg.twist.twist.angular.z == turn_rate and cov_v[5, 5] == var
    assert target_from_odom(msg).turn_rate_radps == turn_rate
