"""A stock flight controller's attitude and altitude loops, as they fly our bridge's setpoints (no ROS).

Issue 15, item 6. In the paper the DOB controller runs on the flight controller and commands
all four inputs (u1 thrust, u2..u4 torques). Stock PX4/ArduPilot firmware takes no torques over
MAVLink: our bridge (mavros_bridge) sends SET_ATTITUDE_TARGET with the planner's attitude and

* ``normalized``: the DOB controller's u1 as normalised thrust,
  ``thrust = hover_throttle * u1 / hover_thrust_n``; or
* ``climb_rate`` (ArduCopter's default): a climb rate ``v = k (z_sp - z)`` clamped to
  WPNAV_SPEED_UP / WPNAV_SPEED_DN, for the FCU's own altitude loop; u1 is unused.

The FCU's own attitude controller then makes the torques. This module models that FCU, after
ArduCopter 4.x (AC_AttitudeControl_Multi, AC_PID, AP_MotorsMatrix, AC_PosControl), at its
default 400 Hz loop rate, so the in-process closed loop (``closed_loop``,
``LandingScenario.vehicle_path``) can fly the same landings the vehicle would fly.

Attitude cascade (:class:`FcuAttitudeController`), per step:

1. input shaping (ATC_RATE_FF_ENAB = 1): the attitude *target* moves towards the received
   setpoint with a first-order time constant ATC_INPUT_TC and the acceleration limits
   ATC_ACCEL_R/P/Y_MAX (``input_shaping_angle``); its rate is the feed-forward;
2. attitude error with tilt priority (``thrust_heading_rotation_angles``): the rotation
   that aligns the body thrust axis with the target's, in body x/y, plus the remaining heading
   error about body z, limited to what the yaw loop can use;
3. angle P loop through ``sqrt_controller`` (linear near zero, square root beyond
   accel_max / P^2, never overshooting within one step) -> body-rate target, plus the
   feed-forward (faded out for thrust-vector errors above 30 deg, as ArduCopter does);
4. rate PID per axis (AC_PID): target filter FLTT, error filter FLTE, derivative filter FLTD,
   integrator limited to IMAX and frozen while the motors saturate; gyro low-pass
   INS_GYRO_FILTER;
5. normalised outputs in [-1, 1] -> torques in N m (below); the motor mixer of the vehicle
   (``precland_common.core.vehicle.Mixer``, ArduCopter's priority order) gives the achieved
   wrench and the saturation flags for the integrators.

Gains: ArduCopter's defaults (AC_AttitudeControl_Multi.h, AC_AttitudeControl.cpp):
ATC_ANG_RLL/PIT/YAW_P 4.5; ATC_RAT_RLL/PIT_P 0.135, _I 0.135, _D 0.0036, _IMAX 0.5,
FLTT = FLTD = 20 Hz, FLTE 0 (off); ATC_RAT_YAW_P 0.18, _I 0.018, _D 0, _IMAX 0.5, FLTE 2.5 Hz;
ATC_ACCEL_R/P_MAX 110000 cdeg/s^2, ATC_ACCEL_Y_MAX 27000 cdeg/s^2, ATC_INPUT_TC 0.15 s,
ATC_RATE_*_MAX 0 (no limit), INS_GYRO_FILTER 20 Hz.

Scaling to the paper's vehicle (Table 2): ArduCopter's rate PIDs output a *normalised* motor
command per axis (roll_in, pitch_in, yaw_in in [-1, 1]); AP_MotorsMatrix adds
``roll_in * roll_factor_i`` to motor i's thrust, with the factors normalised to +-0.5
(normalise_rpy_factors), and with thrust linearisation (MOT_THST_EXPO) motor thrust is that
fraction of its maximum F_max. On the '+' frame of eq. (1) only the two side motors have a roll
factor (+-0.5), so roll_in = 1 gives F2 - F4 = F_max and

    tau_roll_max = L F_max = 3.15 N m,  tau_pitch_max = L F_max = 3.15 N m,
    tau_yaw_max = c_d (4 x 0.5 F_max) = 2 c_d F_max = 0.448 N m

(L 0.225 m, F_max 14 N, c_d 0.016 m). A gain K in normalised units is K * tau_max in N m per
(rad/s): the roll P 0.135 becomes 0.425 N m s/rad. Against the inertia the loop gains are what
the defaults give this airframe: roll rate-loop gain P tau_max / I_xx = 24 rad/s, pitch
30 rad/s, yaw 3.6 rad/s (the defaults are ArduCopter's starting point before tuning, not a tune of this
airframe; with the plant's 30 ms rotor lag the P term alone leaves ~60 deg of phase margin at
24 rad/s, less the gyro filter's ~10 deg). The attitude loop closes at ~5 rad/s (a 10 deg step:
90 % in 0.3 s, settled in 0.4 s with the input shaping, on the simulator's plant), against the DOB
controller's 40 rad/s reference and K = 20 /s.

Thrust (:class:`FcuVehiclePath`): the FCU's collective is ``throttle * 4 F_max`` (linearised
motors); its hover throttle MOT_THST_HOVER (learned in flight, MOT_HOVER_LEARN) is
``m g / (4 F_max)``, and the bridge's ``hover_throttle`` is set to it, so in ``normalized`` mode
the collective equals u1 (clamped to the motors). PX4 takes that thrust along the body axis as
is; ArduCopter's GUIDED applies its angle boost to it (set_throttle_out(thrust, true, ...)),
which ``normalized_angle_boost`` models (off by default: u1 already holds the DOB's 1/cos tilt).

Altitude loop for ``climb_rate`` (:class:`FcuAltitudeHold`, AC_PosControl z after ArduCopter
4.x, GUIDED_NOGPS with a climb rate): the climb rate decoded from the thrust field is shaped
with PILOT_ACCEL_Z 2.5 m/s^2 and PSC_JERK_Z 5 m/s^3 and integrated into a position target;
PSC_POSZ_P 1.0 (sqrt_controller) -> velocity target; PSC_VELZ_P 5.0 -> acceleration target;
PSC_ACCZ_P 0.5, _I 1.0, _IMAX 800, FLTE 20 Hz on the error of the IMU's earth-frame vertical
acceleration, in ArduCopter's units (cm/s^2 in, throttle x 1000 out), plus the hover throttle,
then the angle boost 1 / cos(tilt).

The link: the bridge streams at its ``setpoint_rate_hz`` (50 Hz); between two messages the FCU
holds the last one (``stream_rate_hz``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from mavros_bridge.core.commands import climb_rate_thrust, normalized_thrust
from mavros_bridge.core.params import BridgeParams
from precland_common.core.rotations import quat_from_euler, quat_multiply, rotation_from_quat
from precland_common.core.validation import ParameterError, require_non_negative, require_positive
from precland_common.core.vehicle import GRAVITY_MPS2, Mixer, VehicleParams

from precland_bringup.scenario import VEHICLE_PATHS

THRUST_ERROR_ANGLE_RAD = math.radians(30.0)  # AC_ATTITUDE_THRUST_ERROR_ANGLE
# Limits of the angle loop's sqrt_controller acceleration (AC_AttitudeControl.h), rad/s^2.
ACCEL_RP_CONTROLLER_RADPS2 = (math.radians(40.0), math.radians(720.0))
ACCEL_Y_CONTROLLER_RADPS2 = (math.radians(10.0), math.radians(120.0))


def lowpass_alpha(dt_s: float, cutoff_hz: float) -> float:
    """First-order low-pass weight per step (AP calc_lowpass_alpha_dt); 1 (no filter) for cutoff <= 0."""
    if cutoff_hz <= 0.0:
        return 1.0
    rc = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt_s / (dt_s + rc)


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt_s: float) -> float:
    """ArduPilot's sqrt_controller (AP_Math/control.cpp): the rate that closes ``error``.

    Linear (``p * error``) up to accel / p^2, beyond it the rate from which ``second_ord_lim``
    stops exactly at zero error; never more than closes the error within one step.
    """
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error)
    else:
        linear_dist = second_ord_lim / (p * p)
        if abs(error) > linear_dist:
            rate = math.copysign(math.sqrt(2.0 * second_ord_lim * (abs(error) - 0.5 * linear_dist)), error)
        else:
            rate = error * p
    if dt_s > 0.0:
        limit = abs(error) / dt_s
        rate = min(max(rate, -limit), limit)
    return rate


def input_shaping_angle(error: float, input_tc_s: float, accel_max: float, target_rate: float,
                        rate_max: float, dt_s: float) -> float:
    """ArduCopter's input_shaping_angle + input_shaping_ang_vel: the target's next rate (rad/s)."""
    desired = sqrt_controller(error, 1.0 / max(input_tc_s, 0.01), accel_max, dt_s)
    if rate_max > 0.0:
        desired = min(max(desired, -rate_max), rate_max)
    if accel_max > 0.0:
        delta = accel_max * dt_s
        desired = min(max(desired, target_rate - delta), target_rate + delta)
    return desired


def _quat_inverse(q) -> tuple:
    return (-q[0], -q[1], -q[2], q[3])


def _quat_from_rotation_vector(v) -> np.ndarray:
    angle = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if angle < 1e-12:
        return np.array([0.5 * v[0], 0.5 * v[1], 0.5 * v[2], 1.0]) / math.sqrt(1.0 + 0.25 * angle * angle)
    s = math.sin(0.5 * angle) / angle
    return np.array([v[0] * s, v[1] * s, v[2] * s, math.cos(0.5 * angle)])


def _rotation_vector(q) -> tuple:
    """Axis * angle (rad) of a unit quaternion [x, y, z, w], the short way round."""
    x, y, z, w = q
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(n, w) / n
    return (x * k, y * k, z * k)


def _rotate(q, v) -> np.ndarray:
    return rotation_from_quat(np.asarray(q, dtype=float)) @ np.asarray(v, dtype=float)


def thrust_heading_rotation_angles(q_target, q_body) -> tuple[np.ndarray, float]:
    """ArduCopter's tilt-priority attitude error: (body-frame error vector rad, thrust error angle rad).

    x, y: the rotation (in body axes) that turns the body thrust axis onto the target's;
    z: the heading error that remains after it. Works for FLU (thrust +z) as for FRD (-z).
    """
    zb = rotation_from_quat(np.asarray(q_body, dtype=float))[:, 2]
    zt = rotation_from_quat(np.asarray(q_target, dtype=float))[:, 2]
    cross = np.cross(zb, zt)
    dot = min(1.0, max(-1.0, float(zb @ zt)))
    angle = math.acos(dot)
    n = float(np.linalg.norm(cross))
    if n < 1e-9 or angle < 1e-9:
        q_tilt_W = np.array([0.0, 0.0, 0.0, 1.0])
        angle = 0.0
    else:
        q_tilt_W = _quat_from_rotation_vector(cross / n * angle)
    q_body_inv = _quat_inverse(q_body)
    q_tilt_B = quat_multiply(quat_multiply(q_body_inv, q_tilt_W), q_body)
    q_heading = quat_multiply(quat_multiply(_quat_inverse(q_tilt_B), q_body_inv), q_target)
    tilt = _rotation_vector(q_tilt_B)
    heading = _rotation_vector(q_heading)
    return np.array([tilt[0], tilt[1], heading[2]]), angle


@dataclass(frozen=True)
class RatePidGains:
    """One axis of the rate loop (AC_PID), in ArduCopter's normalised units: motor command per rad/s."""

    p: float
    i: float  # per rad (integrated rad/s)
    d: float  # per rad/s^2
    imax: float  # |integrator| limit, normalised motor command
    flt_target_hz: float = 20.0  # FLTT
    flt_error_hz: float = 0.0  # FLTE (0: off)
    flt_d_hz: float = 20.0  # FLTD

    def __post_init__(self):
        for name in ("p", "i", "d", "imax", "flt_target_hz", "flt_error_hz", "flt_d_hz"):
            require_non_negative(name, getattr(self, name))


