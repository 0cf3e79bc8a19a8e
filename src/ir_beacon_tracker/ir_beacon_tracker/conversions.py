"""Messages <-> core types (pure functions; the only module that knows both worlds).

Functions that take a message raise :class:`InvalidMessage` with a short
``reason`` (used as the rejection counter's key) when the message cannot be
used.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from dob_controller.core.rotations import rotation_from_quat
from dob_controller.core.validation import ParameterError
from dob_controller.interfaces import TARGET_FRAME, TARGET_RELATIVE_FRAME, UNKNOWN_VARIANCE
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image, Range

from ir_beacon_tracker.core.camera import SUPPORTED_DISTORTION_MODELS, CameraModel
from ir_beacon_tracker.core.history import RangeSample, VehicleSample
from ir_beacon_tracker.core.tracker import TargetEstimate


class InvalidMessage(ValueError):
    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def stamp_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_s(stamp: Time) -> float:
    return stamp_ns(stamp) * 1e-9


def camera_model_from_info(msg: CameraInfo) -> CameraModel:
    model = (msg.distortion_model or "").strip()
    if model not in SUPPORTED_DISTORTION_MODELS:
        raise InvalidMessage("camera_info", f"unsupported distortion_model '{model}'")
    k = list(msg.k)
    try:
        return CameraModel(width_px=int(msg.width), height_px=int(msg.height), fx_px=float(k[0]),
                           fy_px=float(k[4]), cx_px=float(k[2]), cy_px=float(k[5]),
                           distortion=tuple(float(d) for d in msg.d))
    except ParameterError as exc:
        raise InvalidMessage("camera_info", str(exc)) from exc


def camera_info_from_model(camera: CameraModel, frame_id: str) -> CameraInfo:
    msg = CameraInfo()
    msg.header.frame_id = frame_id
    msg.width, msg.height = camera.width_px, camera.height_px
    msg.distortion_model = "plumb_bob" if len(camera.distortion) in (0, 4, 5) else "rational_polynomial"
    msg.d = [float(d) for d in camera.distortion]
    msg.k = [float(v) for v in camera.K.ravel()]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [camera.fx_px, 0.0, camera.cx_px, 0.0, 0.0, camera.fy_px, camera.cy_px, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


def image_to_array(msg: Image) -> np.ndarray:
    """(height, width) uint8 view of a mono8 image (row padding in ``step`` allowed)."""
    if msg.encoding != "mono8":
        raise InvalidMessage("encoding", f"expected mono8, got '{msg.encoding}'")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0 or step < w or len(msg.data) < h * step:
        raise InvalidMessage("image_size", f"{w}x{h} step {step} with {len(msg.data)} bytes")
    data = np.frombuffer(bytes(msg.data) if not isinstance(msg.data, (bytes, bytearray, memoryview))
                         else msg.data, dtype=np.uint8)
    return data[:h * step].reshape(h, step)[:, :w]


def image_from_array(img: np.ndarray, stamp: Time, frame_id: str) -> Image:
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = "mono8"
    msg.is_bigendian = 0
    msg.step = int(img.shape[1])
    msg.data = np.ascontiguousarray(img, dtype=np.uint8).tobytes()
    return msg


def vehicle_sample_from_odom(msg: Odometry) -> VehicleSample:
    """Pose in map (ENU), twist in base_link (FLU) -> sample with the velocity in ENU axes."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    q = np.array([o.x, o.y, o.z, o.w], dtype=float)
    v_B = np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z])
    w_B = np.array([msg.twist.twist.angular.x, msg.twist.twist.angular.y, msg.twist.twist.angular.z])
    if not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise InvalidMessage("odom_attitude", f"quaternion {q.tolist()} is not a finite unit quaternion")
    v_W = rotation_from_quat(q) @ v_B
    sample = VehicleSample(stamp_s(msg.header.stamp), np.array([p.x, p.y, p.z]), v_W, q, w_B)
    if not (np.all(np.isfinite(sample.p_W_m)) and np.all(np.isfinite(v_W)) and np.all(np.isfinite(w_B))):
        raise InvalidMessage("odom_nonfinite", "position, velocity or rates hold NaN/inf")
    return sample


def range_sample_from_msg(msg: Range) -> tuple[RangeSample, float, float]:
    """(sample, min_range, max_range) of a downward lidar reading."""
    sample = RangeSample(stamp_s(msg.header.stamp), float(msg.range))
    return sample, float(msg.min_range), float(msg.max_range)


def _cov6(block3: np.ndarray) -> list[float]:
    cov = np.zeros((6, 6))
    cov[0:3, 0:3] = block3
    cov[3, 3] = cov[4, 4] = cov[5, 5] = UNKNOWN_VARIANCE
    return [float(v) for v in cov.ravel()]


def target_odom_msg(estimate: TargetEstimate, stamp: Time) -> Odometry:
    """/landing_target/odom: target relative to the vehicle in vehicle-centred ENU axes."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = TARGET_RELATIVE_FRAME
    msg.child_frame_id = TARGET_FRAME
    pos = msg.pose.pose.position
    pos.x, pos.y, pos.z = (float(v) for v in estimate.p_rel_W_m)
    msg.pose.pose.orientation.w = 1.0
    msg.pose.covariance = _cov6(estimate.P_p_m2)
    lin = msg.twist.twist.linear
    lin.x, lin.y, lin.z = (float(v) for v in estimate.v_rel_W_mps)
    msg.twist.covariance = _cov6(estimate.P_v_rel_m2ps2)
    if estimate.turn_rate_radps is not None and math.isfinite(estimate.turn_rate_var_rad2ps2):
        msg.twist.twist.angular.z = float(estimate.turn_rate_radps)
        msg.twist.covariance[35] = min(float(estimate.turn_rate_var_rad2ps2), 0.5 * UNKNOWN_VARIANCE)
    return msg
