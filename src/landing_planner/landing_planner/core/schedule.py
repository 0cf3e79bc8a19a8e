"""Altitude scheduling while descending over the target.

Paper mode, eq. (26)-(27) (Fig. 4): N discrete setpoints with approach angles
alpha_i; at step i the horizontal distance to the target Delta d_i gives

    Delta h_i = Delta d_i tan(alpha_i)                    (26)
    z_sp|i   = z_sp|i-1 - Delta h_i                       (27)

The paper is silent on when step i+1 is taken, on what happens after step
N, and on the aligned case: with Delta d_i the horizontal distance to the
target, a vehicle right above it would never descend, so Delta d_i is floored
at step_distance_min_m. Here a step is taken when the vehicle has reached the previous setpoint
(|z - z_sp| < step_reached_tolerance_m; the first one immediately), and after
step N the last angle alpha_N repeats until the final approach takes over.
As in Fig. 13 a/b, leaving the horizontal-close region resets i to 0 and the
setpoint to z_sp|0 (the altitude of the vision approach): that is the chatter
of Section IV-C, reproduced on purpose in this mode.

Improved mode: a continuous descent whose rate falls linearly with the
predicted miss distance at touchdown (touchdown lookahead), so the setpoint
never jumps and never climbs back; see :func:`descent_rate_mps`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from landing_planner.core.params import PlannerParams


def paper_altitude_step(z_sp_prev_m: float, horizontal_distance_m: float, approach_angle_rad: float) -> float:
    """Eq. (26)-(27): z_sp|i = z_sp|i-1 - Delta d_i tan(alpha_i)."""
    return z_sp_prev_m - horizontal_distance_m * math.tan(approach_angle_rad)


@dataclass
class PaperSchedule:
    """State of the eq. (26)-(27) staircase: step index i and the current setpoint."""

    z_sp0_m: float
    z_sp_m: float
    step: int = 0
    approach_angle_rad: float = 0.0

    @classmethod
    def start(cls, z_sp0_m: float) -> PaperSchedule:
        return cls(z_sp0_m=z_sp0_m, z_sp_m=z_sp0_m)

    def update(self, z_m: float, horizontal_distance_m: float, close: bool, z_floor_m: float,
               params: PlannerParams) -> float:
        """Advance the staircase one planner step; returns z_sp."""
        if not close:
            self.step, self.approach_angle_rad, self.z_sp_m = 0, 0.0, self.z_sp0_m
            return self.z_sp_m
        reached = abs(z_m - self.z_sp_m) < params.step_reached_tolerance_m
        if self.step == 0 or reached:
            angles = params.approach_angles_rad
            self.approach_angle_rad = angles[min(self.step, len(angles) - 1)]
            self.step += 1
            distance = max(horizontal_distance_m, params.step_distance_min_m)
            z_next = paper_altitude_step(self.z_sp_m, distance, self.approach_angle_rad)
            self.z_sp_m = max(z_next, z_floor_m)
        return self.z_sp_m


def descent_rate_mps(miss_m: float, params: PlannerParams) -> float:
    """Improved mode: descent_rate_max (1 - miss / descent_stop_error), clipped to [0, max]."""
    fraction = 1.0 - miss_m / params.descent_stop_error_m
    return params.descent_rate_max_mps * min(1.0, max(0.0, fraction))


def time_to_go_s(height_m: float, params: PlannerParams) -> float:
    """Nominal time to touchdown from ``height_m`` above the target, capped by the lookahead."""
    h = max(0.0, height_m)
    h_final = min(h, params.final_approach_height_m)
    t_go = (h - h_final) / params.descent_rate_max_mps + h_final / params.final_descent_rate_mps
    return min(t_go, params.touchdown_lookahead_max_s)


def touchdown_miss_m(rel_xy_m: np.ndarray, v_rel_xy_mps: np.ndarray, height_m: float,
                     params: PlannerParams) -> float:
    """Horizontal miss predicted at touchdown, t_go = :func:`time_to_go_s` ahead.

    touchdown_miss_model 'held': |p_rel + v_rel t_go|, the relative motion held (the position
    loop ignored). 'closed_loop': the position loop v_sp = v_T + k_p e closes the error, so
    de/dt = -k_p e + w, where w = v_rel + k_p e is the relative velocity the loop does not
    command (estimate errors, lag, a target that changes speed), held over t_go:

        e(t_go) = e0 exp(-k_p t_go) + w (1 - exp(-k_p t_go)) / k_p

    (-> the held model as k_p -> 0). Why: at a 10 m/s rover the tracker's relative velocity is
    0.2-0.8 m/s off (RMS per landing, one 1.5; 0.44 on average, tuning seeds 200-235), and
    the held model put all of it, x t_go = 1 s, into the miss: the descent stopped and
    restarted until the time ran out, while the loop itself kept the true error near 0.2 m.
    The closed-loop model weights w by (1 - e^-k t)/k (0.37 s at 2.5/s and 1 s) and the
    present error by e^-k t: noise in v_rel counts a third as much, a real drift the loop
    does not explain still counts.
    """
    rel = np.asarray(rel_xy_m, dtype=float)[:2]
    v_rel = np.asarray(v_rel_xy_mps, dtype=float)[:2]
    t_go = time_to_go_s(height_m, params)
    if params.touchdown_miss_model == "closed_loop":
        k = params.position_gain_per_s
        decay = math.exp(-k * t_go)
        w = v_rel + k * rel
        # expm1: (1 - e^-kt) / k stays exact (-> t_go) for a small k, where 1 - decay cancels.
        return float(np.linalg.norm(rel * decay + w * (-math.expm1(-k * t_go) / k)))
    return float(np.linalg.norm(rel + v_rel * t_go))


def ramp_down(z_sp_m: float, rate_mps: float, z_m: float, z_floor_m: float, params: PlannerParams) -> float:
    """Lower z_sp by rate * dt, no further than setpoint_lead_max_m below the vehicle nor below z_floor_m.

    Never raises the setpoint: if the vehicle is already below z_sp - lead the setpoint stays.
    """
    lowered = z_sp_m - rate_mps * params.dt_s
    return min(z_sp_m, max(lowered, z_m - params.setpoint_lead_max_m, z_floor_m))