ROLL_PITCH_RATE_DEFAULT = RatePidGains(p=0.135, i=0.135, d=0.0036, imax=0.5)
YAW_RATE_DEFAULT = RatePidGains(p=0.18, i=0.018, d=0.0, imax=0.5, flt_error_hz=2.5)


@dataclass(frozen=True)
class FcuAttitudeParams:
    """ArduCopter 4.x defaults (module docstring); angles in rad, rates in rad/s."""

    rate_hz: float = 400.0  # SCHED_LOOP_RATE
    angle_p_per_s: tuple = (4.5, 4.5, 4.5)  # ATC_ANG_RLL_P, ATC_ANG_PIT_P, ATC_ANG_YAW_P: (rad/s)/rad
    roll_rate: RatePidGains = ROLL_PITCH_RATE_DEFAULT  # ATC_RAT_RLL_*
    pitch_rate: RatePidGains = ROLL_PITCH_RATE_DEFAULT  # ATC_RAT_PIT_*
    yaw_rate: RatePidGains = YAW_RATE_DEFAULT  # ATC_RAT_YAW_*
    # ATC_ACCEL_R_MAX, _P_MAX 110000 cdeg/s^2, ATC_ACCEL_Y_MAX 27000 cdeg/s^2; 0 disables the limit.
    accel_max_radps2: tuple = (math.radians(1100.0), math.radians(1100.0), math.radians(270.0))
    input_shaping: bool = True  # ATC_RATE_FF_ENAB = 1; False: the setpoint is the target
    input_tc_s: float = 0.15  # ATC_INPUT_TC
    rate_max_radps: tuple = (0.0, 0.0, 0.0)  # ATC_RATE_R_MAX, _P_MAX, _Y_MAX; 0: no limit
    gyro_filter_hz: float = 20.0  # INS_GYRO_FILTER (0: off)

    def __post_init__(self):
        require_positive("rate_hz", self.rate_hz)
        require_non_negative("input_tc_s", self.input_tc_s)
        require_non_negative("gyro_filter_hz", self.gyro_filter_hz)
        for name in ("angle_p_per_s", "accel_max_radps2", "rate_max_radps"):
            values = getattr(self, name)
            if len(values) != 3:
                raise ParameterError(name, f"needs 3 values (roll, pitch, yaw), got {len(values)}")
            for v in values:
                require_non_negative(name, v)


