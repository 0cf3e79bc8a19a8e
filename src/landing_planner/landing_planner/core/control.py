"""Horizontal position control: target state -> desired acceleration -> roll/pitch setpoints.

Cascade (PX4 style), world ENU axes:

    v_sp = v_ff + sat(k_p e_p, approach_speed_max)        e_p = p_aim - p_vehicle
    a_sp = sat(a_ff + k_v e_v + i, a_max, tilt_max)       e_v = v_sp - v_vehicle
    i   <- sat(i + k_i e_v dt, integral_max)              only while a_sp is not saturated
                                                          and |e_p| <= integral_zone

with v_ff and a_ff the target's velocity and acceleration (feedforward; zero
for a fixed aim point), so a target moving at constant velocity, or turning
at constant acceleration, is tracked with zero steady-state error,
and the integral i removes the offset that a steady horizontal force would
leave (wind: the DOB controller rejects disturbances in the altitude and
attitude channels, not in x/y).
The acceleration is turned into attitude by inverting eq. (2) with
u1 = m (g + a_z) / (cos(phi) cos(theta)):

    A = a_x / (g + a_z),  B = a_y / (g + a_z)
    theta = atan(A cos(psi) + B sin(psi))
    phi   = atan(cos(theta) (A sin(psi) - B cos(psi)))

The thrust vector is parallel to (a_x, a_y, g + a_z), so limiting
|a_h| <= (g + a_z) tan(tilt_max) limits the total tilt exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from precland_common.core.rotations import wrap_angle_rad
from precland_common.core.vehicle import GRAVITY_MPS2

from landing_planner.core.params import PlannerParams

TILT_SNAP_RAD = math.radians(0.01)  # smooth_tilt: this close to the goal, the goal itself


def saturate_norm(v: np.ndarray, limit: float) -> np.ndarray:
    """``v`` scaled down to norm ``limit`` if longer (direction kept)."""
    norm = float(np.linalg.norm(v))
    return v * (limit / norm) if norm > limit else v


def attitude_from_acceleration(a_x_mps2: float, a_y_mps2: float, yaw_rad: float,
                               a_z_mps2: float = 0.0) -> tuple[float, float]:
    """(roll, pitch) in rad that give horizontal acceleration (a_x, a_y) (ENU) at yaw ``yaw_rad``."""
    g_eff = GRAVITY_MPS2 + a_z_mps2
    if g_eff <= 0.0:
        raise ValueError(f"g + a_z must be > 0 to point thrust up, got {g_eff}")
    a, b = a_x_mps2 / g_eff, a_y_mps2 / g_eff
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    pitch = math.atan(a * c + b * s)
    roll = math.atan(math.cos(pitch) * (a * s - b * c))
    return roll, pitch


def acceleration_from_attitude(roll_rad: float, pitch_rad: float, yaw_rad: float,
                               a_z_mps2: float = 0.0) -> tuple[float, float]:
    """Eq. (2) with u1 = m (g + a_z) / (cos(phi) cos(theta)): the forward model of the inverse above."""
    u1_over_m = (GRAVITY_MPS2 + a_z_mps2) / (math.cos(roll_rad) * math.cos(pitch_rad))
    cf, sf = math.cos(roll_rad), math.sin(roll_rad)
    st = math.sin(pitch_rad)
    cp, sp = math.cos(yaw_rad), math.sin(yaw_rad)
    return ((cf * st * cp + sf * sp) * u1_over_m, (cf * st * sp - sf * cp) * u1_over_m)


@dataclass(frozen=True)
class HorizontalCommand:
    a_sp_W_mps2: np.ndarray  # after the acceleration and tilt limits
    v_sp_W_mps: np.ndarray
    roll_rad: float
    pitch_rad: float
    integral_W_mps2: np.ndarray  # the velocity-loop integral after this step


def horizontal_command(p_aim_W_m: np.ndarray, v_ff_W_mps: np.ndarray, p_W_m: np.ndarray,
                       v_W_mps: np.ndarray, yaw_rad: float, params: PlannerParams,
                       integral_W_mps2: np.ndarray | None = None, a_z_mps2: float = 0.0,
                       a_ff_W_mps2: np.ndarray | None = None) -> HorizontalCommand:
    """The cascade of the module docstring on the horizontal (x, y) components, one step of dt_s."""
    e_p = np.asarray(p_aim_W_m, dtype=float)[:2] - np.asarray(p_W_m, dtype=float)[:2]
    v_ff = np.asarray(v_ff_W_mps, dtype=float)[:2]
    v_sp = v_ff + saturate_norm(params.position_gain_per_s * e_p, params.approach_speed_max_mps)
    v_sp = saturate_norm(v_sp, params.horizontal_speed_max_mps)
    e_v = v_sp - np.asarray(v_W_mps, dtype=float)[:2]
    integral = np.zeros(2) if integral_W_mps2 is None else np.asarray(integral_W_mps2, dtype=float)[:2]
    a_ff = np.zeros(2) if a_ff_W_mps2 is None else np.asarray(a_ff_W_mps2, dtype=float)[:2]
    a_raw = a_ff + params.velocity_gain_per_s * e_v + integral
    a_limit = min(params.accel_max_mps2, (GRAVITY_MPS2 + a_z_mps2) * math.tan(params.tilt_max_rad))
    a_sp = saturate_norm(a_raw, a_limit)
    near = float(np.linalg.norm(e_p)) <= params.velocity_integral_zone_m
    if near and float(np.linalg.norm(a_raw)) <= a_limit:  # anti-windup: near the aim and not saturated
        integral = saturate_norm(integral + params.velocity_integral_gain_per_s2 * e_v * params.dt_s,
                                 params.velocity_integral_max_mps2)
    roll, pitch = attitude_from_acceleration(a_sp[0], a_sp[1], yaw_rad, a_z_mps2)
    return HorizontalCommand(a_sp, v_sp, roll, pitch, integral)


def smooth_tilt(prev_rp_rad: np.ndarray | None, goal_rp_rad, params: PlannerParams) -> np.ndarray:
    """One planner step of the (roll, pitch) setpoint from ``prev_rp_rad`` towards the goal.

    First a first-order low-pass with time constant tilt_filter_tau_s (exact for a goal held
    over the step; 0 = off), then the step is limited to tilt_rate_max_degps * dt_s in norm
    (0 = off), the direction kept: no single step of either angle exceeds that. A filtered
    value within TILT_SNAP_RAD of the goal becomes the goal before the rate limit, so a level
    setpoint (on the gear, on the ground) becomes exactly level instead of only approaching it,
    and the snap never adds to a limited step (snapping after the limit made 5.009 deg steps of
    a 5 deg limit). None (the first setpoint): the goal itself.
    """
    goal = np.asarray(goal_rp_rad, dtype=float)
    if prev_rp_rad is None:
        return goal.copy()
    prev = np.asarray(prev_rp_rad, dtype=float)
    out = goal.copy()
    tau = params.tilt_filter_tau_s
    if tau > 0.0:
        out = prev + (1.0 - math.exp(-params.dt_s / tau)) * (goal - prev)
        if float(np.linalg.norm(goal - out)) <= TILT_SNAP_RAD:
            out = goal.copy()
    if params.tilt_rate_max_degps > 0.0:
        out = prev + saturate_norm(out - prev, math.radians(params.tilt_rate_max_degps) * params.dt_s)
    return np.array(out, dtype=float)


def step_yaw(yaw_sp_rad: float, yaw_goal_rad: float, dt_s: float, params: PlannerParams) -> float:
    """Move the yaw setpoint towards ``yaw_goal_rad`` at most yaw_rate_max_degps (shortest way)."""
    max_step = math.radians(params.yaw_rate_max_degps) * dt_s
    error = wrap_angle_rad(yaw_goal_rad - yaw_sp_rad)
    return wrap_angle_rad(yaw_sp_rad + max(-max_step, min(max_step, error)))
