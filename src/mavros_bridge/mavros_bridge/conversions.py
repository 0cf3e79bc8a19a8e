"""ROS messages <-> bridge core types: pure functions, the only module that knows both.

The one conversion path per input message type: each refuses (BadInput with a
counter key as ``reason``) a wrong frame, NaN/inf, a non-unit quaternion, and
values outside the physical envelope ('implausible': altitude setpoints
outside [min_altitude_m, max_altitude_m], thrust above the motors' maximum, a
target farther than max_target_distance_m or faster than twice max_speed_mps).
Stamps: 'stale' beyond the age limit, 'future' more than FUTURE_TOLERANCE_S
ahead of the node's clock (such a message would look fresh for ever).
"""

from __future__ import annotations

import json
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.envelope import Envelope
from precland_common.core.frames import PLAIN, FrameNames
from precland_common.core.rotations import unit_quaternion
from precland_common.core.stamps import FUTURE_TOLERANCE_S, age_violation
from precland_common.ros.conversions import stamp_to_s
from precland_common.ros.interfaces import LIDAR_FRAME
from rcl_interfaces.msg import Log
from sensor_msgs.msg import Imu, Range

from mavros_bridge.core.fcu import FcuState
from mavros_bridge.core.statustext import FcuText
from mavros_bridge.core.telemetry import ImuSample, OdomSample, RangeSample

RANGE_FRAME = LIDAR_FRAME  # without a frame_prefix (FrameNames.lidar)
DEFAULT_ENVELOPE = Envelope()


class BadInput(ValueError):
    """An input message the bridge refuses; ``reason`` is a short counter key."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def _set_xyz(target, v) -> None:
    target.x, target.y, target.z = (float(c) for c in v)


def _set_quat(target, q_xyzw) -> None:
    target.x, target.y, target.z, target.w = (float(c) for c in q_xyzw)


def odom_msg(sample: OdomSample, stamp: Time, frames: FrameNames = PLAIN) -> Odometry:
    """/quad/odom: pose in ``frames.world`` (map), twist in ``frames.body`` ('<prefix>base_link')."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frames.world
    msg.child_frame_id = frames.body
    _set_xyz(msg.pose.pose.position, sample.p_W_m)
    _set_quat(msg.pose.pose.orientation, sample.q_WB_xyzw)
    _set_xyz(msg.twist.twist.linear, sample.v_B_mps)
    _set_xyz(msg.twist.twist.angular, sample.w_B_radps)
    return msg


def imu_msg(sample: ImuSample, stamp: Time, frames: FrameNames = PLAIN) -> Imu:
    msg = Imu()
    msg.header.stamp = stamp
    msg.header.frame_id = frames.body
    if sample.q_WB_xyzw is None:
        msg.orientation_covariance[0] = -1.0  # REP-145: orientation unknown
    else:
        _set_quat(msg.orientation, sample.q_WB_xyzw)
    _set_xyz(msg.angular_velocity, sample.w_B_radps)
    _set_xyz(msg.linear_acceleration, sample.f_B_mps2)
    return msg


def range_msg(sample: RangeSample, stamp: Time, frames: FrameNames = PLAIN,
              noise_std_m: float = 0.0) -> Range:
    """/quad/range in ``frames.lidar``; variance = ``noise_std_m`` squared (0: unknown)."""
    msg = Range()
    msg.header.stamp = stamp
    msg.header.frame_id = frames.lidar
    msg.radiation_type = Range.INFRARED
    msg.field_of_view = float(sample.field_of_view_rad)
    msg.min_range = float(sample.min_range_m)
    msg.max_range = float(sample.max_range_m)
    msg.range = float(sample.range_m)
    msg.variance = float(noise_std_m) ** 2
    return msg


def require_recent(stamp: Time, now_s: float, max_age_s: float) -> float:
    """Stamp in seconds; BadInput('stale') if older than max_age_s, BadInput('future') if more
    than FUTURE_TOLERANCE_S ahead of now (whatever max_age_s is)."""
    t_s = stamp_to_s(stamp)
    why = age_violation(t_s, now_s, max_age_s, FUTURE_TOLERANCE_S)
    if why is not None:
        limit = max_age_s if why == "stale" else FUTURE_TOLERANCE_S
        raise BadInput(why, f"stamp {now_s - t_s:+.3f} s old (limit {limit:g} s)")
    return t_s