def max_torques_nm(vehicle: VehicleParams) -> np.ndarray:
    """Torque (N m) of a normalised roll/pitch/yaw command of 1 on the '+' frame (module docstring)."""
    f_max = vehicle.motor_force_max_n
    return np.array([vehicle.arm_length_m * f_max, vehicle.arm_length_m * f_max,
                     2.0 * vehicle.force_to_torque_m * f_max])


class _RatePid:
    """AC_PID::update_all for one axis, output in normalised motor units."""

    def __init__(self, gains: RatePidGains, dt_s: float):
        self.g, self.dt = gains, dt_s
        self.a_t = lowpass_alpha(dt_s, gains.flt_target_hz)
        self.a_e = lowpass_alpha(dt_s, gains.flt_error_hz)
        self.a_d = lowpass_alpha(dt_s, gains.flt_d_hz)
        self.reset()

    def reset(self) -> None:
        self.target = self.error = self.derivative = self.integrator = 0.0
        self._fresh = True

    def update(self, target: float, measurement: float, limit: bool) -> float:
        g = self.g
        if self._fresh:
            self._fresh = False
            self.target = target
            self.error = target - measurement
            self.derivative = 0.0
        else:
            last = self.error
            self.target += self.a_t * (target - self.target)
            self.error += self.a_e * ((self.target - measurement) - self.error)
            self.derivative += self.a_d * ((self.error - last) / self.dt - self.derivative)
        # Anti-windup as AC_PID: no growth while the output is limited, shrinking always allowed.
        if g.i > 0.0 and (not limit or self.integrator * self.error < 0.0):
            self.integrator = min(max(self.integrator + self.error * g.i * self.dt, -g.imax), g.imax)
        return g.p * self.error + self.integrator + g.d * self.derivative


