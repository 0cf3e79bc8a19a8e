"""Messages <-> the shared core types: stamps, the one validated /quad/odom conversion, CameraInfo.

Every node that reads the vehicle state calls :func:`vehicle_state_from_odometry`,
so a bad message is refused the same way (and counted under the same reason)
everywhere. Functions that take a message raise :class:`InvalidMessage` with a
short ``reason`` (a rejection counter's key) and a human-readable detail.
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo, Image

from precland_common.core import stamps
from precland_common.core.camera import SUPPORTED_DISTORTION_MODELS, CameraModel
from precland_common.core.envelope import Envelope
from precland_common.core.rotations import rotation_from_quat, unit_quaternion
from precland_common.core.state import VehicleState
from precland_common.core.validation import ParameterError
from precland_common.ros import cdr
from precland_common.ros.interfaces import BODY_FRAME, CAMERA_OPTICAL_FRAME, WORLD_FRAME


class InvalidMessage(ValueError):
    """A message that must not be used; ``reason`` is a short counter key, str() says why."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


# -- stamps ---------------------------------------------------------------------------------
def stamp_to_ns(stamp: Time) -> int:
    return stamps.ns_from_sec_nanosec(stamp.sec, stamp.nanosec)


def stamp_to_s(stamp: Time) -> float:
    return stamps.s_from_ns(stamp_to_ns(stamp))


def message_stamp_ns(msg, what: str) -> int:
    """The header stamp (ns) of a stamped message or of its serialized bytes; InvalidMessage
    '<what>_malformed' for bytes too short to hold one or a nanosec not below 1e9."""
    if isinstance(msg, bytes):
        try:
            return cdr.stamp_ns(msg)
        except cdr.MalformedMessage as exc:
            raise InvalidMessage(f"{what}_malformed", f"{what}: {exc}") from None
    return checked_stamp_ns(msg.header.stamp, what)


def checked_stamp_ns(stamp: Time, what: str) -> int:
    """stamp_to_ns, refusing a nanosec not below 1e9 as '<what>_malformed' (as the bytes are)."""
    why = stamps.nanosec_problem(stamp.nanosec)
    if why is not None:
        raise InvalidMessage(f"{what}_malformed", f"{what}: {why}")
    return stamp_to_ns(stamp)


def checked_stamp_s(stamp: Time, what: str) -> float:
    """checked_stamp_ns in s (stamp_to_s's arithmetic)."""
    return stamps.s_from_ns(checked_stamp_ns(stamp, what))


def decoded(layout: cdr.Layout, raw: bytes, what: str) -> cdr.Decoded:
    """cdr.decode, a failure as InvalidMessage('<what>_malformed')."""
    try:
        return cdr.decode(layout, raw)
    except cdr.MalformedMessage as exc:
        raise InvalidMessage(f"{what}_malformed", f"{what}: {exc}") from None


def stamp_from_ns(t_ns: int) -> Time:
    sec, nanosec = stamps.sec_nanosec_from_ns(t_ns)
    return Time(sec=sec, nanosec=nanosec)


def stamp_from_s(t_s: float) -> Time:
    return stamp_from_ns(stamps.ns_from_s(t_s))


