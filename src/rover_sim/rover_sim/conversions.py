"""Core types <-> ROS messages for the simulator. Pure functions, the only place that knows both."""

from __future__ import annotations

import json
import math

import numpy as np
from geometry_msgs.msg import PointStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.frames import PLAIN, FrameNames
from precland_common.core.rotations import quat_from_euler, rotation_from_quat
from precland_common.core.vehicle import VehicleParams
from precland_common.ros import cdr
from precland_common.ros.conversions import (
    InvalidMessage,
    camera_info_from_model,
    decoded,
    image_from_array,
    stamp_from_ns,
)
from precland_common.ros.interfaces import LIDAR_FRAME, ROVER_TRUTH_FRAME, WORLD_FRAME
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Imu, Range
from std_msgs.msg import String

from rover_sim.core.camera import CameraParams
from rover_sim.core.quadrotor import QuadState
from rover_sim.core.rover import PlatformPose, RoverState
from rover_sim.core.sensors import (
    CompanionEstimateParams,
    ImuSample,
    LidarParams,
    StateEstimate,
    StateEstimateParams,
)

__all__ = ["LIDAR_FRAME", "ROVER_TRUTH_FRAME", "InvalidMessage"]
UNKNOWN = -1.0  # covariance[0] = -1: not provided (sensor_msgs convention)




def clock_msg(t_ns: int) -> Clock:
    return Clock(clock=stamp_from_ns(t_ns))


def clock_bytes(t_ns: int) -> bytes:
    """clock_msg(t_ns) serialized (ros/cdr.py)."""
    return cdr.time_bytes(t_ns)


def _pose_twist(msg: Odometry, p, q, v_child, w_child) -> Odometry:
    pos, ori = msg.pose.pose.position, msg.pose.pose.orientation
    pos.x, pos.y, pos.z = (float(c) for c in p)
    ori.x, ori.y, ori.z, ori.w = (float(c) for c in q)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = (float(c) for c in v_child)
    ang.x, ang.y, ang.z = (float(c) for c in w_child)
    return msg


def _diag6(values) -> list[float]:
    return [float(v) for v in np.diag(values).ravel()]


def odometry_covariances(params: StateEstimateParams, companion: CompanionEstimateParams | None = None
                         ) -> tuple[list[float], list[float]]:
    """(pose, twist) 6x6 row-major diagonal covariances of the state-estimate error model
    (``companion``: plus what /quad/odom_companion adds; its position error's stationary variance)."""
    h2 = params.horizontal_drift_std_m ** 2 + params.horizontal_noise_std_m ** 2
    v2 = params.vertical_drift_std_m ** 2 + params.vertical_noise_std_m ** 2
    a2 = math.radians(params.attitude_noise_std_deg) ** 2
    r2 = params.rate_noise_std_radps ** 2 + params.rate_bias_std_radps ** 2
    pose = np.array([h2, h2, v2, a2, a2, a2])
    vel2 = np.full(3, params.velocity_noise_std_mps ** 2)
    if companion is not None:
        vel_std, _ = companion.axes()
        pose[:3] += companion.position_error_std_m() ** 2
        pose[3:] += math.radians(companion.attitude_error_std_deg) ** 2
        vel2 += vel_std ** 2  # world axes taken as body axes: near level flight
    return _diag6(pose), _diag6([*vel2, r2, r2, r2])


def odometry_msg(t_ns: int, est: StateEstimate, params: StateEstimateParams,
                 msg: Odometry | None = None, companion: CompanionEstimateParams | None = None,
                 frames: FrameNames = PLAIN) -> Odometry:
    """/quad/odom: pose in map (ENU), twist in base_link (FLU), with the model's error variances
    (/quad/odom_companion: pass ``companion``, its parameters).

    Pass ``msg`` (a message this function filled before) to refill it in place:
    building a fresh Odometry costs more than the whole physics step.
    """
    if msg is None:
        msg = Odometry()
        msg.header.frame_id = frames.world
        msg.child_frame_id = frames.body
        msg.pose.covariance, msg.twist.covariance = odometry_covariances(params, companion)
    msg.header.stamp = stamp_from_ns(t_ns)
    return _pose_twist(msg, est.p_W_m, est.q_WB_xyzw, est.v_B_mps, est.w_B_radps)