class FcuAttitudeController:
    """The FCU's attitude cascade: attitude setpoint + measured attitude/rates -> torques (N m)."""

    def __init__(self, params: FcuAttitudeParams, vehicle: VehicleParams):
        self.params = params
        self.vehicle = vehicle
        self.dt = 1.0 / params.rate_hz
        self.tau_max_nm = max_torques_nm(vehicle)
        self.mixer = Mixer(vehicle)
        self._pids = [_RatePid(g, self.dt) for g in (params.roll_rate, params.pitch_rate, params.yaw_rate)]
        self._a_gyro = lowpass_alpha(self.dt, params.gyro_filter_hz)
        self._rp_accel = min(max(params.accel_max_radps2[0] / 2.0, ACCEL_RP_CONTROLLER_RADPS2[0]),
                             ACCEL_RP_CONTROLLER_RADPS2[1])
        self._pitch_accel = min(max(params.accel_max_radps2[1] / 2.0, ACCEL_RP_CONTROLLER_RADPS2[0]),
                                ACCEL_RP_CONTROLLER_RADPS2[1])
        self._y_accel = min(max(params.accel_max_radps2[2] / 2.0, ACCEL_Y_CONTROLLER_RADPS2[0]),
                            ACCEL_Y_CONTROLLER_RADPS2[1])
        self.reset()

    def reset(self) -> None:
        """Relax the controllers (ArduCopter relax_attitude_controllers on the next update)."""
        for pid in self._pids:
            pid.reset()
        self.q_target = None  # attitude target [x, y, z, w]; starts at the measured attitude
        self.w_target = np.zeros(3)  # target's body rate (feed-forward), rad/s
        self._gyro = None
        self._limit = False  # motors saturated at the last step: integrators frozen
        self.saturated_steps = 0
        self.thrust_error_angle_rad = 0.0

    def update(self, q_sp_xyzw, q_WB_xyzw, w_B_radps, collective_n: float) -> np.ndarray:
        """One 400 Hz step: the achieved wrench [u1 N, u2..u4 N m] after the mixer."""
        p = self.params
        dt = self.dt
        q_body = np.asarray(q_WB_xyzw, dtype=float)
        q_sp = np.asarray(q_sp_xyzw, dtype=float)
        w = np.asarray(w_B_radps, dtype=float)
        self._gyro = w.copy() if self._gyro is None else self._gyro + self._a_gyro * (w - self._gyro)
        if self.q_target is None:
            self.q_target = q_body.copy()
            self.w_target = np.zeros(3)
        # 1. Input shaping: the target follows the setpoint, rate and acceleration limited.
        if p.input_shaping:
            err = _rotation_vector(quat_multiply(_quat_inverse(self.q_target), q_sp))
            self.w_target = np.array([
                input_shaping_angle(err[i], p.input_tc_s, p.accel_max_radps2[i], self.w_target[i],
                                    p.rate_max_radps[i], dt) for i in range(3)])
            q_t = quat_multiply(self.q_target, _quat_from_rotation_vector(self.w_target * dt))
            self.q_target = q_t / np.linalg.norm(q_t)
        else:
            self.q_target = q_sp / np.linalg.norm(q_sp)
            self.w_target = np.zeros(3)
        # 2. Tilt-priority attitude error, heading error limited to what the yaw loop can use.
        att_err, thrust_err = thrust_heading_rotation_angles(self.q_target, q_body)
        self.thrust_error_angle_rad = thrust_err
        kp = p.angle_p_per_s
        if kp[2] > 0.0:
            yaw_lim = ACCEL_Y_CONTROLLER_RADPS2[1] / kp[2]
            att_err[2] = min(max(att_err[2], -yaw_lim), yaw_lim)
        # 3. Angle P loop -> body-rate target, plus the target's rate as feed-forward.
        rate = np.array([sqrt_controller(att_err[0], kp[0], self._rp_accel, dt),
                         sqrt_controller(att_err[1], kp[1], self._pitch_accel, dt),
                         sqrt_controller(att_err[2], kp[2], self._y_accel, dt)])
        for i in range(3):
            if p.rate_max_radps[i] > 0.0:
                rate[i] = min(max(rate[i], -p.rate_max_radps[i]), p.rate_max_radps[i])
        ff = _rotate(quat_multiply(_quat_inverse(q_body), self.q_target), self.w_target)
        if thrust_err > 2.0 * THRUST_ERROR_ANGLE_RAD:
            rate[2] = self._gyro[2]
        elif thrust_err > THRUST_ERROR_ANGLE_RAD:
            scale = 1.0 - (thrust_err - THRUST_ERROR_ANGLE_RAD) / THRUST_ERROR_ANGLE_RAD
            rate += ff
            rate[2] = self._gyro[2] * (1.0 - scale) + rate[2] * scale
        else:
            rate += ff
        self.rate_target_radps = rate
        # 4. Rate PIDs -> normalised commands -> torques; 5. the mixer: achieved wrench, saturation.
        out = np.array([pid.update(rate[i], self._gyro[i], self._limit) for i, pid in enumerate(self._pids)])
        out = np.clip(out, -1.0, 1.0)
        u = np.array([collective_n, *(out * self.tau_max_nm)])
        if not np.all(np.isfinite(u)):  # a non-finite input: relax and command level hover thrust
            self.reset()
            u = np.array([collective_n if math.isfinite(collective_n) else self.vehicle.hover_thrust_n,
                          0.0, 0.0, 0.0])
        alloc = self.mixer.allocate(u)
        self._limit = bool(alloc.saturated or np.any(np.abs(out) >= 1.0))
        self.saturated_steps += int(self._limit)
        return alloc.u_achieved


