"""6-DOF quadcopter plant: rigid body, motors with lag and limits, ground contact.

This is the *truth* the controllers fly against; it deliberately differs from
the controller's model (dob_controller.core.model, the paper's eq. (3)):

* attitude is a unit quaternion q_WB, rates are FLU body rates w_B, and the
  rotation obeys Euler's equations with the full inertia,
      J w_dot = tau - w x (J w) + J d_att,
  not the decoupled Euler-angle equations of eq. (3);
* each rotor force follows its command through a first-order lag and is
  clipped to [motor_force_min_n, motor_force_max_n];
* translation is driven by the thrust along body z, gravity, drag, wind and
  the eq. (28) altitude disturbance d_z (an acceleration, as the paper applies it).

The wrench command (u1..u4, what /quad/wrench_cmd carries) is turned into
rotor commands with the same eq. (1) mixer a flight controller would run.

Integration: classical RK4 with a fixed step; ``physics_rate_hz`` must be a
whole multiple of ``control_rate_hz`` (checked at construction), and
:meth:`step` advances one control period in that many substeps with the
command held (zero-order hold), as a flight controller's output would be.

Ground contact is kinematic: below the support surface the vehicle rests on
it (no penetration, no bounce); it lifts off when the net vertical force is
upward. Touchdown records the vertical speed and tilt; a touchdown faster
than ``crash_speed_mps`` or more tilted than ``tip_over_tilt_deg``, or any
tilt beyond it in the air near the ground, is a crash: the plant freezes and
reports it instead of integrating through it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dob_controller.core.model import GRAVITY_MPS2, Mixer, VehicleParams
from dob_controller.core.rotations import quat_multiply, rotation_from_quat
from dob_controller.core.validation import ParameterError, require_non_negative, require_positive


@dataclass(frozen=True)
class PlantParams:
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    motor_time_constant_s: float = 0.03  # rotor spin-up lag, typical 20-50 ms
    linear_drag_per_s: float = 0.1  # a_drag = -k (v - v_wind)
    physics_rate_hz: float = 800.0
    control_rate_hz: float = 400.0
    crash_speed_mps: float = 3.0  # vertical touchdown speed above which gear fails
    tip_over_tilt_deg: float = 35.0

    def __post_init__(self):
        for name in ("motor_time_constant_s", "physics_rate_hz", "control_rate_hz",
                     "crash_speed_mps", "tip_over_tilt_deg"):
            require_positive(name, getattr(self, name))
        require_non_negative("linear_drag_per_s", self.linear_drag_per_s)
        ratio = self.physics_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError(
                "physics_rate_hz",
                f"{self.physics_rate_hz} Hz is not a whole multiple of control_rate_hz "
                f"{self.control_rate_hz} Hz")

    @property
    def substeps(self) -> int:
        return int(round(self.physics_rate_hz / self.control_rate_hz))


@dataclass
class QuadState:
    p_W_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v_W_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    q_WB_xyzw: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    w_B_radps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    motor_forces_n: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def copy(self) -> "QuadState":
        return QuadState(self.p_W_m.copy(), self.v_W_mps.copy(), self.q_WB_xyzw.copy(),
                         self.w_B_radps.copy(), self.motor_forces_n.copy())


@dataclass(frozen=True)
class Disturbance:
    """External inputs over one control step (held constant within it)."""

    accel_z_mps2: float = 0.0  # d1 of eq. (28), world z
    ang_accel_B_radps2: np.ndarray = field(default_factory=lambda: np.zeros(3))  # d2..d4
    wind_W_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Surface:
    """What the vehicle can stand on under its current position."""

    height_m: float = 0.0
    velocity_W_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rate_radps: float = 0.0
    name: str = "ground"


@dataclass
class ContactEvent:
    t_s: float
    surface: str
    p_W_m: np.ndarray
    vertical_speed_mps: float
    tilt_deg: float
    crashed: bool
    reason: str = ""


def tilt_deg(q_WB_xyzw: np.ndarray) -> float:
    """Angle between body z and world z."""
    x, y, _, _ = q_WB_xyzw
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))


SurfaceFn = Callable[[float, np.ndarray], Surface]


def flat_ground(_t_s: float, _p_W_m: np.ndarray) -> Surface:
    return Surface()


class QuadrotorPlant:
    """Fixed-step plant. ``step(u)`` advances one control period."""

    def __init__(self, params: PlantParams, state: QuadState | None = None,
                 surface_fn: SurfaceFn = flat_ground, t0_s: float = 0.0):
        self.params = params
        self.vehicle = params.vehicle
        self.mixer = Mixer(params.vehicle)
        self.dt_s = 1.0 / params.physics_rate_hz
        self.substeps = params.substeps
        self.surface_fn = surface_fn
        self.state = state.copy() if state is not None else QuadState()
        self.t_s = t0_s
        self._inertia = params.vehicle.inertia_kgm2
        self._arm = params.vehicle.arm_length_m
        self._cd = params.vehicle.force_to_torque_m
        surface = surface_fn(t0_s, self.state.p_W_m)
        self.on_surface: str | None = surface.name if self.state.p_W_m[2] <= surface.height_m + 1e-6 else None
        if self.on_surface:
            self.state.p_W_m[2] = surface.height_m
        self.contacts: list[ContactEvent] = []
        self.crash: ContactEvent | None = None

    # -- dynamics ---------------------------------------------------------------
    def _wrench_B(self, forces_n: np.ndarray) -> tuple[float, np.ndarray]:
        f1, f2, f3, f4 = forces_n
        thrust = f1 + f2 + f3 + f4
        torque = np.array([
            self._arm * (f2 - f4),
            self._arm * (f3 - f1),
            self._cd * (-f1 + f2 - f3 + f4),
        ])
        return thrust, torque

    def _derivative(self, x: np.ndarray, force_cmd_n: np.ndarray, dist: Disturbance) -> np.ndarray:
        v = x[3:6]
        q = x[6:10]
        w = x[10:13]
        forces = x[13:17]
        thrust, torque = self._wrench_B(forces)
        r_wb = rotation_from_quat(q)
        accel = (r_wb[:, 2] * thrust / self.vehicle.mass_kg
                 - self.params.linear_drag_per_s * (v - dist.wind_W_mps))
        accel[2] += -GRAVITY_MPS2 + dist.accel_z_mps2
        jw = self._inertia * w
        w_dot = (torque - np.cross(w, jw)) / self._inertia + dist.ang_accel_B_radps2
        q_dot = 0.5 * quat_multiply(q, np.array([w[0], w[1], w[2], 0.0]))
        forces_dot = (force_cmd_n - forces) / self.params.motor_time_constant_s
        return np.concatenate((v, accel, q_dot, w_dot, forces_dot))

    def _rk4(self, x: np.ndarray, force_cmd_n: np.ndarray, dist: Disturbance) -> np.ndarray:
        h = self.dt_s
        k1 = self._derivative(x, force_cmd_n, dist)
        k2 = self._derivative(x + 0.5 * h * k1, force_cmd_n, dist)
        k3 = self._derivative(x + 0.5 * h * k2, force_cmd_n, dist)
        k4 = self._derivative(x + h * k3, force_cmd_n, dist)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[6:10] /= np.linalg.norm(x[6:10])
        return x

    # -- public -----------------------------------------------------------------
    def motor_commands(self, u: np.ndarray) -> np.ndarray:
        """Rotor force commands for wrench u (eq. (1) inverse, with saturation)."""
        return self.mixer.allocate(np.asarray(u, dtype=float)).motor_forces_n

    def step(self, u: np.ndarray, dist: Disturbance | None = None) -> QuadState:
        """Advance one control period with wrench u = [u1 N, u2, u3, u4 N m] held."""
        dist = dist or Disturbance()
        force_cmd = self.motor_commands(u)
        s = self.state
        if self.crash is not None:
            self.t_s += self.dt_s * self.substeps
            return s
        x = np.concatenate((s.p_W_m, s.v_W_mps, s.q_WB_xyzw, s.w_B_radps, s.motor_forces_n))
        for _ in range(self.substeps):
            t_next = self.t_s + self.dt_s
            if self.on_surface is not None:
                x = self._step_on_surface(x, force_cmd, dist, t_next)
            else:
                x = self._rk4(x, force_cmd, dist)
                self._check_contact(x, t_next)
            self.t_s = t_next
            if self.crash is not None:
                break
        self.state = QuadState(x[0:3].copy(), x[3:6].copy(), x[6:10].copy(),
                               x[10:13].copy(), x[13:17].copy())
        return self.state

    def _step_on_surface(self, x: np.ndarray, force_cmd: np.ndarray, dist: Disturbance,
                         t_next: float) -> np.ndarray:
        # Motors still spin up/down; the body rests on the surface and moves with it.
        h = self.dt_s
        x = x.copy()
        x[13:17] += (force_cmd - x[13:17]) * (1.0 - math.exp(-h / self.params.motor_time_constant_s))
        thrust, _ = self._wrench_B(x[13:17])
        r_wb = rotation_from_quat(x[6:10])
        net_up = r_wb[2, 2] * thrust / self.vehicle.mass_kg - GRAVITY_MPS2 + dist.accel_z_mps2
        surface = self.surface_fn(t_next, x[0:3])
        if net_up > 0.0:
            # Lift-off: free flight from the surface's velocity.
            self.on_surface = None
            x[3:6] = surface.velocity_W_mps
            return self._rk4(x, force_cmd, dist)
        x[0:3] = x[0:3] + surface.velocity_W_mps * h
        x[2] = surface.height_m
        x[3:6] = surface.velocity_W_mps
        x[10:13] = np.array([0.0, 0.0, surface.yaw_rate_radps])
        # Yaw follows the surface; roll/pitch stay level on the landing gear.
        yaw = math.atan2(r_wb[1, 0], r_wb[0, 0]) + surface.yaw_rate_radps * h
        x[6:10] = np.array([0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)])
        return x

    def _check_contact(self, x: np.ndarray, t_s: float) -> None:
        surface = self.surface_fn(t_s, x[0:3])
        tilt = tilt_deg(x[6:10])
        if x[2] > surface.height_m:
            if tilt > 90.0 and x[2] < surface.height_m + 1.0:
                self._record(t_s, surface, x, tilt, crashed=True, reason="inverted near the surface")
            return
        vertical_speed = float(x[5] - surface.velocity_W_mps[2])
        crashed, reason = False, ""
        if -vertical_speed > self.params.crash_speed_mps:
            crashed, reason = True, f"touchdown at {-vertical_speed:.2f} m/s"
        elif tilt > self.params.tip_over_tilt_deg:
            crashed, reason = True, f"touchdown tilted {tilt:.1f} deg: tip-over"
        x[2] = surface.height_m
        self._record(t_s, surface, x, tilt, crashed, reason)
        if not crashed:
            self.on_surface = surface.name
            x[3:6] = surface.velocity_W_mps
            x[10:13] = 0.0

    def _record(self, t_s, surface, x, tilt, crashed, reason) -> None:
        event = ContactEvent(t_s, surface.name, x[0:3].copy(), float(x[5]), tilt, crashed, reason)
        self.contacts.append(event)
        if crashed:
            self.crash = event
