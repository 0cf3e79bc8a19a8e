"""The installed node, started as `ros2 run` would, fed synthetic camera, odometry, IMU and lidar."""

import json
import math
import time

import numpy as np
import pytest
from ir_beacon_tracker.testing.synth import render_beacon, to_mono8
from nav_msgs.msg import Odometry
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.frames import PLAIN
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import camera_info_from_model, image_from_array, stamp_from_s
from precland_common.ros.diagnostics import find_status, status_level, status_values, subscribe
from precland_common.testing.messages import hover_imu
from sensor_msgs.msg import CameraInfo, Image, Imu, Range
from std_msgs.msg import String

from precland_interfaces.msg import TargetVisibility

STATUS_TOPIC = itf.TRACKER_STATUS
CAM = CameraModel()
P_REL_W = np.array([0.2, -0.15, -2.8])  # beacon relative to the vehicle; the lidar sees the top
ALTITUDE_M = 3.0

# The harness stamps its frames at their exposure: the tracker configured as for such a camera
# (its defaults are for a Pixy stamped on arrival, 40 ms later).
EXPOSURE_STAMPED = ("--ros-args", "-p", "time_offset_estimation:=false", "-p", "time_offset_initial_s:=0.0")


def _odom(t_s: float, q=(0.0, 0.0, 0.0, 1.0), v_x_mps: float = 0.0) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp_from_s(t_s)
    msg.header.frame_id, msg.child_frame_id = itf.WORLD_FRAME, itf.BODY_FRAME
    msg.pose.pose.position.z = ALTITUDE_M
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    msg.twist.twist.linear.x = v_x_mps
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
        self.pub_imu = n.create_publisher(Imu, itf.QUAD_IMU, itf.SENSOR_QOS)
        self.pub_range = n.create_publisher(Range, itf.QUAD_RANGE, itf.SENSOR_QOS)
        self.target, self.visible, self.status = [], [], []
        n.create_subscription(Odometry, itf.LANDING_TARGET_ODOM, self.target.append, itf.COMMAND_QOS)
        n.create_subscription(TargetVisibility, itf.LANDING_TARGET_VISIBLE, self.visible.append,
                              itf.COMMAND_QOS)
        n.create_subscription(String, STATUS_TOPIC, lambda m: self.status.append(json.loads(m.data)),
                              itf.STATE_QOS)
        self.diagnostics = []
        subscribe(n, self.diagnostics)

    def wait_connected(self, node_proc, timeout_s=20.0):
        pubs = (self.pub_info, self.pub_image, self.pub_odom, self.pub_imu, self.pub_range)
        ok = self.spin(self.executor, lambda: all(p.get_subscription_count() > 0 for p in pubs)
                       and self.node.count_publishers(itf.LANDING_TARGET_ODOM) > 0
                       and self.node.count_publishers(itf.LANDING_TARGET_VISIBLE) > 0, timeout_s)
        assert ok, node_proc.output()

    def send_frames(self, n_frames, image_fn, odom_q=(0.0, 0.0, 0.0, 1.0), info=True, odom_fn=None,
                    imu_fn=None):
        """``odom_fn(t) -> Odometry`` replaces the two odometry messages of each frame, ``imu_fn(t)
        -> Imu`` the IMU messages (default: hovering, one at each odometry stamp)."""
        stamps = []
        rng = np.random.default_rng(0)
        odom_fn = odom_fn or (lambda t: _odom(t, odom_q))
        imu_fn = imu_fn or (lambda t: hover_imu(int(t * 1e9)))
        for _ in range(n_frames):
            t = time.time()  # stamps follow the wall clock: the node rejects stale images
            if info:
                self.pub_info.publish(camera_info_from_model(CAM))
            self.pub_imu.publish(imu_fn(t))
            self.pub_odom.publish(odom_fn(t))
            self.pub_range.publish(_range(t))
            self.pub_imu.publish(imu_fn(t + 0.0025))
            self.pub_odom.publish(odom_fn(t + 0.0025))
            self.pub_image.publish(image_fn(t, rng))
            stamps.append(stamp_from_s(t))
            deadline = time.monotonic() + 0.02
            while time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.005)
        return stamps

    def track(self, node_proc, n_estimates=5, max_batches=30):
        """Good frames in batches until the node publishes estimates (discovery may lose the first)."""
        for _ in range(max_batches):
            # More than init_detections (10) in a batch: the first frame after a pause may find no
            # odometry covering its exposure (the prior offset reaches back 40 ms) and is rejected.
            self.send_frames(15, _beacon_image)
            if self.spin(self.executor, lambda: len(self.target) >= n_estimates, 0.5):
                return
        raise AssertionError(f"no estimates: {node_proc.output()}")

    def rejected(self, reason):
        """The newest status's count of ``reason`` (0 before any status)."""
        return self.status[-1]["rejected"].get(reason, 0) if self.status else 0

    def tracks_again_and_counted(self, node_proc, reason, count, n_frames=30, n_estimates=15):
        """Good frames after an attack: the estimates resume and ``reason`` was counted ``count`` times."""
        before = len(self.target)
        self.send_frames(n_frames, _beacon_image)
        assert self.spin(self.executor, lambda: len(self.target) >= before + n_estimates, 10.0), \
            node_proc.output()
        assert self.spin(self.executor, lambda: self.rejected(reason) >= count, 10.0), self.status[-1:]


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
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED)
    harness.wait_connected(proc)
    # Batches until 20 estimates (a starved node refuses frames whose odometry came late).
    stamps = []
    for _ in range(20):
        stamps += harness.send_frames(20, _beacon_image)
        if spin(harness.executor, lambda: len(harness.target) >= 20, 1.0):
            break
    assert len(harness.target) >= 20, proc.output()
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
    # Every frame is answered (true once fused; a frame refused, e.g. odometry that came too late
    # on a busy machine, is answered false and counted), and the newest is visible.
    answers = [b.visible for b in harness.visible]
    assert True in answers and answers[-1], answers
    # Each answer carries the stamp of the image it answers, in the image's frame.
    for b in harness.visible:
        assert (b.header.stamp.sec, b.header.stamp.nanosec) in sent
        assert b.header.frame_id == PLAIN.camera_optical
    late_false = answers[answers.index(True):].count(False)

    def counted():  # the status may come up to 1 s after the answers
        return late_false <= (sum(harness.status[-1]["rejected"].values()) if harness.status else 0)

    assert spin(harness.executor, counted, 3.0), (answers, harness.status[-1:])
    assert proc.poll() is None


