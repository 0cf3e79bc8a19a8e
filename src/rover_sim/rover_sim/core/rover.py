"""The moving landing target: car-like rover, eq. (5), carrying the Table 4 platform.

Kinematics (eq. (5), reference point midway between the rear wheels):
    x_dot = v cos(theta),  y_dot = v sin(theta),  theta_dot = v / L_r tan(delta)
integrated exactly over a step with v and delta held (a straight segment or a
circular arc of radius L_r / tan(delta)), so the turning radius is exact at
any step size.

Path (Section IV-B-2: "successive straight lines", speed "continuously varies
in the range close to 2 m/s"): straight legs of random length joined by turns
of random angle, driven at a fixed steering angle; the speed is
v(t) = speed_mps + speed_variation_mps * sin(2 pi t / speed_period_s + phase).
All randomness comes from the Generator given at construction.

The platform (0.95 x 0.75 x 0.2 m) is centred ``platform_offset_x_m`` ahead
of the reference point; the IR beacon sits at the centre of its top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from precland_common.core.validation import (
    ParameterError,
    require_finite,
    require_in_range,
    require_non_negative,
    require_positive,
)

from rover_sim.core.quadrotor import Surface


@dataclass(frozen=True)
class RoverParams:
    wheelbase_m: float = 0.25  # L_r, Table 4
    speed_mps: float = 2.0  # mean speed (Table 4 max speed; the paper drives "close to 2 m/s")
    speed_variation_mps: float = 0.2  # amplitude of the speed oscillation
    speed_period_s: float = 7.0
    leg_length_min_m: float = 15.0  # straight legs of the path
    leg_length_max_m: float = 30.0
    turn_angle_min_deg: float = 20.0  # heading change at each turn (sign random)
    turn_angle_max_deg: float = 60.0
    turn_steering_deg: float = 4.0  # steering angle while turning: radius L_r / tan(4 deg) = 3.6 m
    max_steering_deg: float = 30.0
    # A driver turns wider when faster: the steering angle is reduced so the
    # lateral acceleration v^2 / R stays below this (at 5 m/s: R >= 16.7 m).
    turn_lateral_accel_max_mps2: float = 1.5
    platform_length_m: float = 0.95  # Table 4, along the rover's heading
    platform_width_m: float = 0.75
    platform_height_m: float = 0.2
    platform_offset_x_m: float = 0.125  # platform centre ahead of the rear-axle midpoint
    initial_x_m: float = 0.0
    initial_y_m: float = 0.0
    initial_heading_deg: float = 0.0
    straight_only: bool = False  # one endless straight leg (no turns)

    def __post_init__(self):
        for name in ("wheelbase_m", "speed_period_s", "leg_length_min_m", "leg_length_max_m",
                     "max_steering_deg", "platform_length_m", "platform_width_m", "platform_height_m"):
            require_positive(name, getattr(self, name))
        require_in_range("speed_mps", self.speed_mps, 0.0, 20.0)
        require_non_negative("speed_variation_mps", self.speed_variation_mps)
        if self.speed_variation_mps > self.speed_mps:
            raise ParameterError("speed_variation_mps",
                                 "must not exceed speed_mps (the rover does not reverse)")
        if self.leg_length_min_m > self.leg_length_max_m:
            raise ParameterError("leg_length_min_m", "must not exceed leg_length_max_m")
        require_in_range("turn_angle_min_deg", self.turn_angle_min_deg, 0.0, 180.0)
        require_in_range("turn_angle_max_deg", self.turn_angle_max_deg, self.turn_angle_min_deg, 180.0)
        require_in_range("max_steering_deg", self.max_steering_deg, 0.0, 60.0)
        require_in_range("turn_steering_deg", self.turn_steering_deg, 0.1, self.max_steering_deg)
        require_positive("turn_lateral_accel_max_mps2", self.turn_lateral_accel_max_mps2)
        for name in ("platform_offset_x_m", "initial_x_m", "initial_y_m", "initial_heading_deg"):
            require_finite(name, getattr(self, name))


@dataclass(frozen=True)
class RoverState:
    t_s: float
    x_m: float  # rear-axle midpoint, world ENU
    y_m: float
    heading_rad: float  # theta_r, from world x (east), counter-clockwise
    speed_mps: float
    steering_rad: float  # delta_r
    yaw_rate_radps: float  # theta_r dot of eq. (5)


def arc_step(x_m: float, y_m: float, heading_rad: float, speed_mps: float, steering_rad: float,
             wheelbase_m: float, dt_s: float) -> tuple[float, float, float]:
    """Exact solution of eq. (5) over dt with v and delta held."""
    s = speed_mps * dt_s
    if abs(steering_rad) < 1e-12:
        return x_m + s * math.cos(heading_rad), y_m + s * math.sin(heading_rad), heading_rad
    curvature = math.tan(steering_rad) / wheelbase_m
    dth = s * curvature
    h1 = heading_rad + dth
    return (x_m + (math.sin(h1) - math.sin(heading_rad)) / curvature,
            y_m - (math.cos(h1) - math.cos(heading_rad)) / curvature, h1)


class Rover:
    """Drives the path; ``step(dt)`` advances, ``platform_surface`` gives the contact surface."""

    def __init__(self, params: RoverParams, rng: np.random.Generator, t0_s: float = 0.0):
        self.params = params
        self._rng = rng
        self._phase = float(rng.uniform(0.0, 2.0 * math.pi))
        self.state = RoverState(t0_s, params.initial_x_m, params.initial_y_m,
                                math.radians(params.initial_heading_deg), self._speed(t0_s), 0.0, 0.0)
        self._turning = False
        self._remaining = self._new_leg()  # metres of straight, or radians of heading change
        self._turn_sign = 1.0
        self.max_height_m = params.platform_height_m  # for QuadrotorPlant's surface query

    def _speed(self, t_s: float) -> float:
        p = self.params
        phase = 2.0 * math.pi * t_s / p.speed_period_s + self._phase
        return p.speed_mps + p.speed_variation_mps * math.sin(phase)

    def _new_leg(self) -> float:
        p = self.params
        if p.straight_only:
            return math.inf
        return float(self._rng.uniform(p.leg_length_min_m, p.leg_length_max_m))

    def _turn_steering_rad(self, speed_mps: float) -> float:
        """turn_steering_deg, reduced so that v^2 tan(delta) / L_r <= turn_lateral_accel_max_mps2."""
        p = self.params
        steering = math.radians(p.turn_steering_deg)
        if speed_mps > 0.0:
            limit = math.atan(p.turn_lateral_accel_max_mps2 * p.wheelbase_m / speed_mps ** 2)
            steering = min(steering, limit)
        return steering

    def step(self, dt_s: float) -> RoverState:
        """Advance dt_s; a leg or turn that ends inside the step continues with the next one."""
        p, s = self.params, self.state
        x, y, th = s.x_m, s.y_m, s.heading_rad
        v = s.speed_mps
        left = dt_s
        steering = s.steering_rad
        while left > 1e-12:
            if v <= 0.0:
                break
            if self._turning:
                steering = self._turn_sign * self._turn_steering_rad(v)
                rate = v * math.tan(abs(steering)) / p.wheelbase_m
                dt = min(left, self._remaining / rate)
                x, y, th = arc_step(x, y, th, v, steering, p.wheelbase_m, dt)
                self._remaining -= rate * dt
                if self._remaining <= 1e-12:
                    self._turning, self._remaining, steering = False, self._new_leg(), 0.0
            else:
                steering = 0.0
                dt = min(left, self._remaining / v)
                x, y, th = arc_step(x, y, th, v, 0.0, p.wheelbase_m, dt)
                self._remaining -= v * dt
                if self._remaining <= 1e-12:
                    self._turning = True
                    self._turn_sign = 1.0 if self._rng.random() < 0.5 else -1.0
                    self._remaining = math.radians(float(self._rng.uniform(p.turn_angle_min_deg,
                                                                           p.turn_angle_max_deg)))
                    steering = self._turn_sign * self._turn_steering_rad(v)
            left -= dt
        t1 = s.t_s + dt_s
        v1 = self._speed(t1)
        self.state = RoverState(t1, x, y, th, v1, steering, v1 * math.tan(steering) / p.wheelbase_m)
        return self.state

    # -- platform geometry ----------------------------------------------------------
    def platform_center_W_m(self, state: RoverState | None = None) -> np.ndarray:
        s = state or self.state
        off = self.params.platform_offset_x_m
        return np.array([s.x_m + off * math.cos(s.heading_rad), s.y_m + off * math.sin(s.heading_rad),
                         self.params.platform_height_m])

    def beacon_W_m(self) -> np.ndarray:
        """The IR beacon: centre of the platform top."""
        return self.platform_center_W_m()

    def platform_velocity_W_mps(self, point_W_m: np.ndarray | None = None) -> np.ndarray:
        """Velocity of a point rigidly attached to the rover (default: the platform centre)."""
        s = self.state
        w = s.yaw_rate_radps
        if point_W_m is None:
            point_W_m = self.platform_center_W_m()
        rx, ry = point_W_m[0] - s.x_m, point_W_m[1] - s.y_m
        return np.array([s.speed_mps * math.cos(s.heading_rad) - w * ry,
                         s.speed_mps * math.sin(s.heading_rad) + w * rx, 0.0])

    def _carried_back(self, p_W_m: np.ndarray, t_s: float | None) -> np.ndarray:
        """A world point at time t_s moved to where it sits relative to the rover at state.t_s.

        Queries land inside the current step (a few ms); the platform's
        rotation over that interval is negligible, its translation is not.
        """
        s = self.state
        lag = 0.0 if t_s is None else t_s - s.t_s
        if lag == 0.0:
            return p_W_m
        return np.array([p_W_m[0] - s.speed_mps * math.cos(s.heading_rad) * lag,
                         p_W_m[1] - s.speed_mps * math.sin(s.heading_rad) * lag, p_W_m[2]])

    def to_platform_frame(self, p_W_m: np.ndarray, t_s: float | None = None) -> np.ndarray:
        """(forward, left) of a world point (at time t_s) from the platform centre, platform axes."""
        p_W_m = self._carried_back(p_W_m, t_s)
        c = self.platform_center_W_m()
        th = self.state.heading_rad
        dx, dy = p_W_m[0] - c[0], p_W_m[1] - c[1]
        return np.array([math.cos(th) * dx + math.sin(th) * dy, -math.sin(th) * dx + math.cos(th) * dy])

    def over_platform(self, p_W_m: np.ndarray) -> bool:
        fx, fy = self.to_platform_frame(p_W_m)
        p = self.params
        return abs(fx) <= 0.5 * p.platform_length_m and abs(fy) <= 0.5 * p.platform_width_m

    def surface(self, t_s: float, p_W_m: np.ndarray) -> Surface:
        """QuadrotorPlant surface_fn: the platform top over its footprint, the ground elsewhere.

        The plant asks at its substep times inside [state.t_s, state.t_s + dt].
        """
        p_W_m = self._carried_back(p_W_m, t_s)
        if self.over_platform(p_W_m):
            return Surface(self.params.platform_height_m, self.platform_velocity_W_mps(p_W_m),
                           self.state.yaw_rate_radps, "platform")
        return _GROUND

    def surface_height_m(self, p_W_m: np.ndarray) -> float:
        return self.params.platform_height_m if self.over_platform(p_W_m) else 0.0


_GROUND = Surface()
