"""Messages <-> core types (pure functions; the only module that knows both worlds).

Functions that take a message raise :class:`InvalidMessage` with a short
``reason`` (used as the rejection counter's key) when the message cannot be
used. Plausibility, not only finiteness: /quad/odom goes through the shared
conversion with the node's :class:`Envelope`, a CameraInfo must describe a
camera that can exist, and an estimate is checked against the envelope
before it is published (:func:`estimate_violation`).
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from precland_common.core import stamps
from precland_common.core.camera import CameraModel
from precland_common.core.envelope import Envelope
from precland_common.core.frames import PLAIN, FrameNames
from precland_common.ros import cdr
from precland_common.ros.conversions import (
    InvalidMessage,
    camera_model_from_info,
    checked_stamp_s,
    decoded,
    require_frame,
    vec3,
    vehicle_state_from_odometry,
)
from precland_common.ros.interfaces import UNKNOWN_VARIANCE
from sensor_msgs.msg import Image, Imu, Range

from ir_beacon_tracker.core.history import ImuSample, RangeSample
from ir_beacon_tracker.core.tracker import TargetEstimate
from precland_interfaces.msg import TargetVisibility

__all__ = ["InvalidMessage", "camera_from_info", "camera_model_from_info", "estimate_violation",
           "image_to_array", "imu_sample_from_msg", "vehicle_state_from_odometry", "range_sample_from_msg",
           "target_odom_msg", "visibility_msg"]

# Bounds of a camera that can exist (the IR-LOCK: 320 x 200 px, f ~ 277 px). Beyond them a
# CameraInfo is a broken or hostile message: a focal length of 1e-300 px puts every ray at
# infinity, one of 1e300 px every ray on the optical axis.
FOCAL_RANGE_PX = (1.0, 1.0e5)
MAX_ABS_DISTORTION = 1.0e3


def camera_from_info(msg) -> CameraModel:
    """The shared CameraInfo conversion plus plausibility; InvalidMessage('camera_info' or
    'camera_info_implausible')."""
    cam = camera_model_from_info(msg)
    low, high = FOCAL_RANGE_PX
    if not (low <= cam.fx_px <= high and low <= cam.fy_px <= high):
        raise InvalidMessage("camera_info_implausible",
                             f"focal lengths {cam.fx_px:.6g}, {cam.fy_px:.6g} px outside "
                             f"[{low:g}, {high:g}] px")
    if not (0.0 <= cam.cx_px <= cam.width_px and 0.0 <= cam.cy_px <= cam.height_px):
        raise InvalidMessage("camera_info_implausible",
                             f"principal point ({cam.cx_px:.6g}, {cam.cy_px:.6g}) px outside the "
                             f"{cam.width_px}x{cam.height_px} image")
    if any(abs(d) > MAX_ABS_DISTORTION for d in cam.distortion):
        raise InvalidMessage("camera_info_implausible", f"distortion coefficients {list(cam.distortion)}")
    return cam


def estimate_violation(estimate: TargetEstimate, envelope: Envelope) -> str | None:
    """Why an estimate must not be published (non-finite, or beyond the envelope), or None."""
    e = estimate
    numbers = np.concatenate([np.ravel(a) for a in (e.p_rel_W_m, e.v_rel_W_mps, e.P_p_m2, e.P_v_rel_m2ps2)])
    if not np.all(np.isfinite(numbers)):
        return "non-finite position, velocity or covariance"
    why = envelope.target_violation(e.p_rel_W_m, e.v_rel_W_mps)
    if why is None and e.turn_rate_radps is not None and not (
            abs(e.turn_rate_radps) <= envelope.max_body_rate_radps):
        why = f"turn rate {e.turn_rate_radps:.3g} rad/s beyond {envelope.max_body_rate_radps:g} rad/s"
    return why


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


def range_sample_from_msg(msg: Range) -> tuple[RangeSample, float, float]:
    """(sample, min_range, max_range) of a downward lidar reading."""
    sample = RangeSample(checked_stamp_s(msg.header.stamp, "range"), float(msg.range))
    return sample, float(msg.min_range), float(msg.max_range)


def imu_sample_from_msg(msg: Imu | bytes, body_frame: str) -> ImuSample:
    """/quad/imu (the message or its serialized bytes, ros/cdr.py) -> the specific force in body
    FLU and the attitude it carries (None when ``orientation_covariance[0]`` is -1, REP 145: not
    given); InvalidMessage 'imu_malformed' (bytes that are no Imu), 'imu_frame' unless the
    message is in ``body_frame``. A non-unit quaternion is refused by the IMU history."""
    if isinstance(msg, bytes):
        d = decoded(cdr.IMU, msg, "imu")
        require_frame(d.frame_id, body_frame, "imu")
        given = d.values[cdr.IMU_ORIENTATION_COVARIANCE.start] != -1.0
        q = d.values[cdr.IMU_ORIENTATION].copy() if given else None
        return ImuSample(stamps.s_from_ns(d.stamp_ns), d.values[cdr.IMU_LINEAR_ACCELERATION].copy(), q)
    require_frame(msg.header.frame_id, body_frame, "imu")
    t_s = checked_stamp_s(msg.header.stamp, "imu")
    o = msg.orientation
    q = None if msg.orientation_covariance[0] == -1.0 else np.array([o.x, o.y, o.z, o.w], dtype=float)
    return ImuSample(t_s, vec3(msg.linear_acceleration), q)


def _cov6(block3: np.ndarray) -> list[float]:
    cov = np.zeros((6, 6))
    cov[0:3, 0:3] = block3
    cov[3, 3] = cov[4, 4] = cov[5, 5] = UNKNOWN_VARIANCE
    return [float(v) for v in cov.ravel()]


def target_odom_msg(estimate: TargetEstimate, stamp: Time, frames: FrameNames = PLAIN) -> Odometry:
    """/landing_target/odom: target relative to the vehicle in vehicle-centred ENU axes
    (frames ``<prefix>quad_enu`` -> ``<prefix>landing_target``)."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frames.target_relative
    msg.child_frame_id = frames.target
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


def visibility_msg(stamp: Time, visible: bool, frames: FrameNames = PLAIN) -> TargetVisibility:
    """/landing_target/visible: the answer to the image stamped ``stamp`` (its optical frame)."""
    msg = TargetVisibility(visible=bool(visible))
    msg.header.stamp = stamp
    msg.header.frame_id = frames.camera_optical
    return msg