@dataclass(frozen=True)
class FcuAltitudeParams:
    """ArduCopter 4.x AC_PosControl z defaults, in ArduCopter's units where the gains need them."""

    pos_z_p: float = 1.0  # PSC_POSZ_P, (m/s)/m
    vel_z_p: float = 5.0  # PSC_VELZ_P, (m/s^2)/(m/s) (PSC_VELZ_I 0)
    acc_z_p: float = 0.5  # PSC_ACCZ_P, throttle x 1000 per cm/s^2 (= 0.05 throttle per m/s^2)
    acc_z_i: float = 1.0  # PSC_ACCZ_I, same units per s
    acc_z_imax: float = 800.0  # PSC_ACCZ_IMAX, throttle x 1000
    acc_z_filt_hz: float = 20.0  # PSC_ACCZ_FLTE
    accel_max_mps2: float = 2.5  # PILOT_ACCEL_Z 250 cm/s^2
    jerk_max_mps3: float = 5.0  # PSC_JERK_Z
    angle_boost: bool = True  # set_throttle_out(thr, true, ...): throttle / cos(tilt)

    def __post_init__(self):
        for name in ("pos_z_p", "vel_z_p", "acc_z_p", "acc_z_i", "acc_z_imax", "acc_z_filt_hz"):
            require_non_negative(name, getattr(self, name))
        require_positive("accel_max_mps2", self.accel_max_mps2)
        require_positive("jerk_max_mps3", self.jerk_max_mps3)


