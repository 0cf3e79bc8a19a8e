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
  the eq. (28) altitude disturbance d_z (an acceleration, as the paper applies it);
* near a surface the rotors deliver more thrust (ground effect, ``ground_effect``,
  off by default): every rotor force times the Cheeseman-Bennett ratio
  T_IGE / T_OGE = 1 / (1 - (R / 4z)^2) (Cheeseman & Bennett 1955, ARC R&M 3021), z the
  height of the rotor plane (body origin + ``rotor_plane_height_m`` along body z) above
  the surface under the vehicle (the ground or the platform top), R ``rotor_radius_m``.
  The formula is an image-rotor (far-field) result that diverges at z = R/4; it is held
  at its z/R = 0.5 value (4/3) below that, and taken as 1 above z/R = 4 (where it is
  1.004). It is the single-rotor model: Sanchez-Cuevas et al. (2017, Int. J. Aerospace
  Eng., doi:10.1155/2017/1823056) measured that a multirotor's ground effect is not the
  single rotor's (the rotors' flows interact); their multirotor model is not used. The
  controller is not told: its disturbance observer meets it as a disturbance.

The wrench command (u1..u4, what /quad/wrench_cmd carries) is turned into
rotor commands with the same eq. (1) mixer a flight controller would run.

Integration: classical RK4 with a fixed step; ``physics_rate_hz`` must be a
whole multiple of ``control_rate_hz`` (checked at construction), and
:meth:`step` advances one control period in that many substeps with the
command held (zero-order hold), as a flight controller's output would be.
The rotor lag is integrated exactly (with the command held, each rotor force
is F(s) = F_cmd + (F0 - F_cmd) exp(-s / tau)), so RK4 evaluates the wrench
at its stage times from that closed form instead of carrying four more states.
The inner loop is plain-float Python: numpy's per-call overhead on 3-vectors
costs more than the arithmetic itself (see the README's benchmark).

Ground contact is kinematic: below the support surface the vehicle rests on
it (no penetration, no bounce) and moves with the surface's point velocity
(a moving, turning, pitching or vibrating platform carries it; it stays level
on its gear); it lifts off when the net vertical force is upward. Touchdown
records the vertical speed relative to the surface and the tilt relative to
the surface's normal (a tilted platform top's, ``Surface.normal_W``); a touchdown
faster than ``crash_speed_mps`` or more tilted than ``tip_over_tilt_deg``, a
horizontal slip faster than ``crash_slip_speed_mps`` relative to the surface,
flying into the side of a raised surface (the platform) or being run into by
it while standing beside it, or being inverted in
the air near the ground, is a crash: the plant freezes and reports it instead
of integrating through it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from precland_common.core.validation import (
    ParameterError,
    require_in_range,
    require_non_negative,
    require_positive,
)
from precland_common.core.vehicle import GRAVITY_MPS2, Mixer, VehicleParams, mixing_matrix


