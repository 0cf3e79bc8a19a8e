"""The installed node, started as `ros2 run` would, fed synthetic camera, odometry and lidar."""

import math
import time

import numpy as np
import pytest
from ir_beacon_tracker.testing.synth import render_beacon, to_mono8
from nav_msgs.msg import Odometry
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import camera_info_from_model, image_from_array, stamp_from_s
from sensor_msgs.msg import CameraInfo, Image, Range
from std_msgs.msg import Bool

CAM = CameraModel()
P_REL_W = np.array([0.2, -0.15, -2.8])  # beacon relative to the vehicle; the lidar sees the top
ALTITUDE_M = 3.0


def _odom(t_s: float, q=(0.0, 0.0, 0.0, 1.0)) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp_from_s(t_s)
    msg.header.frame_id, msg.child_frame_id = itf.WORLD_FRAME, itf.BODY_FRAME
    msg.pose.pose.position.z = ALTITUDE_M
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    return msg


def _range(t_s: float) -> Range:
    msg = Range()
    msg.header.stamp = stamp_from_s(t_s)
    msg.header.frame_id = itf.BODY_FRAME
    msg.min_range, msg.max_range, msg.range = 0.05, 40.0, float(-P_REL_W[2])
    return msg


class Harness:
    def __init__(self, rclpy_context, executor, spin):
        import rclpy

        self.node = rclpy.create_node("tracker_test_harness", context=rclpy_context)
        executor.add_node(self.node)
        self.executor, self.spin = executor, spin
        n = self.node
        self.pub_info = n.create_publisher(CameraInfo, itf.CAMERA_INFO, itf.SENSOR_QOS)
        self.pub_image = n.create_publisher(Image, itf.CAMERA_IMAGE, itf.SENSOR_QOS)
        self.pub_odom = n.create_publisher(Odometry, itf.QUAD_ODOM, itf.SENSOR_QOS)
        self.pub_range = n.create_publisher(Range, itf.QUAD_RANGE, itf.SENSOR_QOS)
        self.target, self.visible = [], []
        n.create_subscription(Odometry, itf.LANDING_TARGET_ODOM, self.target.append, itf.COMMAND_QOS)
        n.create_subscription(Bool, itf.LANDING_TARGET_VISIBLE, self.visible.append, itf.COMMAND_QOS)

    def wait_connected(self, node_proc, timeout_s=20.0):
        pubs = (self.pub_info, self.pub_image, self.pub_odom, self.pub_range)
        ok = self.spin(self.executor, lambda: all(p.get_subscription_count() > 0 for p in pubs)
                       and self.node.count_publishers(itf.LANDING_TARGET_ODOM) > 0
                       and self.node.count_publishers(itf.LANDING_TARGET_VISIBLE) > 0, timeout_s)
        assert ok, node_proc.output()

    def send_frames(self, n_frames, image_fn, odom_q=(0.0, 0.0, 0.0, 1.0), info=True):
        stamps = []
        rng = np.random.default_rng(0)
        for _ in range(n_frames):
            t = time.time()  # stamps follow the wall clock: the node rejects stale images
            if info:
                self.pub_info.publish(camera_info_from_model(CAM))
            self.pub_odom.publish(_odom(t, odom_q))
            self.pub_range.publish(_range(t))
            self.pub_odom.publish(_odom(t + 0.0025, odom_q))
            self.pub_image.publish(image_fn(t, rng))
            stamps.append(stamp_from_s(t))
            deadline = time.monotonic() + 0.02
            while time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.005)
        return stamps


def _beacon_image(t_s, rng, encoding="mono8", frame_id=itf.CAMERA_OPTICAL_FRAME):
    img, _ = render_beacon(P_REL_W, np.array([0.0, 0.0, 0.0, 1.0]), CAM, CameraMount(), rng)
    msg = image_from_array(to_mono8(img), stamp_from_s(t_s), frame_id)
    if encoding != "mono8":
        msg.encoding = encoding
    return msg


@pytest.fixture
def harness(rclpy_context, executor, spin):
    h = Harness(rclpy_context, executor, spin)
    yield h
    h.node.destroy_node()


def test_node_publishes_the_estimate_stamped_with_the_image(start_node, harness, spin):
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node")
    harness.wait_connected(proc)
    stamps = harness.send_frames(40, _beacon_image)
    assert spin(harness.executor, lambda: len(harness.target) >= 20, 5.0), proc.output()
    sent = {(s.sec, s.nanosec) for s in stamps}
    for msg in harness.target:
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) in sent
        assert msg.header.frame_id == itf.TARGET_RELATIVE_FRAME and msg.child_frame_id == itf.TARGET_FRAME
    last = harness.target[-1]
    p = last.pose.pose.position
    assert np.allclose([p.x, p.y, p.z], P_REL_W, atol=0.02)
    v = last.twist.twist.linear
    assert math.hypot(v.x, v.y) < 0.3  # stationary target, hovering vehicle
    cov = np.array(last.pose.covariance).reshape(6, 6)
    assert 0.0 < cov[0, 0] < 0.01 and 0.0 < cov[2, 2] < 0.01 and cov[3, 3] > 1e3
    assert last.pose.pose.orientation.w == 1.0
    assert harness.visible and all(b.data for b in harness.visible)
    assert proc.poll() is None


def test_node_rejects_bad_input_with_a_warning_and_no_output(start_node, harness, spin):
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node")
    harness.wait_connected(proc)
    harness.send_frames(10, _beacon_image, info=False)  # no CameraInfo yet
    spin(harness.executor, lambda: False, 0.3)
    assert harness.target == [] and harness.visible == []
    harness.send_frames(10, lambda t, rng: _beacon_image(t, rng, "bgr8"))  # wrong encoding
    harness.send_frames(10, lambda t, rng: _beacon_image(t, rng, frame_id="camera"))  # wrong frame
    harness.send_frames(10, _beacon_image, odom_q=(math.nan, 0.0, 0.0, 1.0))  # NaN attitude
    spin(harness.executor, lambda: False, 0.5)
    # The last image without CameraInfo was held and processed when the first CameraInfo came
    # (a simulator may publish an image before its CameraInfo); nothing else gave output.
    assert harness.target == [] and [b.data for b in harness.visible] == [True]
    assert proc.poll() is None
    out = proc.output()
    for reason in ("no_camera_info", "encoding", "image_frame_id", "odom_nonfinite"):
        assert reason in out, out
    # Good input afterwards is tracked: the node recovered without a restart.
    harness.send_frames(20, _beacon_image)
    assert spin(harness.executor, lambda: len(harness.target) > 0, 5.0), proc.output()


def test_node_refuses_an_invalid_parameter_and_exits_non_zero(start_node):
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", "--ros-args", "-p", "gate_chi2:=-1.0")
    deadline = time.monotonic() + 15.0
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() not in (None, 0)
    assert "gate_chi2" in proc.output()
