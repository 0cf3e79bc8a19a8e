"""Messages <-> planner core types (pure functions, the only module that knows both worlds).

Every ``*_from_msg`` raises :class:`InputRejected` (with a short reason the node
counts by) for a message the planner must not use: wrong frame_id, NaN/inf,
a non-unit quaternion, a range outside the sensor's own limits.
"""

from __future__ import annotations

import json
import math

import numpy as np
from dob_controller.core.rotations import euler_from_quat, quat_from_euler, rotation_from_quat
from dob_controller.interfaces import TARGET_RELATIVE_FRAME, UNKNOWN_VARIANCE, WORLD_FRAME
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Range

from landing_planner.core.phases import Phase
from landing_planner.core.types import (
    GpsFix,
    InputRejected,
    RangeSample,
    Setpoint,
    TargetEstimate,
    VehicleState,
    all_finite,
)


def stamp_to_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _require_frame(frame_id: str, expected: str, topic_kind: str) -> None:
    if frame_id != expected:
        raise InputRejected(f"{topic_kind}_frame",
                            f"{topic_kind}: frame_id '{frame_id}', expected '{expected}'")


def _vec3(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def vehicle_from_odom(msg: Odometry) -> VehicleState:
    """/quad/odom: pose in map (ENU), twist in base_link (FLU) -> velocity rotated to map axes."""
    _require_frame(msg.header.frame_id, WORLD_FRAME, "odom")
    o = msg.pose.pose.orientation
    q = np.array([o.x, o.y, o.z, o.w], dtype=float)
    p = _vec3(msg.pose.pose.position)
    v_B = _vec3(msg.twist.twist.linear)
    if not all_finite(q, p, v_B):
        raise InputRejected("odom_nan", "odom: NaN/inf in pose or twist")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise InputRejected("odom_quaternion", f"odom: quaternion norm {norm:.4f}, not unit")
    q = q / norm
    v_W = rotation_from_quat(q) @ v_B
    yaw = float(euler_from_quat(q)[2])
    return VehicleState(stamp_to_s(msg.header.stamp), p, v_W, q, yaw)


def range_from_msg(msg: Range) -> RangeSample:
    """/quad/range: reject NaN/inf and readings outside the sensor's declared [min_range, max_range]."""
    r = float(msg.range)
    if not math.isfinite(r):
        raise InputRejected("range_nan", f"range: {r} (no return)")
    if msg.max_range > msg.min_range and not msg.min_range <= r <= msg.max_range:
        raise InputRejected("range_out_of_limits",
                            f"range: {r:.3f} m outside the sensor's [{msg.min_range}, {msg.max_range}] m")
    return RangeSample(stamp_to_s(msg.header.stamp), r)


def gps_from_msg(msg: PointStamped) -> GpsFix:
    _require_frame(msg.header.frame_id, WORLD_FRAME, "gps")
    p = _vec3(msg.point)
    if not all_finite(p):
        raise InputRejected("gps_nan", "gps: NaN/inf position")
    return GpsFix(stamp_to_s(msg.header.stamp), p)


def target_from_odom(msg: Odometry) -> TargetEstimate:
    """/landing_target/odom: p_target - p_vehicle, v_target - v_vehicle (ENU axes), stamped at exposure."""
    _require_frame(msg.header.frame_id, TARGET_RELATIVE_FRAME, "target")
    p_rel = _vec3(msg.pose.pose.position)
    v_rel = _vec3(msg.twist.twist.linear)
    if not all_finite(p_rel, v_rel):
        raise InputRejected("target_nan", "target: NaN/inf in relative position or velocity")
    # twist.angular.z: the target's turn rate, given when its variance (covariance[35]) is finite
    # and below the "not estimated" marker.
    turn_rate, turn_var = float(msg.twist.twist.angular.z), float(msg.twist.covariance[35])
    known = math.isfinite(turn_rate) and math.isfinite(turn_var) and 0.0 <= turn_var < UNKNOWN_VARIANCE
    return TargetEstimate(stamp_to_s(msg.header.stamp), p_rel, v_rel, turn_rate if known else None)


def setpoint_to_pose(sp: Setpoint, stamp) -> PoseStamped:
    """/setpoint/attitude_altitude: z = altitude setpoint (map), x/y = aim point (plots only)."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = WORLD_FRAME
    msg.pose.position.x = float(sp.aim_W_m[0])
    msg.pose.position.y = float(sp.aim_W_m[1])
    msg.pose.position.z = float(sp.z_sp_m)
    q = quat_from_euler(sp.roll_rad, sp.pitch_rad, sp.yaw_rad)
    msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = (
        float(v) for v in q)
    return msg


def state_json(phase: Phase, attempt: int, reason: str, t_s: float, mode: str) -> str:
    """/landing_planner/state payload: one compact JSON object."""
    return json.dumps({"phase": phase.value, "attempt": attempt, "reason": reason, "t": round(t_s, 3),
                       "mode": mode}, separators=(",", ":"))