def test_node_rejects_bad_input_with_a_warning_and_no_output(start_node, harness, spin):
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED)
    harness.wait_connected(proc)
    harness.send_frames(10, _beacon_image, info=False)  # no CameraInfo yet
    spin(harness.executor, lambda: False, 0.3)
    assert harness.target == [] and harness.visible == []
    harness.send_frames(10, lambda t, rng: _beacon_image(t, rng, "bgr8"))  # wrong encoding
    harness.send_frames(10, lambda t, rng: _beacon_image(t, rng, frame_id="camera"))  # wrong frame
    harness.send_frames(10, _beacon_image, odom_q=(math.nan, 0.0, 0.0, 1.0))  # NaN attitude
    spin(harness.executor, lambda: False, 0.5)
    # The last image without CameraInfo was held and processed when the first CameraInfo came
    # (a simulator may publish an image before its CameraInfo); the frames whose odometry was
    # NaN (not stored) are answered 'not visible' (one answer per frame the tracker takes, for
    # the lockstep barrier); nothing else gave output.
    answers = [b.visible for b in harness.visible]
    assert harness.target == [] and answers[0] is True and len(answers) > 1 and not any(answers[1:])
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


def _finite_and_near(msg, max_distance_m=100.0) -> bool:
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    values = [p.x, p.y, p.z, v.x, v.y, v.z, *msg.pose.covariance, *msg.twist.covariance,
              msg.twist.twist.angular.z]
    return all(math.isfinite(x) for x in values) and math.hypot(p.x, p.y, p.z) <= max_distance_m


