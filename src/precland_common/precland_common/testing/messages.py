"""Good messages the node tests build over and over: a hovering vehicle's odometry and IMU, a lidar range.

Every float goes through ``float()`` (an int in a float64 field serializes garbage).
"""

from __future__ import annotations

from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, Range

from precland_common.core.vehicle import GRAVITY_MPS2
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import stamp_from_ns


def hover_odometry(t_ns: int, altitude_m: float, v_x_mps: float = 0.0) -> Odometry:
    """The vehicle level at (0, 0, altitude_m) in the world frame, moving v_x_mps along x."""
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id, msg.child_frame_id = itf.WORLD_FRAME, itf.BODY_FRAME
    msg.pose.pose.position.z = float(altitude_m)
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = float(v_x_mps)
    return msg


def hover_imu(t_ns: int, frame_id: str = itf.BODY_FRAME) -> Imu:
    """A level, unaccelerated vehicle's IMU: specific force +g up, no rotation."""
    msg = Imu()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = frame_id
    msg.orientation.w = 1.0
    msg.linear_acceleration.z = float(GRAVITY_MPS2)
    return msg


def lidar_range(t_ns: int, range_m: float, frame_id: str = itf.LIDAR_FRAME) -> Range:
    """A downward lidar reading of range_m, limits 0.05-40 m."""
    msg = Range()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = frame_id
    msg.min_range, msg.max_range, msg.range = 0.05, 40.0, float(range_m)
    return msg
