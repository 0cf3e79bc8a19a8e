"""The vehicle's physical description and eq. (1) motor mixing (no ROS).

Shared by the controller (its model), the simulator (the truth plant, with its
own values of the same parameters) and the bridge (hover thrust).

Motor layout ('+', FLU body frame, Fig. 1 and eq. (1) of the paper):
motor 1 front (+x), 2 left (+y), 3 back (-x), 4 right (-y).
    u1 = F1 + F2 + F3 + F4
    u2 = L (F2 - F4)                    roll torque about +x
    u3 = L (F3 - F1)                    pitch torque about +y (nose down > 0)
    u4 = c_d (-F1 + F2 - F3 + F4)       yaw torque about +z
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from precland_common.core.validation import (
    ParameterError,
    require_non_negative,
    require_positive,
)

GRAVITY_MPS2 = 9.81  # Table 2; the one definition every package uses.


@dataclass(frozen=True)
class VehicleParams:
    """Table 2 of the paper, plus the motor limits the paper leaves out."""

    mass_kg: float = 2.68
    inertia_x_kgm2: float = 0.0175
    inertia_y_kgm2: float = 0.0140
    inertia_z_kgm2: float = 0.0223
    arm_length_m: float = 0.225
    force_to_torque_m: float = 0.016  # c_d: yaw torque per unit rotor force
    motor_force_min_n: float = 0.0
    motor_force_max_n: float = 14.0  # ~2.1 thrust-to-weight for 2.68 kg

    def __post_init__(self):
        for name in ("mass_kg", "inertia_x_kgm2", "inertia_y_kgm2", "inertia_z_kgm2",
                     "arm_length_m", "force_to_torque_m", "motor_force_max_n"):
            require_positive(name, getattr(self, name))
        require_non_negative("motor_force_min_n", self.motor_force_min_n)
        if self.motor_force_min_n >= self.motor_force_max_n:
            raise ParameterError("motor_force_min_n", "must be below motor_force_max_n")
        if 4.0 * self.motor_force_max_n <= self.mass_kg * GRAVITY_MPS2:
            raise ParameterError("motor_force_max_n", "four motors cannot lift mass_kg")

    @property
    def inertia_kgm2(self) -> np.ndarray:
        return np.array([self.inertia_x_kgm2, self.inertia_y_kgm2, self.inertia_z_kgm2])

    @property
    def hover_thrust_n(self) -> float:
        return self.mass_kg * GRAVITY_MPS2


def mixing_matrix(arm_length_m: float, force_to_torque_m: float) -> np.ndarray:
    """M with u = M @ F (eq. (1))."""
    L, cd = arm_length_m, force_to_torque_m
    return np.array([
        [1.0, 1.0, 1.0, 1.0],
        [0.0, L, 0.0, -L],
        [-L, 0.0, L, 0.0],
        [-cd, cd, -cd, cd],
    ])


@dataclass(frozen=True)
class Allocation:
    """Result of :meth:`Mixer.allocate`."""

    motor_forces_n: np.ndarray  # F1..F4 within the motor limits
    u_achieved: np.ndarray  # M @ motor_forces_n: what the motors will produce
    saturated: bool  # True when u_achieved differs from the request


class Mixer:
    """Eq. (1) and its inverse with per-motor saturation.

    Priority when the motors cannot produce the request: roll/pitch torque
    first (it keeps the vehicle upright), collective thrust second (shifted
    only as far as needed to make room for roll/pitch), yaw torque last (it is
    scaled into whatever margin is left). This is the order PX4's and
    ArduPilot's mixers use.
    """

    def __init__(self, params: VehicleParams):
        self._lo = params.motor_force_min_n
        self._hi = params.motor_force_max_n
        self._m = mixing_matrix(params.arm_length_m, params.force_to_torque_m)
        self._m_inv = np.linalg.inv(self._m)

    def forces_to_wrench(self, motor_forces_n: np.ndarray) -> np.ndarray:
        return self._m @ motor_forces_n

    def allocate(self, u: np.ndarray) -> Allocation:
        u = np.asarray(u, dtype=float)
        forces = self._m_inv @ u
        if np.all(forces >= self._lo - 1e-12) and np.all(forces <= self._hi + 1e-12):
            return Allocation(np.clip(forces, self._lo, self._hi), u.copy(), False)

        lo, hi = self._lo, self._hi
        # Per-motor contributions of each channel (columns of M^-1).
        roll_pitch = self._m_inv[:, 1] * u[1] + self._m_inv[:, 2] * u[2]
        yaw = self._m_inv[:, 3] * u[3]
        # 1. Roll/pitch: scale down only if their spread exceeds the motor range.
        spread = roll_pitch.max() - roll_pitch.min()
        rp_scale = 1.0 if spread <= hi - lo else (hi - lo) / spread
        roll_pitch = roll_pitch * rp_scale
        # 2. Collective: the per-motor share u1/4, moved just enough to fit.
        base_lo = lo - roll_pitch.min()
        base_hi = hi - roll_pitch.max()
        base = min(max(u[0] / 4.0, base_lo), base_hi)
        forces = base + roll_pitch
        # 3. Yaw: the largest scale in [0, 1] that keeps every motor in range.
        yaw_scale = 1.0
        for f, dy in zip(forces, yaw):
            if dy > 1e-12:
                yaw_scale = min(yaw_scale, (hi - f) / dy)
            elif dy < -1e-12:
                yaw_scale = min(yaw_scale, (lo - f) / dy)
        forces = np.clip(forces + max(yaw_scale, 0.0) * yaw, lo, hi)
        return Allocation(forces, self._m @ forces, True)