def test_images_stamped_in_the_future_are_rejected_and_cannot_blind_the_tracker(start_node, harness, spin):
    """Issue 16: three images stamped in the future filled the pending queue; every later good
    frame was dropped as no_vehicle_state for the rest of the flight."""
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED)
    harness.wait_connected(proc)
    harness.track(proc)
    harness.send_frames(5, lambda t, rng: _beacon_image(t + 3600.0, rng))
    harness.tracks_again_and_counted(proc, "image_future", 1, n_frames=40, n_estimates=20)
    assert "image_future" in proc.output()
    assert proc.poll() is None


def test_odometry_stamped_in_the_future_is_rejected_and_cannot_poison_the_history(start_node, harness, spin):
    """One /quad/odom an hour ahead used to push every real sample out of the odometry history."""
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED)
    harness.wait_connected(proc)
    harness.track(proc)
    harness.pub_odom.publish(_odom(time.time() + 3600.0))
    spin(harness.executor, lambda: False, 0.2)
    harness.tracks_again_and_counted(proc, "odom_future", 1)
    assert proc.poll() is None


def test_bad_imu_messages_are_rejected_counted_and_the_tracker_goes_on(start_node, harness, spin):
    """NaN, beyond 16 g, the wrong frame, an hour ahead: refused by reason, never integrated."""
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED)
    harness.wait_connected(proc)
    harness.track(proc)

    def bad(t):
        msg = hover_imu(int(t * 1e9))
        msg.linear_acceleration.x = math.nan
        return msg

    def huge(t):
        msg = hover_imu(int(t * 1e9))
        msg.linear_acceleration.z = 1e30
        return msg

    harness.send_frames(5, _beacon_image, imu_fn=bad)
    harness.send_frames(5, _beacon_image, imu_fn=huge)
    harness.send_frames(5, _beacon_image, imu_fn=lambda t: hover_imu(int(t * 1e9), frame_id="imu_link"))
    harness.pub_imu.publish(hover_imu(int((time.time() + 3600.0) * 1e9)))
    harness.tracks_again_and_counted(proc, "imu_invalid", 20)
    for reason, count in (("imu_frame", 10), ("imu_future", 1)):
        assert spin(harness.executor, lambda r=reason, c=count: harness.rejected(r) >= c, 10.0), \
            harness.status[-1:]
    assert all(_finite_and_near(m) for m in harness.target)
    assert proc.poll() is None


def test_implausible_odometry_is_rejected_and_the_output_stays_finite_and_near(start_node, harness, spin):
    """One odometry at 1e308 m/s is finite and used to overflow the filter (NaN estimates)."""
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED)
    harness.wait_connected(proc)
    harness.track(proc)
    harness.send_frames(10, _beacon_image, odom_fn=lambda t: _odom(t, v_x_mps=1e308))
    harness.tracks_again_and_counted(proc, "odom_implausible", 10)
    assert all(_finite_and_near(m) for m in harness.target)
    assert proc.poll() is None


