"""Tracker messages <-> core types: image layout and rejections, the /landing_target/odom layout."""

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from ir_beacon_tracker.conversions import InvalidMessage, image_to_array, target_odom_msg
from ir_beacon_tracker.core.tracker import TargetEstimate
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import image_from_array, stamp_to_ns
from sensor_msgs.msg import Image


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


def test_target_odometry_layout_matches_the_contract():
    P_p = np.diag([0.01, 0.02, 0.03])
    P_v = np.diag([0.1, 0.2, 0.3])
    est = TargetEstimate(1.0, np.array([1.0, -2.0, -3.0]), np.array([0.5, 0.0, 0.0]),
                         np.array([2.5, 1.0, 0.0]), P_p, P_v)
    stamp = Time(sec=7, nanosec=20_000_000)
    msg = target_odom_msg(est, stamp)
    assert stamp_to_ns(msg.header.stamp) == 7_020_000_000
    assert (msg.header.frame_id, msg.child_frame_id) == (itf.TARGET_RELATIVE_FRAME, itf.TARGET_FRAME)
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    assert (p.x, p.y, p.z) == (1.0, -2.0, -3.0)
    assert (v.x, v.y, v.z) == (0.5, 0.0, 0.0)  # relative velocity, not the target's own
    assert msg.pose.pose.orientation.w == 1.0
    cov_p = np.array(msg.pose.covariance).reshape(6, 6)
    cov_v = np.array(msg.twist.covariance).reshape(6, 6)
    assert np.array_equal(cov_p[:3, :3], P_p) and np.array_equal(cov_v[:3, :3], P_v)
    assert np.all(np.diag(cov_p)[3:] == 1e6) and np.all(cov_p[:3, 3:] == 0.0)


@pytest.mark.parametrize("field,value", [("fx_px", 1e-300), ("fy_px", 1e30), ("cx_px", 1e30),
                                         ("cy_px", -5.0)])
def test_a_camera_info_of_a_camera_that_cannot_exist_is_rejected(field, value):
    from ir_beacon_tracker.conversions import camera_from_info
    from precland_common.core.camera import CameraModel
    from precland_common.ros.conversions import camera_info_from_model

    assert camera_from_info(camera_info_from_model(CameraModel())) == CameraModel()
    msg = camera_info_from_model(CameraModel())
    k = list(msg.k)
    k[{"fx_px": 0, "fy_px": 4, "cx_px": 2, "cy_px": 5}[field]] = value
    msg.k = k
    with pytest.raises(InvalidMessage) as info:
        camera_from_info(msg)
    assert info.value.reason in ("camera_info_implausible", "camera_info")


def test_an_estimate_beyond_the_envelope_or_not_finite_is_never_published():
    from ir_beacon_tracker.conversions import estimate_violation
    from precland_common.core.envelope import Envelope

    def est(p=(0.2, -0.1, -2.8), v=(0.5, 0.0, 0.0), turn_rate=None, P=None):
        P = np.eye(3) * 0.01 if P is None else P
        return TargetEstimate(1.0, np.array(p), np.array(v), np.zeros(3), P, np.eye(3) * 0.01,
                              turn_rate_radps=turn_rate)

    env = Envelope()
    assert estimate_violation(est(), env) is None and estimate_violation(est(turn_rate=0.4), env) is None
    assert "target" in estimate_violation(est(p=(0.0, 0.0, -150.0)), env)
    assert "relative speed" in estimate_violation(est(v=(1e30, 0.0, 0.0)), env)
    assert "turn rate" in estimate_violation(est(turn_rate=1e308), env)
    assert "non-finite" in estimate_violation(est(P=np.full((3, 3), np.nan)), env)
    assert estimate_violation(est(p=(0.0, 0.0, -150.0)), Envelope(max_target_distance_m=200.0)) is None


@pytest.mark.parametrize("with_attitude", [True, False])
def test_imu_bytes_give_the_sample_of_the_message(with_attitude):
    """The node reads /quad/imu as bytes (raw subscription): the same sample, the same refusals."""
    from ir_beacon_tracker.conversions import imu_sample_from_msg
    from precland_common.ros.conversions import stamp_from_ns
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    msg = Imu()
    msg.header.stamp, msg.header.frame_id = stamp_from_ns(3_002_500_000), "base_link"
    msg.orientation.x, msg.orientation.w = 0.6, 0.8
    msg.linear_acceleration.x, msg.linear_acceleration.z = 0.25, 9.75
    if not with_attitude:
        msg.orientation_covariance[0] = -1.0  # REP 145: no orientation
    typed = imu_sample_from_msg(msg, "base_link")
    raw = imu_sample_from_msg(serialize_message(msg), "base_link")
    assert typed.t_s == raw.t_s and typed.f_B_mps2.tolist() == raw.f_B_mps2.tolist() == [0.25, 0.0, 9.75]
    if with_attitude:
        assert typed.q_WB_xyzw.tolist() == raw.q_WB_xyzw.tolist() == [0.6, 0.0, 0.0, 0.8]
    else:
        assert typed.q_WB_xyzw is None and raw.q_WB_xyzw is None
    for form in (msg, serialize_message(msg)):
        with pytest.raises(InvalidMessage) as info:
            imu_sample_from_msg(form, "uav1/base_link")
        assert info.value.reason == "imu_frame"
    with pytest.raises(InvalidMessage) as info:
        imu_sample_from_msg(serialize_message(msg)[:40], "base_link")
    assert info.value.reason == "imu_malformed"


def test_imu_stamp_nanosec_beyond_a_second_is_malformed_in_either_form():
    from ir_beacon_tracker.conversions import imu_sample_from_msg
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    msg = Imu()
    msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec = "base_link", 4, 1_000_000_000
    for form in (msg, serialize_message(msg)):
        with pytest.raises(InvalidMessage) as info:
            imu_sample_from_msg(form, "base_link")
        assert info.value.reason == "imu_malformed"


def test_range_stamp_nanosec_beyond_a_second_is_malformed():
    from ir_beacon_tracker.conversions import range_sample_from_msg
    from sensor_msgs.msg import Range

    msg = Range()
    msg.min_range, msg.max_range, msg.range = 0.05, 40.0, 1.5
    msg.header.stamp.sec, msg.header.stamp.nanosec = 4, 1_000_000_000
    with pytest.raises(InvalidMessage) as info:
        range_sample_from_msg(msg)
    assert info.value.reason == "range_malformed"
    msg.header.stamp.sec, msg.header.stamp.nanosec = 5, 0
    assert range_sample_from_msg(msg)[0].t_s == 5.0