@dataclass(frozen=True)
class PlantParams:
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    motor_time_constant_s: float = 0.03  # rotor spin-up lag, typical 20-50 ms
    linear_drag_per_s: float = 0.1  # a_drag = -k (v - v_wind)
    # One RK4 step per 400 Hz control step: with the rotor lag in closed form and the
    # command held, 400 Hz is within 1e-5 m of 1600 Hz after 1 s of aggressive flight
    # (test_rk4_substeps_converge) at half the cost of 800 Hz.
    physics_rate_hz: float = 400.0
    control_rate_hz: float = 400.0
    crash_speed_mps: float = 3.0  # vertical touchdown speed above which gear fails
    tip_over_tilt_deg: float = 35.0
    crash_slip_speed_mps: float = 2.5  # horizontal speed relative to the surface at touchdown
    side_impact_depth_m: float = 0.03  # below a raised surface's top by more than this = hit its side
    # The rotors as they are, not as the controller models them (issue 13; 1, 0, 0 = exactly the
    # commanded force): delivered = thrust_gain (1 - battery_sag_per_min t / 60 s) F_max g(F_cmd / F_max),
    # g(c) = (1 - thrust_expo) c + thrust_expo c^2 (thrust ~ rotor speed squared through an ESC that is
    # not linear in speed; ArduCopter's MOT_THST_EXPO linearises this with a model of its own).
    thrust_gain: float = 1.0
    thrust_expo: float = 0.0
    battery_sag_per_min: float = 0.0  # fractional thrust lost per minute at a fixed command
    # Ground effect (issue 13): rotor forces times 1 + ground_effect (T_IGE / T_OGE - 1), the
    # Cheeseman-Bennett ratio (ground_effect_ratio); 0 = off, 1 = the model.
    ground_effect: float = 0.0
    rotor_radius_m: float = 0.127  # 10-inch propellers (Table 2 names none; usual on a 450-class frame)
    rotor_plane_height_m: float = 0.15  # rotor plane above the body origin (the landing gear's feet)

    def __post_init__(self):
        for name in ("motor_time_constant_s", "physics_rate_hz", "control_rate_hz",
                     "crash_speed_mps", "tip_over_tilt_deg", "crash_slip_speed_mps",
                     "side_impact_depth_m"):
            require_positive(name, getattr(self, name))
        require_non_negative("linear_drag_per_s", self.linear_drag_per_s)
        require_positive("thrust_gain", self.thrust_gain)
        if not -0.5 <= self.thrust_expo <= 0.5:
            raise ParameterError("thrust_expo", f"must be within [-0.5, 0.5], got {self.thrust_expo!r}")
        if not 0.0 <= self.battery_sag_per_min <= 0.5:
            raise ParameterError("battery_sag_per_min",
                                 f"must be within [0, 0.5], got {self.battery_sag_per_min!r}")
        require_in_range("ground_effect", self.ground_effect, 0.0, 2.0)
        require_positive("rotor_radius_m", self.rotor_radius_m)
        # '+' layout: neighbouring rotors are sqrt(2) L apart
        if self.rotor_radius_m > self.vehicle.arm_length_m / math.sqrt(2.0):
            raise ParameterError("rotor_radius_m",
                                 f"{self.rotor_radius_m} m: neighbouring propellers would overlap "
                                 f"(arm length {self.vehicle.arm_length_m} m)")
        require_in_range("rotor_plane_height_m", self.rotor_plane_height_m, 0.0, 0.5)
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

    def copy(self) -> QuadState:
        return QuadState(self.p_W_m.copy(), self.v_W_mps.copy(), self.q_WB_xyzw.copy(),
                         self.w_B_radps.copy(), self.motor_forces_n.copy())


@dataclass(frozen=True)
class Disturbance:
    """External inputs over one control step (held constant within it)."""

    accel_z_mps2: float = 0.0  # d1 of eq. (28), world z
    ang_accel_B_radps2: np.ndarray = field(default_factory=lambda: np.zeros(3))  # d2..d4
    wind_W_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))


_NO_DISTURBANCE = Disturbance()


UP_W = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Surface:
    """What the vehicle can stand on under its current position.

    ``velocity_W_mps`` is the velocity of the surface point under the vehicle
    (for a turning platform: v_ref + yaw_rate x r; a pitching or vibrating one
    adds its vertical speed there), ``yaw_rate_radps`` its rotation rate about
    world z, ``normal_W`` its upward unit normal (a tilted platform's).
    """

    height_m: float = 0.0
    velocity_W_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rate_radps: float = 0.0
    name: str = "ground"
    normal_W: tuple[float, float, float] = UP_W


@dataclass(frozen=True)
class Plane:
    """A flat top: a point on it and its upward unit normal, world frame."""

    point_W_m: tuple[float, float, float]
    normal_W: tuple[float, float, float] = UP_W

    def height_at(self, x_m: float, y_m: float) -> float:
        """z of the plane above the world point (x, y)."""
        (cx, cy, cz), (nx, ny, nz) = self.point_W_m, self.normal_W
        return cz - (nx * (x_m - cx) + ny * (y_m - cy)) / nz

    def distance_along(self, p_W_m, d_W) -> float:
        """t with p + t d on the plane (d not parallel to it)."""
        (cx, cy, cz), (nx, ny, nz) = self.point_W_m, self.normal_W
        return (nx * (cx - p_W_m[0]) + ny * (cy - p_W_m[1]) + nz * (cz - p_W_m[2])) / (
            nx * d_W[0] + ny * d_W[1] + nz * d_W[2])


