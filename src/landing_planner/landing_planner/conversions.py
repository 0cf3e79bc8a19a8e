"""Messages <-> planner core types (pure functions, the only module that knows both worlds).

Every ``*_from_msg`` raises :class:`InputRejected` (with a short reason the node
counts by) for a message the planner must not use: wrong frame_id, NaN/inf,
a non-unit quaternion, a range outside the sensor's own limits, and, with the
node's :class:`Envelope`, a value that is finite but physically impossible
(finite is not enough: an odometry x of 1e30 m commanded a full tilt). /quad/odom
goes through the shared conversion (precland_common.ros.conversions), so its
reasons are the same in every node. :func:`setpoint_violation` is the last
check before a setpoint is published.
"""

from __future__ import annotations

import json
import math

import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry
from precland_common.core.envelope import Envelope
from precland_common.core.frames import PLAIN, FrameNames
from precland_common.core.rotations import quat_from_euler
from precland_common.ros.conversions import (
    InvalidMessage,
    checked_stamp_s,
    require_frame,
    vec3,
    vehicle_state_from_odometry,
)
from precland_common.ros.interfaces import UNKNOWN_VARIANCE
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


def _as_input(convert, *args):
    """``convert(*args)`` with precland_common's InvalidMessage as the planner's InputRejected
    (the same reason and text: the node counts both kinds alike)."""
    try:
        return convert(*args)
    except InvalidMessage as exc:
        raise InputRejected(exc.reason, str(exc)) from None


def _frame(frame_id: str, expected: str, what: str) -> None:
    _as_input(require_frame, frame_id, expected, what)


def stamp_s(msg, what: str) -> float:
    """The header stamp in s; '<what>_malformed' for a nanosec not below 1e9 (as the odometry's)."""
    return _as_input(checked_stamp_s, msg.header.stamp, what)


def vehicle_from_odom(msg: Odometry | bytes, envelope: Envelope | None = None,
                      frames: FrameNames = PLAIN) -> VehicleState:
    """/quad/odom: pose in map (ENU), twist in ``frames.body`` (FLU) -> velocity rotated to map axes;
    'odom_frame' in other frames, 'odom_implausible' outside ``envelope``."""
    return _as_input(vehicle_state_from_odometry, msg, envelope, frames.world, frames.body)


def range_from_msg(msg: Range) -> RangeSample:
    """/quad/range: reject NaN/inf and readings outside the sensor's declared [min_range, max_range].

    REP 117: +inf is 'range_no_return' (nothing within max_range), -inf 'range_too_close' (closer
    than min_range): valid readings without a distance, which the node counts but does not warn.
    """
    r = float(msg.range)
    if math.isinf(r):
        raise InputRejected("range_no_return" if r > 0.0 else "range_too_close",
                            f"range: {r} (REP 117: {'no return' if r > 0.0 else 'too close'})")
    if not math.isfinite(r):
        raise InputRejected("range_nan", f"range: {r}")
    if msg.max_range > msg.min_range and not msg.min_range <= r <= msg.max_range:
        raise InputRejected("range_out_of_limits",
                            f"range: {r:.3f} m outside the sensor's [{msg.min_range}, {msg.max_range}] m")
    return RangeSample(stamp_s(msg, "range"), r)


def gps_from_msg(msg: PointStamped, envelope: Envelope | None = None, frames: FrameNames = PLAIN) -> GpsFix:
    """/rover/gps in ``frames.world`` (the shared map, never prefixed)."""
    _frame(msg.header.frame_id, frames.world, "gps")
    p = vec3(msg.point)
    if not all_finite(p):
        raise InputRejected("gps_nan", "gps: NaN/inf position")
    if envelope is not None and float(np.max(np.abs(p))) > envelope.max_abs_position_m:
        raise InputRejected("gps_implausible",
                            f"gps: position {p.tolist()} beyond +-{envelope.max_abs_position_m:g} m")
    return GpsFix(stamp_s(msg, "gps"), p)