class OdometryWriter:
    """``writer(t_ns, est)`` -> the bytes of ``odometry_msg(t_ns, est, params, None, companion,
    frames)`` (ros/cdr.py): the same message, 400 times a second without building one."""

    def __init__(self, params: StateEstimateParams, companion: CompanionEstimateParams | None = None,
                 frames: FrameNames = PLAIN):
        values = np.zeros(cdr.ODOMETRY.doubles)
        values[cdr.ODOM_POSE_COVARIANCE], values[cdr.ODOM_TWIST_COVARIANCE] = odometry_covariances(
            params, companion)
        self._writer = cdr.Writer(cdr.ODOMETRY, frames.world, (frames.body,), values)

    def __call__(self, t_ns: int, est: StateEstimate) -> bytes:
        return self._writer.write(t_ns, (cdr.ODOM_POSITION.start, est.p_W_m),
                                  (cdr.ODOM_ORIENTATION.start, est.q_WB_xyzw),
                                  (cdr.ODOM_LINEAR.start, est.v_B_mps),
                                  (cdr.ODOM_ANGULAR.start, est.w_B_radps))


def truth_odometry_msg(t_ns: int, s: QuadState, frames: FrameNames = PLAIN) -> Odometry:
    """/sim/quad/ground_truth: same conventions as /quad/odom, no errors."""
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = frames.world
    msg.child_frame_id = frames.body
    v_B = rotation_from_quat(s.q_WB_xyzw).T @ s.v_W_mps
    return _pose_twist(msg, s.p_W_m, s.q_WB_xyzw, v_B, s.w_B_radps)


def rover_truth_msg(t_ns: int, r: RoverState, platform: PlatformPose, frames: FrameNames = PLAIN) -> Odometry:
    """/sim/rover/ground_truth: the platform top's centre (beacon) in map, oriented as the top
    (heading, and its roll and pitch when it moves); twist in the rover's heading frame."""
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = frames.world
    msg.child_frame_id = frames.rover_truth
    c = platform.center_W_m
    q = quat_from_euler(platform.roll_rad, platform.pitch_rad, r.heading_rad)
    # The platform centre moves at v forward plus yaw_rate x offset (sideways in the rover frame),
    # and up and down with the platform's vibration; angular: the roll and pitch rates, the yaw rate.
    offset = math.hypot(c[0] - r.x_m, c[1] - r.y_m)
    return _pose_twist(msg, c, q, (r.speed_mps, r.yaw_rate_radps * offset, float(platform.v_W_mps[2])),
                       (platform.roll_rate_radps, platform.pitch_rate_radps, r.yaw_rate_radps))


def _diag3(std: float) -> list[float]:
    v = float(std) ** 2
    return [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v]


def imu_msg(t_ns: int, imu: ImuSample, est_params: StateEstimateParams, accel_std: float,
            gyro_std: float, msg: Imu | None = None, frames: FrameNames = PLAIN) -> Imu:
    """/quad/imu (body FLU); ``msg`` to refill a message in place, as for :func:`odometry_msg`."""
    if msg is None:
        msg = Imu()
        msg.header.frame_id = frames.body
        msg.orientation_covariance = _diag3(math.radians(est_params.attitude_noise_std_deg))
        msg.angular_velocity_covariance = _diag3(gyro_std)
        msg.linear_acceleration_covariance = _diag3(accel_std)
    msg.header.stamp = stamp_from_ns(t_ns)
    o = msg.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in imu.q_WB_xyzw)
    w = msg.angular_velocity
    w.x, w.y, w.z = (float(c) for c in imu.gyro_B_radps)
    a = msg.linear_acceleration
    a.x, a.y, a.z = (float(c) for c in imu.accel_B_mps2)
    return msg