@dataclass
class ContactEvent:
    t_s: float
    surface: str
    p_W_m: np.ndarray
    vertical_speed_mps: float  # vehicle minus surface, world z (negative = descending)
    tilt_deg: float
    crashed: bool
    reason: str = ""
    v_W_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))  # vehicle velocity at contact
    yaw_rad: float = 0.0


# Where ground_effect_ratio holds its value (below) and ends (above), in rotor radii.
GROUND_EFFECT_MIN_Z_OVER_R = 0.5
GROUND_EFFECT_MAX_Z_OVER_R = 4.0


def ground_effect_ratio(z_m: float, rotor_radius_m: float, gain: float = 1.0) -> float:
    """T_IGE / T_OGE of a rotor whose plane is z_m above a surface (Cheeseman & Bennett 1955).

    1 / (1 - (R / 4 z)^2) for R/2 <= z < 4 R; held at the z = R/2 value (4/3) closer (the
    image-rotor formula diverges at z = R/4 and does not describe a rotor that close), 1 from
    4 R up (1.004 there: 0.1 N on a 26 N hover). ``gain`` scales the increase (0: none).
    """
    z_over_r = z_m / rotor_radius_m
    if z_over_r >= GROUND_EFFECT_MAX_Z_OVER_R:
        return 1.0
    q = 0.25 / max(z_over_r, GROUND_EFFECT_MIN_Z_OVER_R)
    return 1.0 + gain * (1.0 / (1.0 - q * q) - 1.0)


def tilt_deg(q_WB_xyzw: np.ndarray) -> float:
    """Angle between body z and world z."""
    x, y, _, _ = q_WB_xyzw
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))


SurfaceFn = Callable[[float, np.ndarray], Surface]

_GROUND = Surface()


def flat_ground(_t_s: float, _p_W_m: np.ndarray) -> Surface:
    return _GROUND


# A surface function may say how high its surfaces reach (an attribute
# ``max_height_m`` on it or on its object); the plant then skips querying it
# while clearly above.
flat_ground.max_height_m = 0.0