def _finite(values, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise BadInput("not_finite", f"{what} = {arr}")
    return arr


def _frame(header, expected: str) -> None:
    if header.frame_id != expected:
        raise BadInput("wrong_frame", f"frame_id '{header.frame_id}', expected '{expected}'")


def _unit_quat(q, what: str) -> np.ndarray:
    q_raw = _finite([q.x, q.y, q.z, q.w], what)
    q_xyzw = unit_quaternion(q_raw)
    if q_xyzw is None:
        raise BadInput("not_unit_quaternion", f"{what} norm {float(np.linalg.norm(q_raw)):.4f}")
    return q_xyzw


def setpoint_from_pose(msg: PoseStamped, envelope: Envelope = DEFAULT_ENVELOPE,
                       frames: FrameNames = PLAIN) -> tuple[np.ndarray, float]:
    """(q_WB_xyzw, altitude setpoint m) of /setpoint/attitude_altitude (in map, never prefixed)."""
    _frame(msg.header, frames.world)
    q = _unit_quat(msg.pose.orientation, "orientation")
    z = float(_finite([msg.pose.position.z], "position.z")[0])
    why = envelope.altitude_violation(z)
    if why is not None:
        raise BadInput("implausible", why)
    return q, z


def thrust_from_wrench(msg: WrenchStamped, max_thrust_n: float = math.inf,
                       frames: FrameNames = PLAIN) -> float:
    """u1 (N) of /quad/wrench_cmd (force.z in ``frames.body``), within [0, max_thrust_n]."""
    _frame(msg.header, frames.body)
    u1 = float(_finite([msg.wrench.force.z], "force.z")[0])
    if u1 < 0.0:
        raise BadInput("negative_thrust", f"force.z = {u1}")
    if u1 > max_thrust_n:
        raise BadInput("implausible", f"force.z = {u1:.6g} N beyond the motors' {max_thrust_n:g} N")
    return u1


def target_from_odom(msg: Odometry, envelope: Envelope = DEFAULT_ENVELOPE,
                     frames: FrameNames = PLAIN) -> np.ndarray:
    """r_W = p_target - p_vehicle (ENU axes, m) of /landing_target/odom (in ``frames.target_relative``),
    inside the envelope.

    The relative velocity (twist.linear) is not sent, but a tracker reporting a non-finite or
    impossible one is broken: its position is not trusted either.
    """
    _frame(msg.header, frames.target_relative)
    p, v = msg.pose.pose.position, msg.twist.twist.linear
    r = _finite([p.x, p.y, p.z], "pose.position")
    v_rel = _finite([v.x, v.y, v.z], "twist.linear")
    why = envelope.target_violation(r, v_rel)
    if why is not None:
        raise BadInput("implausible", why)
    if float(np.linalg.norm(r)) < 1e-6:
        raise BadInput("zero_distance", "target at the vehicle origin")
    return r


def status_json(state: FcuState, counters: dict, extra: dict) -> str:
    out = {
        "connected": state.connected,
        "system_id": state.system_id,
        "autopilot": state.autopilot,
        "armed": state.armed,
        "mode": state.mode,
        "system_status": state.system_status,
        "heartbeats": state.heartbeats,
        "link_losses": state.link_losses,
        "counters": {k: int(v) for k, v in sorted(counters.items())},
    }
    out.update(extra)
    return json.dumps(out, sort_keys=True, allow_nan=False, default=_json_default)


def _json_default(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    raise TypeError(type(value).__name__)


def log_msg(text: FcuText, stamp: Time, name: str) -> Log:
    """An FCU STATUSTEXT as rcl_interfaces/Log (level from its MAV_SEVERITY, ``name`` says whose)."""
    msg = Log()
    msg.stamp = stamp
    msg.level = text.log_level
    msg.name = name
    msg.msg = text.text
    msg.file, msg.function, msg.line = f"MAV_SEVERITY_{text.severity_name}", "STATUSTEXT", 0
    return msg

