"""State, reference and output types of the altitude/attitude controllers.

Channel order everywhere is the paper's xi = [z, phi, theta, psi]:
altitude (m, ENU up) and Z-Y-X Euler angles roll, pitch, yaw (rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from precland_common.core.rotations import euler_from_quat, euler_rates_from_body_rates
from precland_common.core.state import VehicleState
from precland_common.core.vehicle import Allocation


@dataclass(frozen=True)
class AltAttState:
    xi: np.ndarray  # [z_m, roll_rad, pitch_rad, yaw_rad]
    xi_dot: np.ndarray  # [z_dot_mps, roll_dot, pitch_dot, yaw_dot (rad/s)]


@dataclass(frozen=True)
class Reference:
    """Setpoint and its first two time derivatives (eq. (7)-(9))."""

    xi: np.ndarray
    xi_dot: np.ndarray
    xi_ddot: np.ndarray

    @staticmethod
    def constant(xi) -> Reference:
        xi = np.asarray(xi, dtype=float)
        return Reference(xi, np.zeros(4), np.zeros(4))


@dataclass(frozen=True)
class ControlOutput:
    u: np.ndarray  # [u1 thrust N, u2 roll, u3 pitch, u4 yaw torque N m], achievable
    u_requested: np.ndarray  # before motor saturation
    allocation: Allocation
    disturbance_estimate: np.ndarray  # d_hat, [m/s^2, rad/s^2 x3]; zeros for PID
    tracking_error: np.ndarray  # e_xi = xi - xi_sp (yaw wrapped)
    # What the control law cancels: d_hat through dob.disturbance_filter_hz (= d_hat where a
    # channel's filter is off); None for PID.
    disturbance_compensation: np.ndarray | None = None


def state_from_pose_twist(p_W_m, v_W_mps, q_WB_xyzw, w_B_radps) -> AltAttState:
    """xi and xi_dot from a full pose (ENU) and twist (world velocity, FLU body rates)."""
    euler = euler_from_quat(np.asarray(q_WB_xyzw, dtype=float))
    euler_dot = euler_rates_from_body_rates(euler, np.asarray(w_B_radps, dtype=float))
    xi = np.array([p_W_m[2], *euler])
    xi_dot = np.array([v_W_mps[2], *euler_dot])
    return AltAttState(xi, xi_dot)


def state_from_vehicle(state: VehicleState) -> AltAttState:
    """xi and xi_dot of the shared vehicle state (what /quad/odom carries)."""
    return state_from_pose_twist(state.p_W_m, state.v_W_mps, state.q_WB_xyzw, state.w_B_radps)