_QUERY_MARGIN_M = 1.0  # query the surface below max_height_m + this (also the "near the ground" band)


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
        # ``max_height_m`` on the function, or on the object a bound method belongs to (Rover.surface)
        ceiling = getattr(surface_fn, "max_height_m", None)
        if ceiling is None:
            ceiling = getattr(getattr(surface_fn, "__self__", None), "max_height_m", math.inf)
        self._query_above_m = ceiling + _QUERY_MARGIN_M
        self.t_s = t0_s
        v = params.vehicle
        self._m = v.mass_kg
        self._jx, self._jy, self._jz = v.inertia_x_kgm2, v.inertia_y_kgm2, v.inertia_z_kgm2
        self._arm = v.arm_length_m
        self._cd = v.force_to_torque_m
        self._inv_m = 1.0 / v.mass_kg
        jx, jy, jz = self._jx, self._jy, self._jz
        self._euler_consts = (1.0 / jx, 1.0 / jy, 1.0 / jz, (jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz)
        self._f_lo, self._f_hi = v.motor_force_min_n, v.motor_force_max_n
        # Rows of M^-1 (eq. (1) inverse) as float tuples for the unsaturated fast path.
        m_inv = np.linalg.inv(mixing_matrix(v.arm_length_m, v.force_to_torque_m))
        self._m_inv_rows = tuple(tuple(float(c) for c in row) for row in m_inv)
        tau = params.motor_time_constant_s
        self._decay_half = math.exp(-0.5 * self.dt_s / tau)
        self._decay_full = math.exp(-self.dt_s / tau)
        self._last_u: tuple | None = None
        self._last_cmd: tuple = (0.0, 0.0, 0.0, 0.0)
        rotors = (params.thrust_gain, params.thrust_expo, params.battery_sag_per_min)
        self._exact_rotors = rotors == (1.0, 0.0, 0.0)  # the default: commanded force, bit-identical
        self._ground_effect = params.ground_effect > 0.0
        # The last surface _check_contact saw, (t_s, position, Surface): the next substep's ground
        # effect reuses it when it starts there.
        # With rotor_radius_m <= L / sqrt(2) and rotor_plane_height_m >= 0 the ratio is 1 above
        # 4 R = 0.64 m at most, inside the query band, so the band's skip never cuts it short.
        self._last_surface: tuple[float, tuple, Surface] | None = None
        self._x: list[float] = [0.0] * 13
        self._f: list[float] = [0.0] * 4
        self._state_cache: QuadState | None = None
        self.state = state.copy() if state is not None else QuadState()
        self.contacts: list[ContactEvent] = []
        self.crash: ContactEvent | None = None
        self.last_accel_W_mps2 = np.array([0.0, 0.0, 0.0])  # mean over the last step (for the IMU)
        surface = surface_fn(t0_s, self.state.p_W_m)
        self.on_surface: str | None = surface.name if self._x[2] <= surface.height_m + 1e-6 else None
        if self.on_surface:
            self._x[2] = surface.height_m
            self._state_cache = None

    # -- state ------------------------------------------------------------------
    @property
    def state(self) -> QuadState:
        if self._state_cache is None:
            x = self._x
            self._state_cache = QuadState(np.array(x[0:3]), np.array(x[3:6]), np.array(x[6:10]),
                                          np.array(x[10:13]), np.array(self._f))
        return self._state_cache

    @state.setter
    def state(self, s: QuadState) -> None:
        q = [float(c) for c in s.q_WB_xyzw]
        n = math.sqrt(sum(c * c for c in q))
        if not n > 0.0:
            raise ValueError("q_WB_xyzw must be a non-zero quaternion")
        self._x = ([float(c) for c in s.p_W_m] + [float(c) for c in s.v_W_mps]
                   + [c / n for c in q] + [float(c) for c in s.w_B_radps])
        self._f = [float(c) for c in s.motor_forces_n]
        self._state_cache = None

    # -- dynamics ---------------------------------------------------------------
    def _rk4(self, x, f0, fc, d, ge=1.0):
        """One RK4 substep of the 13-state x; returns (x_next, motor forces at its end).

        Hand-unrolled on plain floats: the derivative does not depend on the
        position, so only v, q, w go through the stages and p is integrated
        from the stage velocities. Euler's equations are written as
        w_dot_x = tau_x / J_x + (J_y - J_z) / J_x w_y w_z + d2 (and cyclic).
        ``ge``: the ground-effect ratio, held over the substep, on every rotor force.
        """
        h = self.dt_s
        hh = 0.5 * h
        eh, ef = self._decay_half, self._decay_full
        dz, d2, d3, d4, wnx, wny, wnz, kd = d
        inv_m = self._inv_m
        ijx, ijy, ijz, cx, cy, cz = self._euler_consts
        gz = dz - GRAVITY_MPS2
        arm, cd = self._arm, self._cd
        f1, f2, f3, f4 = f0
        c1, c2, c3, c4 = fc
        # body wrench at the stage times, from the closed-form rotor lag
        t0, tc = f1 + f2 + f3 + f4, c1 + c2 + c3 + c4
        x0, xc = arm * (f2 - f4), arm * (c2 - c4)
        y0, yc = arm * (f3 - f1), arm * (c3 - c1)
        z0, zc = cd * (-f1 + f2 - f3 + f4), cd * (-c1 + c2 - c3 + c4)
        if ge != 1.0:
            t0, tc, x0, xc, y0, yc, z0, zc = (ge * w for w in (t0, tc, x0, xc, y0, yc, z0, zc))
        th, xh, yh, zh = tc + (t0 - tc) * eh, xc + (x0 - xc) * eh, yc + (y0 - yc) * eh, zc + (z0 - zc) * eh
        te, xe, ye, ze = tc + (t0 - tc) * ef, xc + (x0 - xc) * ef, yc + (y0 - yc) * ef, zc + (z0 - zc) * ef

        def deriv(vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, thrust, tx, ty, tz):
            a = thrust * inv_m
            return (2.0 * (qx * qz + qy * qw) * a - kd * (vx - wnx),
                    2.0 * (qy * qz - qx * qw) * a - kd * (vy - wny),
                    (1.0 - 2.0 * (qx * qx + qy * qy)) * a - kd * (vz - wnz) + gz,
                    0.5 * (qw * wx + qy * wz - qz * wy),
                    0.5 * (qw * wy - qx * wz + qz * wx),
                    0.5 * (qw * wz + qx * wy - qy * wx),
                    -0.5 * (qx * wx + qy * wy + qz * wz),
                    tx * ijx + cx * wy * wz + d2,
                    ty * ijy + cy * wz * wx + d3,
                    tz * ijz + cz * wx * wy + d4)

        px, py, pz, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz = x
        a1, b1, c1_, d1, e1, g1, i1, j1, k1, l1 = deriv(
            vx, vy, vz, qx, qy, qz, qw, wx, wy, wz, t0, x0, y0, z0)
        vx2, vy2, vz2 = vx + hh * a1, vy + hh * b1, vz + hh * c1_
        a2, b2, c2_, d2_, e2, g2, i2, j2, k2, l2 = deriv(
            vx2, vy2, vz2, qx + hh * d1, qy + hh * e1, qz + hh * g1, qw + hh * i1,
            wx + hh * j1, wy + hh * k1, wz + hh * l1, th, xh, yh, zh)
        vx3, vy3, vz3 = vx + hh * a2, vy + hh * b2, vz + hh * c2_
        a3, b3, c3_, d3_, e3, g3, i3, j3, k3, l3 = deriv(
            vx3, vy3, vz3, qx + hh * d2_, qy + hh * e2, qz + hh * g2, qw + hh * i2,
            wx + hh * j2, wy + hh * k2, wz + hh * l2, th, xh, yh, zh)
        vx4, vy4, vz4 = vx + h * a3, vy + h * b3, vz + h * c3_
        a4, b4, c4_, d4_, e4, g4, i4, j4, k4, l4 = deriv(
            vx4, vy4, vz4, qx + h * d3_, qy + h * e3, qz + h * g3, qw + h * i3,
            wx + h * j3, wy + h * k3, wz + h * l3, te, xe, ye, ze)
        h6 = h / 6.0
        qx = qx + h6 * (d1 + 2.0 * (d2_ + d3_) + d4_)
        qy = qy + h6 * (e1 + 2.0 * (e2 + e3) + e4)
        qz = qz + h6 * (g1 + 2.0 * (g2 + g3) + g4)
        qw = qw + h6 * (i1 + 2.0 * (i2 + i3) + i4)
        n = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        xn = [px + h6 * (vx + 2.0 * (vx2 + vx3) + vx4),
              py + h6 * (vy + 2.0 * (vy2 + vy3) + vy4),
              pz + h6 * (vz + 2.0 * (vz2 + vz3) + vz4),
              vx + h6 * (a1 + 2.0 * (a2 + a3) + a4),
              vy + h6 * (b1 + 2.0 * (b2 + b3) + b4),
              vz + h6 * (c1_ + 2.0 * (c2_ + c3_) + c4_),
              qx * n, qy * n, qz * n, qw * n,
              wx + h6 * (j1 + 2.0 * (j2 + j3) + j4),
              wy + h6 * (k1 + 2.0 * (k2 + k3) + k4),
              wz + h6 * (l1 + 2.0 * (l2 + l3) + l4)]
        return xn, [c1 + (f1 - c1) * ef, c2 + (f2 - c2) * ef, c3 + (f3 - c3) * ef, c4 + (f4 - c4) * ef]

    # -- public -----------------------------------------------------------------
    def motor_commands(self, u: np.ndarray) -> np.ndarray:
        """Rotor force commands for wrench u (eq. (1) inverse, with saturation)."""
        return np.array(self._motor_commands(tuple(float(c) for c in u)))

    def _motor_commands(self, u: tuple) -> tuple:
        if u == self._last_u:
            return self._last_cmd
        lo, hi = self._f_lo - 1e-12, self._f_hi + 1e-12
        forces = tuple(r[0] * u[0] + r[1] * u[1] + r[2] * u[2] + r[3] * u[3] for r in self._m_inv_rows)
        if not all(lo <= f <= hi for f in forces):
            forces = tuple(float(f) for f in self.mixer.allocate(np.array(u)).motor_forces_n)
        self._last_u, self._last_cmd = u, forces
        return forces

    def delivered_forces(self, force_cmd: tuple, t_s: float) -> tuple:
        """The rotor forces the motors settle at for commanded forces (the thrust curve and the
        battery, PlantParams), within [0, F_max]."""
        p = self.params
        f_max = self._f_hi
        scale = p.thrust_gain * max(0.0, 1.0 - p.battery_sag_per_min * t_s / 60.0) * f_max
        e = p.thrust_expo
        out = []
        for f in force_cmd:
            c = min(1.0, max(0.0, f / f_max))
            out.append(min(f_max, scale * ((1.0 - e) * c + e * c * c)))
        return tuple(out)

    def step(self, u: np.ndarray, dist: Disturbance | None = None) -> QuadState:
        """Advance one control period with wrench u = [u1 N, u2, u3, u4 N m] held."""
        u = tuple(float(c) for c in u)
        if len(u) != 4 or not all(math.isfinite(c) for c in u):
            raise ValueError(f"wrench u must be 4 finite numbers, got {u}")
        dist = dist or _NO_DISTURBANCE
        force_cmd = self._motor_commands(u)
        if not self._exact_rotors:
            force_cmd = self.delivered_forces(force_cmd, self.t_s)
        if self.crash is not None:
            self.t_s += self.dt_s * self.substeps
            self.last_accel_W_mps2 = np.zeros(3)
            return self.state
        wind = dist.wind_W_mps
        aa = dist.ang_accel_B_radps2
        d = (float(dist.accel_z_mps2), float(aa[0]), float(aa[1]), float(aa[2]),
             float(wind[0]), float(wind[1]), float(wind[2]), self.params.linear_drag_per_s)
        x, f = self._x, self._f
        v_before = (x[3], x[4], x[5])
        t_start = self.t_s
        for _ in range(self.substeps):
            t_next = self.t_s + self.dt_s
            if self.on_surface is not None:
                x, f = self._step_on_surface(x, f, force_cmd, d, t_next)
            else:
                ge = self._ground_effect_in_flight(x) if self._ground_effect else 1.0
                x, f = self._rk4(x, f, force_cmd, d, ge)
                if x[2] < self._query_above_m:
                    self._check_contact(x, t_next)
            self.t_s = t_next
            if self.crash is not None:
                break
        elapsed = self.t_s - t_start
        self.last_accel_W_mps2 = np.array([(x[3] - v_before[0]) / elapsed, (x[4] - v_before[1]) / elapsed,
                                           (x[5] - v_before[2]) / elapsed])
        self._x, self._f = x, f
        self._state_cache = None
        return self.state

    def ground_effect_ratio_at(self, x, surface: Surface) -> float:
        """The ground-effect ratio of state x (13 floats) over ``surface`` (1 with ground_effect 0)."""
        p = self.params
        if not self._ground_effect:
            return 1.0
        qx, qy = x[6], x[7]
        rotor_z = x[2] + p.rotor_plane_height_m * (1.0 - 2.0 * (qx * qx + qy * qy)) - surface.height_m
        return ground_effect_ratio(rotor_z, p.rotor_radius_m, p.ground_effect)

    def _ground_effect_in_flight(self, x) -> float:
        if x[2] >= self._query_above_m:
            return 1.0
        seen, p = self._last_surface, (x[0], x[1], x[2])
        surface = (seen[2] if seen is not None and seen[0] == self.t_s and seen[1] == p
                   else self.surface_fn(self.t_s, np.array(p)))
        return self.ground_effect_ratio_at(x, surface)

    def _step_on_surface(self, x, f, force_cmd, d, t_next):
        # Motors still spin up/down; the body rests on the surface and moves with it.
        h = self.dt_s
        ef = self._decay_full
        f_next = [c + (a - c) * ef for a, c in zip(f, force_cmd)]
        surface = self.surface_fn(t_next, np.array(x[0:3]))
        ge = self.ground_effect_ratio_at(x, surface)
        thrust = (f_next[0] + f_next[1] + f_next[2] + f_next[3]) * ge
        qx, qy, qz, qw = x[6:10]
        net_up = (1.0 - 2.0 * (qx * qx + qy * qy)) * thrust / self._m - GRAVITY_MPS2 + d[0]
        sv = surface.velocity_W_mps
        if surface.height_m - x[2] > self.params.side_impact_depth_m:
            # A raised surface (the platform) moved under a vehicle standing beside it.
            self._record(t_next, surface, x, 0.0, True, f"struck by the side of the {surface.name}")
            return x, f_next
        if net_up > 0.0:
            # Lift-off: free flight from the surface's velocity.
            self.on_surface = None
            x = list(x)
            x[3], x[4], x[5] = float(sv[0]), float(sv[1]), float(sv[2])
            return self._rk4(x, f, force_cmd, d, ge)
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        yaw += surface.yaw_rate_radps * h
        dx, dy = float(sv[0]) * h, float(sv[1]) * h
        # The surface was sampled where the vehicle was; it rests where it is now. On a tilted top
        # the height differs by the slope times the step (1.2 mm at 10 m/s on a 3 deg top: enough
        # for the lidar to look through the top to the ground, issue 17).
        nx, ny, nz = surface.normal_W
        x = [x[0] + dx, x[1] + dy, surface.height_m - (nx * dx + ny * dy) / nz,
             float(sv[0]), float(sv[1]), float(sv[2]),
             # Yaw follows the surface; roll/pitch stay level on the landing gear.
             0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw),
             0.0, 0.0, surface.yaw_rate_radps]
        return x, f_next

    def _check_contact(self, x, t_s: float) -> None:
        p = np.array(x[0:3])
        surface = self.surface_fn(t_s, p)
        self._last_surface = (t_s, (x[0], x[1], x[2]), surface)
        qx, qy, qz, qw = x[6:10]
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy)))))
        if x[2] > surface.height_m:
            if tilt > 90.0 and x[2] < surface.height_m + _QUERY_MARGIN_M:
                self._record(t_s, surface, x, tilt, crashed=True, reason="inverted near the surface")
            return
        if surface.normal_W != UP_W:  # a tilted top: the gear meets it at the angle between the normals
            nx, ny, nz = surface.normal_W
            cos_tilt = (2.0 * (qx * qz + qy * qw) * nx + 2.0 * (qy * qz - qx * qw) * ny
                        + (1.0 - 2.0 * (qx * qx + qy * qy)) * nz)
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))
        sv = surface.velocity_W_mps
        vertical_speed = float(x[5] - sv[2])
        slip = math.hypot(x[3] - sv[0], x[4] - sv[1])
        depth = surface.height_m - x[2]
        crashed, reason = False, ""
        if depth > self.params.side_impact_depth_m + max(0.0, -vertical_speed) * self.dt_s:
            crashed, reason = True, f"hit the side of the {surface.name} ({depth:.2f} m below its top)"
        elif -vertical_speed > self.params.crash_speed_mps:
            crashed, reason = True, f"touchdown at {-vertical_speed:.2f} m/s"
        elif tilt > self.params.tip_over_tilt_deg:
            crashed, reason = True, f"touchdown tilted {tilt:.1f} deg: tip-over"
        elif slip > self.params.crash_slip_speed_mps:
            crashed = True
            reason = f"touchdown sliding at {slip:.2f} m/s relative to the {surface.name}: tip-over"
        if not crashed:
            x[2] = surface.height_m
        self._record(t_s, surface, x, tilt, crashed, reason, vertical_speed)
        if not crashed:
            self.on_surface = surface.name
            x[3], x[4], x[5] = float(sv[0]), float(sv[1]), float(sv[2])
            x[10] = x[11] = 0.0
            x[12] = surface.yaw_rate_radps

    def _record(self, t_s, surface, x, tilt, crashed, reason, vertical_speed=None) -> None:
        qx, qy, qz, qw = x[6:10]
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        if vertical_speed is None:
            vertical_speed = float(x[5] - surface.velocity_W_mps[2])
        event = ContactEvent(t_s, surface.name, np.array(x[0:3]), vertical_speed, tilt, crashed,
                             reason, np.array(x[3:6]), yaw)
        self.contacts.append(event)
        if crashed:
            self.crash = event
