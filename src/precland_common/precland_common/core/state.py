"""The vehicle state every algorithm package reads from /quad/odom (no ROS).

One type and one check, so the controller, the tracker and the planner see
the same state from the same message: position and attitude in the world
frame ``map`` (ENU), velocity rotated into world axes (the odometry twist is
in the body frame FLU), body rates in FLU, the stamp in seconds on the node
clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from precland_common.core.rotations import QUATERNION_NORM_TOLERANCE, euler_from_quat


@dataclass(frozen=True)
class VehicleState:
    t_s: float
    p_W_m: np.ndarray
    v_W_mps: np.ndarray  # world (ENU) axes
    q_WB_xyzw: np.ndarray  # unit quaternion, body FLU -> world ENU
    w_B_radps: np.ndarray  # body rates, FLU

    @property
    def yaw_rad(self) -> float:
        """Z-Y-X yaw from east, counter-clockwise."""
        return float(euler_from_quat(self.q_WB_xyzw)[2])


def vehicle_state_is_valid(state: VehicleState) -> bool:
    """Finite everywhere and a unit quaternion (within QUATERNION_NORM_TOLERANCE)."""
    arrays = (state.p_W_m, state.v_W_mps, state.q_WB_xyzw, state.w_B_radps)
    if not (np.isfinite(state.t_s) and all(np.all(np.isfinite(a)) for a in arrays)):
        return False
    return abs(float(np.linalg.norm(state.q_WB_xyzw)) - 1.0) <= QUATERNION_NORM_TOLERANCE