def angle_boost(throttle: float, cos_tilt: float) -> float:
    """AP_MotorsMulticopter get_throttle_boosted: throttle / cos(tilt), faded out when inverted."""
    inverted_factor = min(max(10.0 * cos_tilt, 0.0), 1.0)
    return throttle * inverted_factor / min(max(cos_tilt, 0.1), 1.0)


class FcuAltitudeHold:
    """The FCU's vertical loop fed a climb rate: climb rate -> throttle in [0, 1]."""

    def __init__(self, params: FcuAltitudeParams, hover_throttle: float, rate_hz: float):
        self.params = params
        self.hover_throttle = hover_throttle
        self.dt = 1.0 / rate_hz
        self._a_acc = lowpass_alpha(self.dt, params.acc_z_filt_hz)
        self.reset()

    def reset(self) -> None:
        self.z_target = None  # position target (m); starts at the measured altitude
        self.v_target = 0.0  # shaped climb rate (m/s)
        self.a_target = 0.0  # its rate of change (m/s^2)
        self._acc_err = None
        self._integrator = 0.0  # throttle x 1000
        self._limit = False

    def update(self, climb_rate_mps: float, z_m: float, vz_mps: float, accel_z_mps2: float,
               cos_tilt: float) -> float:
        p, dt = self.params, self.dt
        if self.z_target is None:
            self.z_target, self.v_target, self.a_target = z_m, vz_mps, 0.0
        # Shape the commanded climb rate: acceleration towards it limited, its change jerk limited.
        a_want = sqrt_controller(climb_rate_mps - self.v_target, p.jerk_max_mps3 / p.accel_max_mps2,
                                 p.jerk_max_mps3, dt)
        a_want = min(max(a_want, -p.accel_max_mps2), p.accel_max_mps2)
        da = p.jerk_max_mps3 * dt
        self.a_target = min(max(a_want, self.a_target - da), self.a_target + da)
        self.v_target += self.a_target * dt
        self.z_target += self.v_target * dt
        # Position P (sqrt) -> velocity; velocity P -> acceleration; acceleration PI -> throttle.
        v_cmd = self.v_target + sqrt_controller(self.z_target - z_m, p.pos_z_p, p.accel_max_mps2, dt)
        a_cmd = self.a_target + p.vel_z_p * (v_cmd - vz_mps)
        err_cms2 = 100.0 * (a_cmd - accel_z_mps2)
        if self._acc_err is None:
            self._acc_err = err_cms2
        else:
            self._acc_err += self._a_acc * (err_cms2 - self._acc_err)
        if not self._limit or self._integrator * self._acc_err < 0.0:
            self._integrator = min(max(self._integrator + self._acc_err * p.acc_z_i * dt, -p.acc_z_imax),
                                   p.acc_z_imax)
        throttle = (p.acc_z_p * self._acc_err + self._integrator) * 1e-3 + self.hover_throttle
        if p.angle_boost:
            throttle = angle_boost(throttle, cos_tilt)
        self._limit = not 0.0 <= throttle <= 1.0
        return min(max(throttle, 0.0), 1.0)


