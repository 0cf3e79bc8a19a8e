"""Fuzz: the installed tracker node under hostile camera, odometry, IMU and lidar messages.

Good traffic (a synthetic beacon 2.8 m below a hovering vehicle, so good frames give
estimates) on every input topic, each message replaced by a hostile copy
(precland_common.testing.fuzz.mutate: NaN/inf/1e30/1e39/1e308, zero and denormal
quaternions, stamps far in the past/future, wrong frames, resized arrays) with probability
0.5, seeded. The node must stay up, never publish a non-finite number or a target beyond
the envelope, and track again once the attack stops. PRECLAND_FUZZ_ROUNDS sets the rounds
(the soak benchmark), PRECLAND_FUZZ_REPORT collects the report.
"""

import json
import math
import time

import numpy as np
import rclpy
from ir_beacon_tracker.testing.synth import render_beacon, to_mono8
from nav_msgs.msg import Odometry
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.envelope import Envelope
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import camera_info_from_model, image_from_array, stamp_from_ns
from precland_common.testing.fuzz import FuzzRun, record, rounds_from_env
from precland_common.testing.messages import hover_imu, hover_odometry, lidar_range
from sensor_msgs.msg import CameraInfo, Image, Imu, Range
from std_msgs.msg import String

from precland_interfaces.msg import TargetVisibility

ROUNDS = rounds_from_env(800)
RECOVER_ROUNDS = 400  # > reset_timeout_s of frames: a filter left on a wrong source resets
SEED = 16
CAM = CameraModel()
P_REL_W = np.array([0.2, -0.15, -2.8])
ENVELOPE = Envelope()


def _image_factory():
    level = np.array([0.0, 0.0, 0.0, 1.0])
    img, _ = render_beacon(P_REL_W, level, CAM, CameraMount(), np.random.default_rng(3))
    img = to_mono8(img)
    return lambda t_ns: image_from_array(img, stamp_from_ns(t_ns))


def _camera_info(t_ns):
    return camera_info_from_model(CAM, stamp_from_ns(t_ns))


def _odom(t_ns):
    return hover_odometry(t_ns, altitude_m=3.0)


def _range(t_ns):
    return lidar_range(t_ns, float(-P_REL_W[2]))


def _check_target(msg):
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    why = ENVELOPE.target_violation([p.x, p.y, p.z], [v.x, v.y, v.z])
    frames = (msg.header.frame_id, msg.child_frame_id)
    if why is None and frames != (itf.TARGET_RELATIVE_FRAME, itf.TARGET_FRAME):
        why = f"frames {msg.header.frame_id!r} / {msg.child_frame_id!r}"
    return why


def test_ir_beacon_tracker_survives_hostile_input_and_recovers(start_node, rclpy_context, executor, spin):
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node")
    node = rclpy.create_node("ir_beacon_tracker_fuzzer", context=rclpy_context)
    executor.add_node(node)
    statuses = []
    node.create_subscription(String, "/ir_beacon_tracker/status", statuses.append, itf.STATE_QOS)
    run = FuzzRun(node, executor, spin, seed=SEED,
                  inputs={itf.CAMERA_INFO: (CameraInfo, itf.SENSOR_QOS, _camera_info),
                          itf.CAMERA_IMAGE: (Image, itf.SENSOR_QOS, _image_factory()),
                          itf.QUAD_IMU: (Imu, itf.SENSOR_QOS, hover_imu),
                          itf.QUAD_ODOM: (Odometry, itf.SENSOR_QOS, _odom),
                          itf.QUAD_RANGE: (Range, itf.SENSOR_QOS, _range)},
                  outputs={itf.LANDING_TARGET_ODOM: (Odometry, None, _check_target),
                           itf.LANDING_TARGET_VISIBLE: (TargetVisibility, None, None)})
    assert run.wait_matched(), proc.output()
    # Tracking before the attack, so that "it tracks again afterwards" means something.
    assert any(run.recover(20, itf.LANDING_TARGET_ODOM) > 0 for _ in range(30)), proc.output()
    t0 = time.monotonic()
    run.attack(ROUNDS, hostile_fraction=0.5)
    recovered = run.recover(RECOVER_ROUNDS, itf.LANDING_TARGET_ODOM)
    report = {**run.report(), "duration_s": round(time.monotonic() - t0, 1), "recovered_outputs": recovered}
    if statuses:
        report["rejected"] = json.loads(statuses[-1].data)["rejected"]
    record("ir_beacon_tracker", report, proc)
    print(report)
    assert proc.poll() is None, proc.output()
    assert report["hostile"] > ROUNDS  # about half of 5 messages a round (some cannot be serialised)
    assert report["violations"] == [], report["violations"][:10]
    assert recovered > 0, (report, proc.output()[-3000:])
    last = run.outputs[itf.LANDING_TARGET_ODOM][-1].pose.pose.position
    assert math.dist([last.x, last.y, last.z], P_REL_W) < 0.05  # on the beacon again

    # Counted by reason, never as a callback error: the IMU and odometry are read as bytes, and
    # the corrupted bytes among the hostile messages (FuzzRun's wire attacks) are refused by name.
    def rejected():
        return json.loads(statuses[-1].data)["rejected"] if statuses else {}
    assert any(k.startswith("wire_") for k in report["hostile_by_kind"]), report["hostile_by_kind"]
    def malformed():
        return rejected().get("odom_malformed", 0) + rejected().get("imu_malformed", 0)
    assert spin(executor, lambda: malformed() > 0, 5.0), rejected()
    assert not any(k.endswith("_error") for k in rejected()), rejected()
