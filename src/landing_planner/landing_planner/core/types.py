"""Inputs and outputs of the planner core (no ROS). Times are seconds on the node clock.

The vehicle state is the shared :class:`precland_common.core.state.VehicleState`
(position and velocity in map ENU, attitude, body rates; ``yaw_rad`` derived).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from precland_common.core.state import VehicleState

__all__ = ["InputRejected", "VehicleState", "RangeSample", "GpsFix", "TargetEstimate", "Setpoint",
           "all_finite"]


class InputRejected(ValueError):
    """An input the planner refuses; ``reason`` is a short key the node counts rejections by."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class RangeSample:
    """From /quad/range: distance to the surface below (m)."""

    t_s: float
    range_m: float


@dataclass(frozen=True)
class GpsFix:
    """From /rover/gps: coarse landing-area position in map."""

    t_s: float
    p_W_m: np.ndarray


@dataclass(frozen=True)
class TargetEstimate:
    """From /landing_target/odom: target relative to the vehicle, ENU axes, at exposure time t_s."""

    t_s: float
    p_rel_W_m: np.ndarray  # p_target - p_vehicle
    v_rel_W_mps: np.ndarray  # v_target - v_vehicle
    turn_rate_radps: float | None = None  # rate the target's velocity turns at (twist.angular.z), if given


@dataclass(frozen=True)
class Setpoint:
    """/setpoint/attitude_altitude: z in map, attitude (Z-Y-X Euler), aim point for plots."""

    t_s: float
    z_sp_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    aim_W_m: np.ndarray  # horizontal position being steered to (x, y)
    approach_angle_rad: float = 0.0  # paper mode's alpha_i (0 otherwise), for plots


def all_finite(*arrays) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(a, dtype=float)))) for a in arrays)