def target_from_odom(msg: Odometry, envelope: Envelope | None = None,
                     frames: FrameNames = PLAIN) -> TargetEstimate:
    """/landing_target/odom: p_target - p_vehicle, v_target - v_vehicle (ENU axes), stamped at exposure,
    in ``frames.target_relative`` ('<prefix>quad_enu'; 'target_frame' otherwise).

    'target_implausible' outside ``envelope``: farther than max_target_distance_m, a relative speed
    beyond twice max_speed_mps, or a turn rate beyond max_body_rate_radps (a = w x v_T overflowed).
    """
    _frame(msg.header.frame_id, frames.target_relative, "target")
    p_rel = vec3(msg.pose.pose.position)
    v_rel = vec3(msg.twist.twist.linear)
    if not all_finite(p_rel, v_rel):
        raise InputRejected("target_nan", "target: NaN/inf in relative position or velocity")
    # twist.angular.z: the target's turn rate, given when its variance (covariance[35]) is finite
    # and below the "not estimated" marker.
    turn_rate, turn_var = float(msg.twist.twist.angular.z), float(msg.twist.covariance[35])
    known = math.isfinite(turn_rate) and math.isfinite(turn_var) and 0.0 <= turn_var < UNKNOWN_VARIANCE
    if envelope is not None:
        why = envelope.target_violation(p_rel, v_rel)
        if why is None and known and abs(turn_rate) > envelope.max_body_rate_radps:
            why = f"turn rate {turn_rate:.3g} rad/s beyond {envelope.max_body_rate_radps:g} rad/s"
        if why is not None:
            raise InputRejected("target_implausible", f"target: {why}")
    return TargetEstimate(stamp_s(msg, "target"), p_rel, v_rel, turn_rate if known else None)


def setpoint_to_pose(sp: Setpoint, stamp, frames: FrameNames = PLAIN) -> PoseStamped:
    """/setpoint/attitude_altitude in ``frames.world`` (map): z = altitude setpoint, x/y = aim point
    (plots only)."""
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frames.world
    msg.pose.position.x = float(sp.aim_W_m[0])
    msg.pose.position.y = float(sp.aim_W_m[1])
    msg.pose.position.z = float(sp.z_sp_m)
    q = quat_from_euler(sp.roll_rad, sp.pitch_rad, sp.yaw_rad)
    msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z, msg.pose.orientation.w = (
        float(v) for v in q)
    return msg


def setpoint_violation(msg: PoseStamped, envelope: Envelope, tilt_max_deg: float) -> str | None:
    """Why a setpoint message must not go out (the last check before publishing), or None:
    a non-finite number, a non-unit quaternion, a tilt beyond ``tilt_max_deg`` or an altitude
    outside the envelope."""
    p, o = msg.pose.position, msg.pose.orientation
    q = np.array([o.x, o.y, o.z, o.w])
    if not all_finite(q, [p.x, p.y, p.z]):
        return "non-finite setpoint"
    if abs(float(np.linalg.norm(q)) - 1.0) > 1e-9:
        return f"quaternion norm {float(np.linalg.norm(q)):.9f}"
    # cos(tilt) = R_33 = 1 - 2 (x^2 + y^2): the angle between body z and map z.
    tilt_deg = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q[0] ** 2 + q[1] ** 2)))))
    if tilt_deg > tilt_max_deg + 1e-6:
        return f"tilt {tilt_deg:.3f} deg beyond {tilt_max_deg:g} deg"
    return envelope.altitude_violation(float(p.z))


def state_json(phase: Phase | None, attempt: int, reason: str, t_s: float, mode: str | None,
               lifecycle: str = "active", error: str = "", rejected: dict | None = None,
               reacquired: int = 0) -> str:
    """/landing_planner/state payload: one compact JSON object.

    ``phase`` is None while unconfigured (no planner): "phase" is then "UNCONFIGURED" and
    "error" holds why the last configure failed, if it did. ``rejected``: the node's
    rejection counts by reason (inputs, refused calls, guarded faults), when given.
    "attempt" counts the searches since the target was last found, "reacquired" the finds
    that reset that count in this landing.
    """
    out = {"phase": phase.value if phase is not None else "UNCONFIGURED", "attempt": attempt,
           "reacquired": reacquired, "reason": reason, "t": round(t_s, 3), "mode": mode,
           "lifecycle": lifecycle}
    if error:
        out["error"] = error
    if rejected is not None:
        out["rejected"] = {k: int(v) for k, v in sorted(rejected.items())}
    return json.dumps(out, separators=(",", ":"))