def test_status_topic_publishes_the_rejection_counts_by_reason(start_node, harness, spin):
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node")
    harness.wait_connected(proc)
    assert spin(harness.executor, lambda: bool(harness.status), 10.0), "no status"
    # The camera time offset is reported: before any evidence, the prior of config/ir_beacon_tracker.yaml.
    assert (harness.status[0]["time_offset_s"], harness.status[0]["time_offset_sigma_s"]) == (0.04, 0.02)
    harness.track(proc)  # the node hears us
    harness.send_frames(3, lambda t, rng: _beacon_image(t, rng, "bgr8"))
    harness.send_frames(4, _beacon_image, odom_q=(math.nan, 0.0, 0.0, 1.0))
    bad_range = _range(time.time())
    bad_range.range = math.nan
    harness.pub_range.publish(bad_range)

    def counted():
        rejected = harness.status[-1]["rejected"]
        return (rejected.get("encoding", 0) >= 3 and rejected.get("odom_nonfinite", 0) >= 8
                and rejected.get("range_invalid", 0) >= 1)

    assert spin(harness.executor, counted, 10.0), harness.status[-1]
    # A late subscriber (transient local) still gets the current counts.
    late = []
    harness.node.create_subscription(String, STATUS_TOPIC, lambda m: late.append(json.loads(m.data)),
                                     itf.STATE_QOS)
    assert spin(harness.executor, lambda: bool(late) and late[-1]["rejected"].get("encoding", 0) >= 3, 10.0)
    for reason in ("encoding", "odom_nonfinite", "range_invalid"):
        assert f"rejected ({reason})" in proc.output()  # first occurrence logged at once
    # The same counts on /diagnostics (1 Hz on the node clock), beside the filter and the inputs.
    def diagnostic(item):
        return find_status(harness.diagnostics, f"ir_beacon_tracker: {item}")

    assert spin(harness.executor, lambda: diagnostic("rejections") is not None
                and int(status_values(diagnostic("rejections")).get("encoding", 0)) >= 3, 10.0)
    filter_values = status_values(diagnostic("filter"))
    assert filter_values["phase"] in ("empty", "initialising", "tracking")
    assert "time_offset_s" in filter_values and status_level(diagnostic("filter")) == 0  # CameraInfo came
    inputs = status_values(diagnostic("inputs"))
    assert int(inputs["image.count"]) > 0 and inputs["image.topic"].endswith(itf.CAMERA_IMAGE)
    assert inputs["image.min_hz"] == "20" and inputs["odom.min_hz"] == "10"  # from the filter's parameters
    assert proc.poll() is None


def test_envelope_parameters_can_change_at_run_time(start_node, harness, param_client, spin):
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED)
    client = param_client("ir_beacon_tracker")
    assert client.get("envelope.max_target_distance_m").double_value == 100.0
    ok, reason = client.set("envelope.max_target_distance_m", "1.0")  # the beacon is 2.8 m away
    assert ok, reason
    harness.wait_connected(proc)

    def refused():
        return harness.rejected("estimate_implausible") >= 1

    for _ in range(30):
        harness.send_frames(10, _beacon_image)
        if spin(harness.executor, refused, 0.5):
            break
    assert refused(), harness.status[-1:]
    assert harness.target == []  # nothing beyond the envelope is ever published
    ok, reason = client.set("envelope.max_target_distance_m", "100")
    assert ok, reason
    harness.track(proc)
    ok, reason = client.set("envelope.min_altitude_m", "1000.0")
    assert not ok and "envelope.min_altitude_m" in reason
    assert proc.poll() is None