def bridge_defaults() -> BridgeParams:
    return BridgeParams()


@dataclass(frozen=True)
class FcuPathParams:
    """How the bridge and the FCU carry the commands (the bridge's defaults where it has one)."""

    mode: str = "fcu_normalized"  # one of VEHICLE_PATHS but 'dob'
    stream_rate_hz: float = field(default_factory=lambda: bridge_defaults().setpoint_rate_hz)
    climb_rate_gain_per_s: float = field(default_factory=lambda: bridge_defaults().climb_rate_gain_per_s)
    max_climb_rate_mps: float = field(default_factory=lambda: bridge_defaults().max_climb_rate_mps)
    max_descent_rate_mps: float = field(default_factory=lambda: bridge_defaults().max_descent_rate_mps)
    normalized_angle_boost: bool = False  # True: ArduCopter's GUIDED boosts the normalised thrust too
    attitude: FcuAttitudeParams = field(default_factory=FcuAttitudeParams)
    altitude: FcuAltitudeParams = field(default_factory=FcuAltitudeParams)

    def __post_init__(self):
        if self.mode not in VEHICLE_PATHS[1:]:
            raise ParameterError("mode", f"must be one of {list(VEHICLE_PATHS[1:])}, got {self.mode!r}")
        for name in ("stream_rate_hz", "climb_rate_gain_per_s", "max_climb_rate_mps", "max_descent_rate_mps"):
            require_positive(name, getattr(self, name))


