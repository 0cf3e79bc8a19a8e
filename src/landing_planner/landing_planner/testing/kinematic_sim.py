"""A small closed-loop model to exercise the planner without ROS (tests and bench/).

Not the plant simulator (that is rover_sim, with full rigid-body dynamics):
here the controller is idealised as first-order attitude tracking
(time constant ``attitude_tau_s``) and a critically damped altitude loop of
natural frequency ``altitude_wn_radps``; the horizontal dynamics are eq. (2)
with thrust balancing gravity. The rover drives along +x at
``rover_speed_mps``, turning left at ``rover_turn_rate_radps`` after
``rover_turn_after_s`` (0 rad/s: straight), carrying a platform of Table 4 size whose top is
``platform_height_m`` above ground; the lidar sees the platform top when over
it. The tracker is ideal but late (``latency_s``) and blind outside a conical
field of view or below ``camera_min_height_m``; optional Gaussian noise comes
from a Generator passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from precland_common.core.rotations import quat_from_euler
from precland_common.core.vehicle import GRAVITY_MPS2

from landing_planner.core.control import acceleration_from_attitude
from landing_planner.core.phases import Phase
from landing_planner.core.planner import LandingPlanner
from landing_planner.core.types import GpsFix, RangeSample, TargetEstimate, VehicleState


@dataclass(frozen=True)
class SimConfig:
    rover_speed_mps: float = 2.0
    rover_turn_rate_radps: float = 0.0
    rover_turn_after_s: float = 0.0
    platform_height_m: float = 0.2
    platform_length_m: float = 0.95
    platform_width_m: float = 0.75
    start_offset_W_m: tuple = (-1.0, 0.8, 2.2)  # vehicle start relative to the platform centre (z absolute)
    attitude_tau_s: float = 0.08
    altitude_wn_radps: float = 4.0
    latency_s: float = 0.04
    camera_half_fov_rad: float = math.radians(30.0)
    camera_min_height_m: float = 0.15
    noise_std_m: float = 0.0
    noise_std_mps: float = 0.0
    gps_period_s: float = 0.2
    camera_period_steps: int = 2  # 50 Hz tracker at a 100 Hz step
    dropout_probability: float = 0.0  # per camera frame (needs a Generator)
    wind_accel_W_mps2: tuple = (0.0, 0.0)  # steady horizontal disturbance
    gps_noise_std_m: float = 0.0
    duration_s: float = 40.0
    rate_hz: float = 100.0


@dataclass
class SimResult:
    phases: list = field(default_factory=list)  # (t, phase) at each change
    touchdown_error_m: float | None = None  # horizontal distance to the platform centre at touchdown
    on_platform: bool = False
    touchdown_t_s: float | None = None
    done_t_s: float | None = None
    setpoint_z_m: list = field(default_factory=list)
    setpoint_rises: int = 0  # times the altitude setpoint went up by > 0.05 m in one step while landing
    descend_entries: int = 0


def run(planner: LandingPlanner, cfg: SimConfig, rng: np.random.Generator | None = None) -> SimResult:
    dt = 1.0 / cfg.rate_hz
    rover = np.array([0.0, 0.0, 0.0])
    v_rover = np.array([cfg.rover_speed_mps, 0.0, 0.0])
    heading = 0.0
    p = np.array(cfg.start_offset_W_m, dtype=float)
    v = np.zeros(3)
    roll = pitch = yaw = 0.0
    result = SimResult()
    history = []  # (t, p_rel, v_rel) for the late tracker
    landed = False
    last_z_sp = None
    t = 0.0
    next_gps_t = 0.0
    planner.update_vehicle(VehicleState(t, p.copy(), v.copy(), quat_from_euler(0, 0, 0), np.zeros(3)))
    planner.update_gps(GpsFix(t, rover.copy()))
    planner.request_start(t)
    result.phases.append((t, planner.phase))
    for k in range(int(cfg.duration_s * cfg.rate_hz)):
        t += dt
        if t > cfg.rover_turn_after_s and not landed:
            heading += cfg.rover_turn_rate_radps * dt
            v_rover = cfg.rover_speed_mps * np.array([math.cos(heading), math.sin(heading), 0.0])
        rover = rover + v_rover * dt
        rel_xy = rover[:2] - p[:2]
        c, s = math.cos(heading), math.sin(heading)
        fwd, left = c * rel_xy[0] + s * rel_xy[1], -s * rel_xy[0] + c * rel_xy[1]
        over = abs(fwd) <= cfg.platform_length_m / 2 and abs(left) <= cfg.platform_width_m / 2
        surface = cfg.platform_height_m if over else 0.0
        q = quat_from_euler(roll, pitch, yaw)
        planner.update_vehicle(VehicleState(t, p.copy(), v.copy(), q, np.zeros(3)))
        planner.update_range(RangeSample(t, max(p[2] - surface, 0.03)))
        if t >= next_gps_t:
            next_gps_t += cfg.gps_period_s
            gps_noise = rng.normal(0.0, cfg.gps_noise_std_m, 3) * [1, 1, 0] if rng is not None else 0.0
            planner.update_gps(GpsFix(t, rover + gps_noise))
        p_rel = np.array([rel_xy[0], rel_xy[1], cfg.platform_height_m - p[2]])
        history.append((t, p_rel, v_rover - v))
        height = p[2] - cfg.platform_height_m
        in_view = math.hypot(*rel_xy) < height * math.tan(cfg.camera_half_fov_rad)
        seen = height > cfg.camera_min_height_m and in_view
        while history and history[0][0] < t - cfg.latency_s - 1e-9:
            history.pop(0)
        t_m, rel_m, vrel_m = history[0]
        frame = k % cfg.camera_period_steps == 0
        if rng is not None and cfg.dropout_probability > 0.0 and frame:
            seen = seen and rng.uniform() >= cfg.dropout_probability
        if frame:  # like ir_beacon_tracker: the flag first, then the estimate when seen
            planner.update_visibility(t, seen)
        if seen and frame:
            noise_p = rng.normal(0.0, cfg.noise_std_m, 3) if rng is not None else 0.0
            noise_v = rng.normal(0.0, cfg.noise_std_mps, 3) if rng is not None else 0.0
            planner.update_target(TargetEstimate(t_m, rel_m + noise_p, vrel_m + noise_v))
        step = planner.step(t)
        if step.changed:
            result.phases.append((t, step.phase))
            if step.phase is Phase.DESCEND:
                result.descend_entries += 1
            if step.phase is Phase.DONE:
                result.done_t_s = t
                break
        sp = step.setpoint
        if sp is None:
            continue
        result.setpoint_z_m.append(sp.z_sp_m)
        if last_z_sp is not None and sp.z_sp_m > last_z_sp + 0.05 and step.phase in (
                Phase.VISION_APPROACH, Phase.DESCEND):
            result.setpoint_rises += 1
        last_z_sp = sp.z_sp_m
        if landed:
            p = p + v * dt  # carried by the platform (v = v_rover) or standing on the ground (v = 0)
            continue
        # Attitude: first-order tracking; horizontal: eq. (2); altitude: critically damped loop.
        k = dt / cfg.attitude_tau_s
        roll += k * (sp.roll_rad - roll)
        pitch += k * (sp.pitch_rad - pitch)
        yaw += k * (sp.yaw_rad - yaw)
        ax, ay = np.array(acceleration_from_attitude(roll, pitch, yaw)) + cfg.wind_accel_W_mps2
        wn = cfg.altitude_wn_radps
        az = wn * wn * (sp.z_sp_m - p[2]) - 2.0 * wn * v[2]
        az = max(-GRAVITY_MPS2, az)
        v = v + np.array([ax, ay, az]) * dt
        p = p + v * dt
        if p[2] <= surface:
            landed = True
            result.touchdown_t_s = t
            result.on_platform = over
            rover_next = rover + v_rover * dt  # p is already at t + dt
            result.touchdown_error_m = float(math.hypot(*(rover_next[:2] - p[:2])))
            p[2] = surface
            v = v_rover.copy() if over else np.zeros(3)
            v[2] = 0.0
    return result
