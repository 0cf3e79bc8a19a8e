"""Baseline: cascaded P / PID altitude and attitude control, as flight stacks ship.

Altitude: P on position -> climb-rate setpoint (+ reference rate feedforward)
-> PI on climb rate (+ reference acceleration feedforward) -> thrust with
tilt compensation. Attitude (per Euler angle, like PX4's mc_att_control and
mc_rate_control): P on angle -> rate setpoint (+ feedforward) -> PID on rate
-> angular acceleration -> torque = J * alpha. Integrators are clamped
(anti-windup). Same interface as :class:`DobController` for side-by-side runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from precland_common.core.validation import ParameterError, require_all_positive, require_positive
from precland_common.core.vehicle import GRAVITY_MPS2, Mixer, VehicleParams

from dob_controller.core.dob import tracking_error
from dob_controller.core.types import AltAttState, ControlOutput, Reference


@dataclass(frozen=True)
class PidGains:
    """Order [z, roll, pitch, yaw]. Outer gains in 1/s, inner gains per unit rate."""

    angle_p_per_s: tuple = (1.0, 6.5, 6.5, 2.8)  # PX4 MC_*_P, MPC_Z_P
    rate_p_per_s: tuple = (4.0, 25.0, 25.0, 15.0)
    rate_i_per_s2: tuple = (2.0, 20.0, 20.0, 10.0)
    rate_d: tuple = (0.0, 0.3, 0.3, 0.0)
    integrator_limit: tuple = (3.0, 5.0, 5.0, 3.0)  # clamp of the I term (m/s^2, rad/s^2)
    rate_hz: float = 400.0

    def __post_init__(self):
        for name in ("angle_p_per_s", "rate_p_per_s", "rate_i_per_s2", "rate_d", "integrator_limit"):
            values = tuple(float(v) for v in getattr(self, name))
            if len(values) != 4:
                raise ParameterError(name, f"needs 4 values [z, roll, pitch, yaw], got {len(values)}")
            object.__setattr__(self, name, values)
        require_all_positive("angle_p_per_s", self.angle_p_per_s)
        require_all_positive("rate_p_per_s", self.rate_p_per_s)
        for name in ("rate_i_per_s2", "rate_d", "integrator_limit"):
            if any(v < 0 or not np.isfinite(v) for v in getattr(self, name)):
                raise ParameterError(name, "values must be finite and >= 0")
        require_positive("rate_hz", self.rate_hz)


class PidController:
    def __init__(self, vehicle: VehicleParams, gains: PidGains):
        self.vehicle = vehicle
        self.dt_s = 1.0 / gains.rate_hz
        self.mixer = Mixer(vehicle)
        self.set_gains(gains)
        self.reset()

    def set_gains(self, gains: PidGains) -> None:
        """New gains in flight: the integrators are kept (clamped to the new limits)."""
        if hasattr(self, "gains") and gains.rate_hz != self.gains.rate_hz:
            raise ValueError("rate_hz cannot change in flight")
        self.gains = gains
        self._kp_angle = np.array(gains.angle_p_per_s)
        self._kp_rate = np.array(gains.rate_p_per_s)
        self._ki_rate = np.array(gains.rate_i_per_s2)
        self._kd_rate = np.array(gains.rate_d)
        self._i_limit = np.array(gains.integrator_limit)
        if hasattr(self, "_integral"):
            self._integral = np.clip(self._integral, -self._i_limit, self._i_limit)

    def reset(self) -> None:
        self._integral = np.zeros(4)
        self._last_rate_error = None

    def update(self, state: AltAttState, ref: Reference) -> ControlOutput:
        e = tracking_error(state.xi, ref.xi)
        rate_sp = ref.xi_dot - self._kp_angle * e
        rate_error = rate_sp - state.xi_dot
        derivative = (np.zeros(4) if self._last_rate_error is None
                      else (rate_error - self._last_rate_error) / self.dt_s)
        self._last_rate_error = rate_error
        self._integral = np.clip(self._integral + self._ki_rate * rate_error * self.dt_s,
                                 -self._i_limit, self._i_limit)
        accel = ref.xi_ddot + self._kp_rate * rate_error + self._integral + self._kd_rate * derivative
        _, roll, pitch, _ = state.xi
        tilt = max(np.cos(roll) * np.cos(pitch), 0.5)
        u_req = np.concatenate((
            [self.vehicle.mass_kg * (GRAVITY_MPS2 + accel[0]) / tilt],
            self.vehicle.inertia_kgm2 * accel[1:],
        ))
        alloc = self.mixer.allocate(u_req)
        return ControlOutput(alloc.u_achieved, u_req, alloc, np.zeros(4), e)
