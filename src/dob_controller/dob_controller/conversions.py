"""Messages <-> controller core types. Pure functions, the only place that knows both."""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.envelope import Envelope
from precland_common.core.frames import PLAIN, FrameNames
from precland_common.core.rotations import euler_from_quat, unit_quaternion
from precland_common.ros import cdr
from precland_common.ros.conversions import InvalidMessage, require_frame, vehicle_state_from_odometry

from dob_controller.core.types import AltAttState, state_from_vehicle

PITCH_LIMIT_RAD = math.radians(85.0)  # beyond it the Z-Y-X Euler angles of xi are near-singular

__all__ = ["InvalidMessage", "state_from_odometry", "setpoint_from_pose", "wrench_message",
           "wrench_from_message", "disturbance_message", "WrenchWriter"]


def state_from_odometry(msg: Odometry | bytes, envelope: Envelope | None = None,
                        frames: FrameNames = PLAIN) -> AltAttState:
    """xi, xi_dot from /quad/odom (the shared validated conversion, plus the Euler-singularity check):
    pose in ``frames.world``, child ``frames.body``, else 'odom_frame'."""
    state = state_from_vehicle(vehicle_state_from_odometry(msg, envelope, frames.world, frames.body))
    if abs(state.xi[2]) > PITCH_LIMIT_RAD:  # xi = [z, roll, pitch, yaw]: the Euler angles once per state
        raise InvalidMessage("odom_pitch", "odom: pitch beyond +-85 deg (Euler singularity)")
    return state


def setpoint_from_pose(msg: PoseStamped, max_tilt_rad: float, envelope: Envelope | None = None,
                       frames: FrameNames = PLAIN) -> np.ndarray:
    """xi_sp = [z, roll, pitch, yaw] from /setpoint/attitude_altitude (in ``frames.world``, the shared
    map; altitude inside ``envelope``)."""
    require_frame(msg.header.frame_id, frames.world, "setpoint")
    z = float(msg.pose.position.z)
    o = msg.pose.orientation
    q_raw = np.array([o.x, o.y, o.z, o.w], dtype=float)
    if not (math.isfinite(z) and np.all(np.isfinite(q_raw))):
        raise InvalidMessage("setpoint_nonfinite", "setpoint: NaN/inf altitude or orientation")
    why = envelope.altitude_violation(z) if envelope is not None else None
    if why is not None:
        raise InvalidMessage("setpoint_implausible", f"setpoint: {why}")
    q = unit_quaternion(q_raw)
    if q is None:
        raise InvalidMessage("setpoint_quaternion",
                             f"setpoint: quaternion norm {float(np.linalg.norm(q_raw)):.4f}, not unit")
    roll, pitch, yaw = euler_from_quat(q)
    x, y = q[0], q[1]
    tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y))))
    if tilt > max_tilt_rad:
        raise InvalidMessage("setpoint_tilt", f"setpoint tilt {math.degrees(tilt):.1f} deg beyond the limit "
                             f"{math.degrees(max_tilt_rad):.1f} deg")
    return np.array([z, roll, pitch, yaw])


def wrench_message(stamp, u: np.ndarray, frames: FrameNames = PLAIN) -> WrenchStamped:
    """/quad/wrench_cmd in ``frames.body``: force.z = u1 (N), torque = u2..u4 (N m)."""
    msg = WrenchStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frames.body
    msg.wrench.force.z = float(u[0])
    msg.wrench.torque.x = float(u[1])
    msg.wrench.torque.y = float(u[2])
    msg.wrench.torque.z = float(u[3])
    return msg


class WrenchWriter:
    """``writer(t_ns, u)`` -> the bytes of ``wrench_message(stamp t_ns, u, frames)`` (ros/cdr.py):
    the same message, published 400 times a second without building one."""

    def __init__(self, frames: FrameNames = PLAIN):
        self._writer = cdr.Writer(cdr.WRENCH_STAMPED, frames.body)

    def __call__(self, t_ns: int, u: np.ndarray) -> bytes:
        return self._writer.write(t_ns, (cdr.WRENCH_FORCE.start + 2, (float(u[0]),)),
                                  (cdr.WRENCH_TORQUE.start, (float(u[1]), float(u[2]), float(u[3]))))


def wrench_from_message(msg: WrenchStamped) -> np.ndarray:
    w = msg.wrench
    return np.array([w.force.z, w.torque.x, w.torque.y, w.torque.z], dtype=float)


def disturbance_message(stamp, d_hat: np.ndarray, frames: FrameNames = PLAIN) -> AccelStamped:
    """/dob/disturbance_estimate: the observer's d_hat of eq. (17), one value per controller channel.

    ``header.frame_id`` is ``frames.dob_channels`` ('<prefix>dob_channels'), a label and deliberately
    not a tf frame: the angular part is per attitude channel (Euler-angle accelerations), not a
    vector in any frame. linear.z = d1, the altitude channel (m/s^2, along map z); angular.x, .y, .z
    = d2, d3, d4, the roll, pitch and yaw channels (rad/s^2); linear.x and linear.y are 0.
    """
    msg = AccelStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frames.dob_channels
    msg.accel.linear.z = float(d_hat[0])
    msg.accel.angular.x = float(d_hat[1])
    msg.accel.angular.y = float(d_hat[2])
    msg.accel.angular.z = float(d_hat[3])
    return msg
