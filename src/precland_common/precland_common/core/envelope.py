"""Physical plausibility: what a vehicle state, a setpoint or a target can be (no ROS).

Finite is not enough: one odometry with a velocity of 1e308 m/s is finite and overflows the
controller's observer; a setpoint altitude of 1e6 m saturates every motor. Every conversion
path checks its message against an :class:`Envelope` (the ``envelope.*`` parameters of the
node) and rejects what is outside it, counted like NaN. The defaults are generous bounds for
a small multicopter in a local map, not flight limits: a value beyond them is a broken sensor,
a unit error or an attack, never flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from precland_common.core.params import Doc
from precland_common.core.validation import ParameterError, require_finite, require_positive


@dataclass(frozen=True)
class Envelope:
    max_abs_position_m: float = 10_000.0  # each of |x|, |y|, |z| in the local map
    max_speed_mps: float = 60.0  # |v|
    max_body_rate_radps: float = 35.0  # each body rate (2000 deg/s, a gyro's range)
    min_altitude_m: float = -100.0  # altitude setpoints, map z
    max_altitude_m: float = 500.0
    max_target_distance_m: float = 100.0  # |p_target - p_vehicle| (the beacon is seen to ~15 m)

    def __post_init__(self):
        for name in ("max_abs_position_m", "max_speed_mps", "max_body_rate_radps", "max_target_distance_m"):
            require_positive(name, getattr(self, name))
        require_finite("min_altitude_m", self.min_altitude_m)
        require_finite("max_altitude_m", self.max_altitude_m)
        if self.min_altitude_m >= self.max_altitude_m:
            raise ParameterError("min_altitude_m", "must be below max_altitude_m")

    def state_violation(self, p_W_m, v_W_mps, w_B_radps) -> str | None:
        """Why a vehicle state is implausible, or None. (Python floats: this runs on every
        400 Hz state, and numpy's reductions on 3-vectors cost more than the arithmetic.)"""
        p, v, w = (np.asarray(a, dtype=float).tolist() for a in (p_W_m, v_W_mps, w_B_radps))
        # any(): NaN compares False wherever it sits (finiteness is checked before, by name)
        if any(abs(c) > self.max_abs_position_m for c in p):
            return f"position {p} beyond +-{self.max_abs_position_m:g} m"
        speed = math.sqrt(sum(c * c for c in v))
        if speed > self.max_speed_mps:
            return f"speed {speed:.3g} m/s beyond {self.max_speed_mps:g} m/s"
        if any(abs(c) > self.max_body_rate_radps for c in w):
            return f"body rates {w} beyond +-{self.max_body_rate_radps:g} rad/s"
        return None

    def altitude_violation(self, z_m: float) -> str | None:
        if not self.min_altitude_m <= z_m <= self.max_altitude_m:
            return f"altitude {z_m:.6g} m outside [{self.min_altitude_m:g}, {self.max_altitude_m:g}] m"
        return None

    def target_violation(self, p_rel_W_m, v_rel_W_mps) -> str | None:
        p, v = np.asarray(p_rel_W_m, dtype=float), np.asarray(v_rel_W_mps, dtype=float)
        if float(np.linalg.norm(p)) > self.max_target_distance_m:
            return f"target {float(np.linalg.norm(p)):.3g} m away, beyond {self.max_target_distance_m:g} m"
        if float(np.linalg.norm(v)) > 2.0 * self.max_speed_mps:
            speed = float(np.linalg.norm(v))
            return f"relative speed {speed:.3g} m/s beyond {2.0 * self.max_speed_mps:g} m/s"
        return None


ENVELOPE_DOCS = {
    "max_abs_position_m": Doc("inputs with |x|, |y| or |z| beyond this are rejected (a broken estimate)",
                              low=0.0, runtime=True),
    "max_speed_mps": Doc("vehicle speeds beyond this are rejected", low=0.0, runtime=True),
    "max_body_rate_radps": Doc("body rates beyond this are rejected", low=0.0, runtime=True),
    "min_altitude_m": Doc("altitude setpoints below this are rejected", runtime=True),
    "max_altitude_m": Doc("altitude setpoints above this are rejected", runtime=True),
    "max_target_distance_m": Doc("target estimates farther than this are rejected", low=0.0, runtime=True),
}