# -- vehicle state --------------------------------------------------------------------------
def vec3(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def require_frame(frame_id: str, expected: str, what: str) -> None:
    """InvalidMessage('<what>_frame') unless ``frame_id`` is ``expected``."""
    if frame_id != expected:
        raise InvalidMessage(f"{what}_frame", f"{what}: frame_id '{frame_id}', expected '{expected}'")


def vehicle_state_from_odometry(msg: Odometry | bytes, envelope: Envelope | None = None,
                                world_frame: str = WORLD_FRAME, body_frame: str = BODY_FRAME) -> VehicleState:
    """/quad/odom (pose in map ENU, twist in base_link FLU) -> VehicleState with world-axes velocity.

    ``msg``: the message, or its serialized bytes (a ``raw=True`` subscription: see ros/cdr.py).
    Refused (InvalidMessage reason): 'odom_malformed' (bytes that are no Odometry, or a stamp
    nanosec not below 1e9),
    'odom_frame' (frame_id or child_frame_id), 'odom_nonfinite' (NaN/inf anywhere in pose or
    twist), 'odom_quaternion' (not a unit quaternion within QUATERNION_NORM_TOLERANCE),
    'odom_implausible' (outside ``envelope``: position, speed, body rates). The quaternion is
    normalised.
    """
    if isinstance(msg, bytes):
        d = decoded(cdr.ODOMETRY, msg, "odom")
        frame_id, child_frame_id, t_ns = d.frame_id, d.strings[0], d.stamp_ns
        p_W, q_raw = d.values[cdr.ODOM_POSITION], d.values[cdr.ODOM_ORIENTATION]
        v_B, w_B = d.values[cdr.ODOM_LINEAR], d.values[cdr.ODOM_ANGULAR]
        # pose (position + orientation) and twist are contiguous: two checks instead of four
        finite = bool(np.isfinite(d.values[:7]).all() and np.isfinite(d.values[43:49]).all())
    else:
        frame_id, child_frame_id = msg.header.frame_id, msg.child_frame_id
        t_ns = checked_stamp_ns(msg.header.stamp, "odom")
        o = msg.pose.pose.orientation
        q_raw = np.array([o.x, o.y, o.z, o.w], dtype=float)
        p_W = vec3(msg.pose.pose.position)
        v_B = vec3(msg.twist.twist.linear)
        w_B = vec3(msg.twist.twist.angular)
        finite = all(np.isfinite(a).all() for a in (q_raw, p_W, v_B, w_B))
    require_frame(frame_id, world_frame, "odom")
    if child_frame_id != body_frame:
        raise InvalidMessage("odom_frame", f"odom: child_frame_id '{child_frame_id}', "
                                           f"expected '{body_frame}'")
    if not finite:
        raise InvalidMessage("odom_nonfinite", "odom: NaN/inf in pose or twist")
    q = unit_quaternion(q_raw)
    if q is None:
        raise InvalidMessage("odom_quaternion",
                             f"odom: quaternion norm {float(np.linalg.norm(q_raw)):.4f}, not unit")
    state = VehicleState(stamps.s_from_ns(t_ns), p_W.copy(), rotation_from_quat(q) @ v_B, q, w_B.copy())
    if envelope is not None:
        why = envelope.state_violation(state.p_W_m, state.v_W_mps, state.w_B_radps)
        if why is not None:
            raise InvalidMessage("odom_implausible", f"odom: {why}")
    return state


# -- camera ---------------------------------------------------------------------------------
def camera_info_from_model(camera: CameraModel, stamp: Time | None = None,
                           frame_id: str = CAMERA_OPTICAL_FRAME) -> CameraInfo:
    """sensor_msgs/CameraInfo of the shared pinhole model (the simulator publishes it)."""
    msg = CameraInfo()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = int(camera.width_px), int(camera.height_px)
    msg.distortion_model = "plumb_bob" if len(camera.distortion) in (0, 4, 5) else "rational_polynomial"
    msg.d = [float(d) for d in camera.distortion] if camera.distortion else [0.0] * 5
    msg.k = [float(v) for v in camera.K.ravel()]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [float(v) for v in (camera.fx_px, 0.0, camera.cx_px, 0.0, 0.0, camera.fy_px, camera.cy_px, 0.0,
                                0.0, 0.0, 1.0, 0.0)]
    return msg


def camera_model_from_info(msg: CameraInfo) -> CameraModel:
    """The pinhole model of a CameraInfo (the tracker reads it); InvalidMessage('camera_info')."""
    model = (msg.distortion_model or "").strip()
    if model not in SUPPORTED_DISTORTION_MODELS:
        raise InvalidMessage("camera_info", f"unsupported distortion_model '{model}'")
    k = list(msg.k)
    d = tuple(float(v) for v in msg.d)
    try:
        return CameraModel(width_px=int(msg.width), height_px=int(msg.height), fx_px=float(k[0]),
                           fy_px=float(k[4]), cx_px=float(k[2]), cy_px=float(k[5]),
                           distortion=d if any(v != 0.0 for v in d) else ())  # all zero: none
    except ParameterError as exc:
        raise InvalidMessage("camera_info", str(exc)) from exc


def image_from_array(img: np.ndarray, stamp: Time, frame_id: str = CAMERA_OPTICAL_FRAME) -> Image:
    """sensor_msgs/Image mono8 of a (height, width) uint8 array."""
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = "mono8"
    msg.is_bigendian = 0
    msg.step = int(img.shape[1])
    msg.data = np.ascontiguousarray(img, dtype=np.uint8).tobytes()
    return msg