class FcuVehiclePath:
    """Bridge + stock FCU between the DOB controller and the motors (the module docstring).

    ``step`` takes what the in-process loop has at each 400 Hz step (the DOB controller's
    wrench, the planner's setpoint, the FCU's state estimate and IMU) and returns the wrench the
    FCU commands. The DOB wrench is used for its u1 only (``fcu_normalized``) or not at all
    (``fcu_climb_rate``).
    """

    def __init__(self, params: FcuPathParams, vehicle: VehicleParams, dob_hover_thrust_n: float):
        self.params = params
        self.vehicle = vehicle
        self.attitude = FcuAttitudeController(params.attitude, vehicle)
        self.thrust_max_n = 4.0 * vehicle.motor_force_max_n
        self.hover_throttle = vehicle.hover_thrust_n / self.thrust_max_n  # MOT_THST_HOVER, learned
        self.dob_hover_thrust_n = dob_hover_thrust_n  # the bridge's hover_thrust_n: the DOB model's m g
        self.altitude = FcuAltitudeHold(params.altitude, self.hover_throttle, params.attitude.rate_hz)
        self._every = max(1, int(round(params.attitude.rate_hz / params.stream_rate_hz)))
        self._k = 0
        self._msg = None  # the last SET_ATTITUDE_TARGET: (q_sp_xyzw, thrust field in [0, 1])

    def _bridge_message(self, u1_n: float, sp_xi, z_m: float) -> tuple:
        """What the bridge sends (mavros_bridge.core.commands): the attitude and the thrust field."""
        z_sp, roll, pitch, yaw = (float(v) for v in sp_xi)
        q = quat_from_euler(roll, pitch, yaw)
        p = self.params
        if p.mode == "fcu_normalized":
            thrust = normalized_thrust(u1_n, self.dob_hover_thrust_n, self.hover_throttle)
        else:
            thrust = climb_rate_thrust(z_sp, z_m, p.climb_rate_gain_per_s, p.max_climb_rate_mps,
                                       p.max_descent_rate_mps)
        return q, thrust

    def _climb_rate(self, thrust: float) -> float:
        """ArduCopter's decoding of the thrust field in climb-rate mode (m/s, up positive)."""
        p = self.params
        v = 2.0 * (thrust - 0.5)
        return v * (p.max_climb_rate_mps if v >= 0.0 else p.max_descent_rate_mps)

    def step(self, u_dob, sp_xi, q_WB_xyzw, w_B_radps, p_W_m, v_W_mps, accel_z_W_mps2: float) -> np.ndarray:
        if sp_xi is None:  # nothing streamed yet: motors idle, as the DOB supervisor's idle mode
            self.attitude.reset()
            self.altitude.reset()
            self._msg = None
            self._k = 0
            return np.zeros(4)
        z = float(p_W_m[2])
        if self._msg is None or self._k % self._every == 0:
            self._msg = self._bridge_message(float(u_dob[0]), sp_xi, z)
        self._k += 1
        q_sp, thrust = self._msg
        cos_tilt = float(rotation_from_quat(np.asarray(q_WB_xyzw, dtype=float))[2, 2])
        if self.params.mode == "fcu_normalized":
            throttle = angle_boost(thrust, cos_tilt) if self.params.normalized_angle_boost else thrust
        else:
            throttle = self.altitude.update(self._climb_rate(thrust), z, float(v_W_mps[2]), accel_z_W_mps2,
                                            cos_tilt)
        collective = min(max(throttle, 0.0), 1.0) * self.thrust_max_n
        return self.attitude.update(q_sp, q_WB_xyzw, w_B_radps, collective)


def vertical_accel_W(q_WB_xyzw, specific_force_B_mps2) -> float:
    """Earth-frame vertical acceleration (m/s^2, up) from an accelerometer's specific force."""
    return float(_rotate(q_WB_xyzw, specific_force_B_mps2)[2]) - GRAVITY_MPS2
