"""Attitude conventions of the whole workspace (no ROS).

World frame W is ENU (z up), body frame B is FLU. Euler angles are the
paper's Z-Y-X set: R_WB = Rz(yaw) @ Ry(pitch) @ Rx(roll), which is the
rotation that eq. (2) of the paper expands. Quaternions are in ROS order
[x, y, z, w] and rotate body vectors into the world: v_W = R_WB v_B.
"""

from __future__ import annotations

import math

import numpy as np

# | |q| - 1 | above this and a quaternion is refused, everywhere: an input that far from unit
# length is a bug or a corrupted message, not rounding. The same tolerance ArduCopter applies
# to SET_ATTITUDE_TARGET (ANCHORS.md).
QUATERNION_NORM_TOLERANCE = 1e-3


def unit_quaternion(q_xyzw) -> np.ndarray | None:
    """``q`` normalised, or None if it holds NaN/inf or its norm is off by more than the tolerance."""
    q = np.asarray(q_xyzw, dtype=float)
    if q.shape != (4,) or not np.isfinite(q).all():
        return None
    norm = math.sqrt(float(q.dot(q)))  # np.linalg.norm's own sum, without its dispatch
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        return None
    return q / norm


def _scalars(v):
    """An array's values as Python floats (float64: the same IEEE arithmetic as numpy's float64
    scalars, ~5x faster); a sequence as it is. Every array as float64: a float32 one next to a
    float64 one must not pull the arithmetic down to float32 (numpy >= 2, NEP 50)."""
    return np.asarray(v, dtype=np.float64).tolist() if isinstance(v, np.ndarray) else v


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Quaternion [x, y, z, w] of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return np.array([
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ])


def euler_from_quat(q_xyzw: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] (rad) of a unit quaternion [x, y, z, w], Z-Y-X set."""
    x, y, z, w = _scalars(q_xyzw)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sin_pitch = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sin_pitch)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def rotation_from_quat(q_xyzw: np.ndarray) -> np.ndarray:
    """R_WB (3x3) of a unit quaternion [x, y, z, w]."""
    x, y, z, w = _scalars(q_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quat_from_rotation(R: np.ndarray) -> np.ndarray:
    """Unit quaternion [x, y, z, w] (w >= 0) of a rotation matrix; the inverse of
    :func:`rotation_from_quat`. Shepperd's method: from the largest of the four squares, so no
    division by a small number whatever the rotation."""
    R = np.asarray(R, dtype=float)
    t = float(np.trace(R))
    squares = [1.0 + t, 1.0 + 2 * R[0, 0] - t, 1.0 + 2 * R[1, 1] - t, 1.0 + 2 * R[2, 2] - t]
    k = int(np.argmax(squares))
    s = 2.0 * math.sqrt(squares[k])  # 4 |q_k|
    if k == 0:
        q = [R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1], 0.25 * s * s]
    elif k == 1:
        q = [0.25 * s * s, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0], R[2, 1] - R[1, 2]]
    elif k == 2:
        q = [R[0, 1] + R[1, 0], 0.25 * s * s, R[1, 2] + R[2, 1], R[0, 2] - R[2, 0]]
    else:
        q = [R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], 0.25 * s * s, R[1, 0] - R[0, 1]]
    q = np.array(q) / s
    return -q if q[3] < 0 else q


def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """R_WB = Rz(yaw) Ry(pitch) Rx(roll)."""
    return rotation_from_quat(quat_from_euler(roll_rad, pitch_rad, yaw_rad))


def quat_multiply(a_xyzw: np.ndarray, b_xyzw: np.ndarray) -> np.ndarray:
    """Hamilton product a * b, both [x, y, z, w]."""
    ax, ay, az, aw = _scalars(a_xyzw)
    bx, by, bz, bw = _scalars(b_xyzw)
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def euler_rates_from_body_rates(euler_rad: np.ndarray, w_B_radps: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angle rates [roll_dot, pitch_dot, yaw_dot] from FLU body rates.

    Singular at pitch = +-90 deg; the flight envelope here stays far from it.
    """
    roll, pitch, _ = _scalars(euler_rad)
    p, q, r = _scalars(w_B_radps)
    cr, sr = math.cos(roll), math.sin(roll)
    cp = math.cos(pitch)
    tp = math.tan(pitch)
    return np.array([
        p + sr * tp * q + cr * tp * r,
        cr * q - sr * r,
        (sr * q + cr * r) / cp,
    ])


def body_rates_from_euler_rates(euler_rad: np.ndarray, euler_dot_radps: np.ndarray) -> np.ndarray:
    """Inverse of :func:`euler_rates_from_body_rates`."""
    roll, pitch, _ = _scalars(euler_rad)
    droll, dpitch, dyaw = _scalars(euler_dot_radps)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    return np.array([
        droll - sp * dyaw,
        cr * dpitch + sr * cp * dyaw,
        -sr * dpitch + cr * cp * dyaw,
    ])
