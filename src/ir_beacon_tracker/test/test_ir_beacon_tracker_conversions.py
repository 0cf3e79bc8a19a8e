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