class ImuWriter:
    """``writer(t_ns, imu)`` -> the bytes of ``imu_msg(t_ns, imu, est_params, accel_std, gyro_std,
    None, frames)`` (ros/cdr.py)."""

    def __init__(self, est_params: StateEstimateParams, accel_std: float, gyro_std: float,
                 frames: FrameNames = PLAIN):
        values = np.zeros(cdr.IMU.doubles)
        values[cdr.IMU_ORIENTATION_COVARIANCE] = _diag3(math.radians(est_params.attitude_noise_std_deg))
        values[cdr.IMU_ANGULAR_VELOCITY_COVARIANCE] = _diag3(gyro_std)
        values[cdr.IMU_LINEAR_ACCELERATION_COVARIANCE] = _diag3(accel_std)
        self._writer = cdr.Writer(cdr.IMU, frames.body, (), values)

    def __call__(self, t_ns: int, imu: ImuSample) -> bytes:
        return self._writer.write(t_ns, (cdr.IMU_ORIENTATION.start, imu.q_WB_xyzw),
                                  (cdr.IMU_ANGULAR_VELOCITY.start, imu.gyro_B_radps),
                                  (cdr.IMU_LINEAR_ACCELERATION.start, imu.accel_B_mps2))


def range_msg(t_ns: int, range_m: float, params: LidarParams, frames: FrameNames = PLAIN) -> Range:
    msg = Range()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = frames.lidar
    msg.radiation_type = Range.INFRARED
    msg.field_of_view = float(params.field_of_view_rad)
    msg.min_range = float(params.min_range_m)
    msg.max_range = float(params.max_range_m)
    msg.range = float(range_m)
    msg.variance = float(params.noise_std_m) ** 2  # the model's white noise (outliers aside)
    return msg


def image_msg(t_ns: int, image: np.ndarray, frames: FrameNames = PLAIN) -> Image:
    return image_from_array(image, stamp_from_ns(t_ns), frames.camera_optical)


def camera_info_msg(t_ns: int, p: CameraParams, frames: FrameNames = PLAIN) -> CameraInfo:
    """The shared pinhole model of the camera parameters, as the tracker will read it."""
    return camera_info_from_model(p.pinhole(), stamp_from_ns(t_ns), frames.camera_optical)


def point_msg(t_ns: int, p_W_m: np.ndarray) -> PointStamped:
    msg = PointStamped()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = WORLD_FRAME
    msg.point.x, msg.point.y, msg.point.z = (float(c) for c in p_W_m)
    return msg


def wrench_from_msg(msg: WrenchStamped | bytes, vehicle: VehicleParams | None = None,
                    frames: FrameNames = PLAIN) -> np.ndarray:
    """u = [u1 N, u2, u3, u4 N m] of /quad/wrench_cmd (the message or its serialized bytes);
    raises InvalidMessage on a bad one.

    Reasons: wrench_malformed (bytes that are no WrenchStamped), wrench_frame, wrench_nonfinite,
    wrench_force_xy, wrench_implausible (beyond twice what ``vehicle``'s motors can make: a broken
    controller, not a command to fly).
    """
    if isinstance(msg, bytes):
        d = decoded(cdr.WRENCH_STAMPED, msg, "wrench")
        frame_id = d.frame_id
        (fx, fy, fz), (tx, ty, tz) = d.values[cdr.WRENCH_FORCE], d.values[cdr.WRENCH_TORQUE]
    else:
        w = msg.wrench
        frame_id, fx, fy, fz = msg.header.frame_id, w.force.x, w.force.y, w.force.z
        tx, ty, tz = w.torque.x, w.torque.y, w.torque.z
    if frame_id not in (frames.body, ""):
        raise InvalidMessage("wrench_frame",
                             f"wrench frame_id '{frame_id}' is not '{frames.body}'")
    u = np.array([fz, tx, ty, tz], dtype=float)
    if not np.all(np.isfinite(u)) or not all(math.isfinite(c) for c in (fx, fy)):
        raise InvalidMessage("wrench_nonfinite", "wrench holds NaN/inf")
    if abs(fx) > 1e-9 or abs(fy) > 1e-9:
        raise InvalidMessage("wrench_force_xy",
                             "wrench has force.x/y: a quadrotor only makes force along body z")
    if vehicle is not None:
        f_max = vehicle.motor_force_max_n
        limits = np.array([4.0 * f_max, vehicle.arm_length_m * f_max, vehicle.arm_length_m * f_max,
                           2.0 * vehicle.force_to_torque_m * f_max])
        if u[0] < -1e-9 or np.any(np.abs(u) > 2.0 * limits):
            raise InvalidMessage("wrench_implausible", f"wrench {u.tolist()} beyond twice the motors' limits "
                                                       f"{limits.tolist()}")
    return u


def events_msg(summary: dict) -> String:
    return String(data=json.dumps(summary, sort_keys=True))
