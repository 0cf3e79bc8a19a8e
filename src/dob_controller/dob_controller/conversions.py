"""Messages <-> controller core types. Pure functions, the only place that knows both."""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry

from dob_controller.core.rotations import euler_from_quat, rotation_from_quat
from dob_controller.core.types import AltAttState, state_from_pose_twist
from dob_controller.interfaces import BODY_FRAME, WORLD_FRAME


class InvalidMessage(ValueError):
    """A message that must not be flown; str() says why."""


def _finite(values, what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InvalidMessage(f"{what} has NaN/inf")
    return arr


def _unit_quaternion(q, what: str, tolerance: float = 1e-3) -> np.ndarray:
    q_xyzw = _finite([q.x, q.y, q.z, q.w], what)
    norm = float(np.linalg.norm(q_xyzw))
    if abs(norm - 1.0) > tolerance:
        raise InvalidMessage(f"{what} is not a unit quaternion (norm {norm:.4f})")
    return q_xyzw / norm


def state_from_odometry(msg: Odometry, world_frame: str = WORLD_FRAME,
                        body_frame: str = BODY_FRAME) -> AltAttState:
    """xi, xi_dot from nav_msgs/Odometry: pose in map (ENU), twist in base_link (FLU)."""
    if msg.header.frame_id != world_frame:
        raise InvalidMessage(f"odometry frame_id '{msg.header.frame_id}' != '{world_frame}'")
    if msg.child_frame_id != body_frame:
        raise InvalidMessage(f"odometry child_frame_id '{msg.child_frame_id}' != '{body_frame}'")
    p = msg.pose.pose.position
    p_W_m = _finite([p.x, p.y, p.z], "odometry position")
    q_WB = _unit_quaternion(msg.pose.pose.orientation, "odometry orientation")
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    v_B_mps = _finite([lin.x, lin.y, lin.z], "odometry linear velocity")
    w_B_radps = _finite([ang.x, ang.y, ang.z], "odometry angular velocity")
    if abs(euler_from_quat(q_WB)[1]) > math.radians(85.0):
        raise InvalidMessage("odometry pitch beyond +-85 deg (Euler singularity)")
    v_W_mps = rotation_from_quat(q_WB) @ v_B_mps
    return state_from_pose_twist(p_W_m, v_W_mps, q_WB, w_B_radps)


def setpoint_from_pose(msg: PoseStamped, max_tilt_rad: float,
                       world_frame: str = WORLD_FRAME) -> np.ndarray:
    """xi_sp = [z, roll, pitch, yaw] from /setpoint/attitude_altitude."""
    if msg.header.frame_id != world_frame:
        raise InvalidMessage(f"setpoint frame_id '{msg.header.frame_id}' != '{world_frame}'")
    z = _finite([msg.pose.position.z], "setpoint altitude")[0]
    q = _unit_quaternion(msg.pose.orientation, "setpoint orientation")
    roll, pitch, yaw = euler_from_quat(q)
    x, y = q[0], q[1]
    tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))
    if tilt > max_tilt_rad:
        raise InvalidMessage(f"setpoint tilt {math.degrees(tilt):.1f} deg beyond the limit "
                             f"{math.degrees(max_tilt_rad):.1f} deg")
    return np.array([z, roll, pitch, yaw])


def wrench_message(stamp, u: np.ndarray, body_frame: str = BODY_FRAME) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = body_frame
    msg.wrench.force.z = float(u[0])
    msg.wrench.torque.x = float(u[1])
    msg.wrench.torque.y = float(u[2])
    msg.wrench.torque.z = float(u[3])
    return msg


def wrench_from_message(msg: WrenchStamped) -> np.ndarray:
    w = msg.wrench
    return np.array([w.force.z, w.torque.x, w.torque.y, w.torque.z], dtype=float)


def disturbance_message(stamp, d_hat: np.ndarray, world_frame: str = WORLD_FRAME) -> AccelStamped:
    """d_hat: linear.z = d1 (m/s^2), angular = d2..d4 (roll, pitch, yaw accelerations, rad/s^2)."""
    msg = AccelStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = world_frame
    msg.accel.linear.z = float(d_hat[0])
    msg.accel.angular.x = float(d_hat[1])
    msg.accel.angular.y = float(d_hat[2])
    msg.accel.angular.z = float(d_hat[3])
    return msg
