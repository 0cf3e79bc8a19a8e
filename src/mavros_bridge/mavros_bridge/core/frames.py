"""Every frame change of the bridge, in one place (MAVLink NED/FRD <-> ROS ENU/FLU).

ROS side (REP-103, DESIGN.md): world W = ENU ('map'), body B = FLU ('base_link').
MAVLink side (PX4, ArduPilot): world N = NED (local origin), body F = FRD.

    v_ENU = T v_NED   with T = [[0,1,0],[1,0,0],[0,0,-1]]  (swap x/y, negate z)
    v_FLU = S v_FRD   with S = diag(1, -1, -1)              (rotation of pi about x)

Both maps are their own inverse (T @ T = S @ S = I), so each helper below works
in both directions; the two names exist so call sites read correctly.

Attitude: R_WB = T R_NF S (S = S^T), i.e. q_WB = q_T * q_NF * q_S with
q_T = [1/sqrt2, 1/sqrt2, 0, 0] (pi about (x+y)/sqrt2) and q_S = [1, 0, 0, 0]
(pi about x), quaternions [x, y, z, w]. MAVLink puts w first: use
:func:`quat_wxyz_from_xyzw` / :func:`quat_xyzw_from_wxyz` at the message
boundary only.

Yaw: yaw_ENU = pi/2 - yaw_NED (heading measured from north, clockwise, versus
from east, counter-clockwise); roll_FLU = roll_FRD and pitch_FLU = -pitch_FRD.
"""

from __future__ import annotations

import math

import numpy as np
from precland_common.core.rotations import quat_multiply, wrap_angle_rad

_SQRT_HALF = math.sqrt(0.5)
Q_ENU_FROM_NED_XYZW = np.array([_SQRT_HALF, _SQRT_HALF, 0.0, 0.0])
Q_FLU_FROM_FRD_XYZW = np.array([1.0, 0.0, 0.0, 0.0])


def _vec(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,):
        raise ValueError(f"expected a 3-vector, got shape {v.shape}")
    return v


def enu_from_ned(v_ned) -> np.ndarray:
    """Position, velocity or acceleration in world axes: NED -> ENU."""
    x, y, z = _vec(v_ned)
    return np.array([y, x, -z])


def ned_from_enu(v_enu) -> np.ndarray:
    """Position, velocity or acceleration in world axes: ENU -> NED."""
    return enu_from_ned(v_enu)


def flu_from_frd(v_frd) -> np.ndarray:
    """Body vector (velocity, specific force, angular rate): FRD -> FLU."""
    x, y, z = _vec(v_frd)
    return np.array([x, -y, -z])


def frd_from_flu(v_flu) -> np.ndarray:
    """Body vector (velocity, specific force, angular rate): FLU -> FRD."""
    return flu_from_frd(v_flu)


def _normalised(q: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(q))
    if not math.isfinite(n) or n < 1e-9:
        raise ValueError(f"quaternion {q} has no direction")
    q = q / n
    return q if q[3] >= 0.0 else -q  # one representative: w >= 0


def quat_enu_flu_from_ned_frd(q_NF_xyzw) -> np.ndarray:
    """Attitude R_NF (FRD body -> NED world) to R_WB (FLU body -> ENU world), [x, y, z, w]."""
    q = np.asarray(q_NF_xyzw, dtype=float)
    return _normalised(quat_multiply(quat_multiply(Q_ENU_FROM_NED_XYZW, q), Q_FLU_FROM_FRD_XYZW))


def quat_ned_frd_from_enu_flu(q_WB_xyzw) -> np.ndarray:
    """Inverse of :func:`quat_enu_flu_from_ned_frd` (q_T and q_S are self-inverse up to sign)."""
    q = np.asarray(q_WB_xyzw, dtype=float)
    return _normalised(quat_multiply(quat_multiply(Q_ENU_FROM_NED_XYZW, q), Q_FLU_FROM_FRD_XYZW))


def quat_wxyz_from_xyzw(q_xyzw) -> list[float]:
    x, y, z, w = np.asarray(q_xyzw, dtype=float)
    return [float(w), float(x), float(y), float(z)]


def quat_xyzw_from_wxyz(q_wxyz) -> np.ndarray:
    w, x, y, z = np.asarray(q_wxyz, dtype=float)
    return np.array([x, y, z, w])


def yaw_enu_from_ned(yaw_ned_rad: float) -> float:
    return wrap_angle_rad(0.5 * math.pi - yaw_ned_rad)


def yaw_ned_from_enu(yaw_enu_rad: float) -> float:
    return wrap_angle_rad(0.5 * math.pi - yaw_enu_rad)


def euler_flu_from_frd(roll_rad: float, pitch_rad: float, yaw_ned_rad: float) -> np.ndarray:
    """Z-Y-X Euler angles of R_NF (MAVLink ATTITUDE) -> those of R_WB (ENU/FLU)."""
    return np.array([wrap_angle_rad(roll_rad), -pitch_rad, yaw_enu_from_ned(yaw_ned_rad)])