def test_frame_prefix_frames_and_the_sensor_mounts_on_tf_static(start_node, harness, param_client, spin):
    """frame_prefix 'uav1/': images must be in uav1/camera_optical (the plain frame is refused and
    counted), estimates come in uav1/quad_enu; /tf_static holds base_link -> camera_optical from the
    camera_mount parameters and base_link -> lidar_link, again after a recalibration."""
    from precland_common.core.rotations import rotation_from_quat
    from precland_common.ros.tf import TF_STATIC_QOS
    from tf2_msgs.msg import TFMessage

    static = []
    harness.node.create_subscription(TFMessage, itf.TF_STATIC, static.append, TF_STATIC_QOS)
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED,
                      "-p", "frame_prefix:=uav1/")
    assert spin(harness.executor, lambda: bool(static), 20.0), proc.output()
    mounts = {t.child_frame_id: t for t in static[-1].transforms}
    assert set(mounts) == {"uav1/camera_optical", "uav1/lidar_link"}
    assert {t.header.frame_id for t in mounts.values()} == {"uav1/base_link"}

    def pose(t):
        r, p = t.transform.rotation, t.transform.translation
        return rotation_from_quat(np.array([r.x, r.y, r.z, r.w])), np.array([p.x, p.y, p.z])

    R, p = pose(mounts["uav1/camera_optical"])
    assert np.allclose(R, CameraMount().R_BC, atol=1e-12) and np.allclose(p, CameraMount().p_BC_B_m)
    R, p = pose(mounts["uav1/lidar_link"])
    assert np.allclose(R @ [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]) and np.allclose(p, 0.0)  # beam down

    def odom(t):
        msg = _odom(t)
        msg.child_frame_id = "uav1/base_link"
        return msg

    harness.wait_connected(proc)
    harness.send_frames(10, _beacon_image, odom_fn=odom)  # images in the plain camera_optical
    assert spin(harness.executor, lambda: harness.rejected("image_frame_id") >= 1, 10.0), harness.status[-1:]
    assert harness.target == []
    for _ in range(30):
        harness.send_frames(15, lambda t, rng: _beacon_image(t, rng, frame_id="uav1/camera_optical"),
                            odom_fn=odom)
        if spin(harness.executor, lambda: len(harness.target) >= 3, 0.5):
            break
    assert harness.target, proc.output()
    assert {(m.header.frame_id, m.child_frame_id) for m in harness.target} == {
        ("uav1/quad_enu", "uav1/landing_target")}
    ok, reason = param_client("ir_beacon_tracker").set("camera_mount.p_BC_B_m", "[0.0, 0.01, -0.1]")
    assert ok, reason

    def recalibrated():
        cam = [t for t in static[-1].transforms if t.child_frame_id == "uav1/camera_optical"]
        return bool(cam) and np.allclose(pose(cam[0])[1], [0.0, 0.01, -0.1])

    assert spin(harness.executor, recalibrated, 10.0), static[-1]


def test_in_lockstep_a_frames_answer_waits_for_the_odometry_at_its_stamp(start_node, harness, spin):
    """lockstep_answer_slack_s (the start script's 4 ms): a frame the tracker can already process
    (its odometry 4.5 ms short of the stamp, within odom_max_extrapolation_s) is answered only
    once odometry within 4 ms of its stamp has come, estimate and visibility together, nothing lost."""
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node", *EXPOSURE_STAMPED,
                      "-p", "lockstep_answer_slack_s:=0.004")
    harness.wait_connected(proc)
    harness.track(proc)  # each frame's odometry reaches past its stamp: answered at once
    rng = np.random.default_rng(1)
    t = time.time()
    # The IMU with the odometry: while /quad/imu flows a frame also waits for it (arrival order).
    harness.pub_imu.publish(hover_imu(int((t - 0.0045) * 1e9)))
    harness.pub_odom.publish(_odom(t - 0.0045))
    harness.pub_range.publish(_range(t - 0.0045))
    spin(harness.executor, lambda: False, 0.2)  # the odometry in before the image
    n_visible, n_target = len(harness.visible), len(harness.target)
    harness.pub_image.publish(_beacon_image(t, rng))
    # Held: nothing for this frame while the odometry stays 4.5 ms short (0.5 s of waiting).
    assert not spin(harness.executor, lambda: len(harness.visible) > n_visible, 0.5), proc.output()
    harness.pub_imu.publish(hover_imu(int((t - 0.003) * 1e9)))
    harness.pub_odom.publish(_odom(t - 0.003))
    assert spin(harness.executor, lambda: len(harness.visible) > n_visible
                and len(harness.target) > n_target, 10.0), proc.output()
    assert harness.visible[-1].visible
    stamp = harness.target[-1].header.stamp
    assert (stamp.sec, stamp.nanosec) == (stamp_from_s(t).sec, stamp_from_s(t).nanosec)
    assert proc.poll() is None
