"""Kalman filter of the landing target relative to the vehicle (no ROS).

State (ENU axes, vehicle-centred), 12 numbers:

    x = [p_rel (3) m, v_rel (3) m/s, a_T (3) m/s^2, b_a (3) m/s^2]

with p_rel = p_target - p_vehicle, v_rel = v_target - v_vehicle (true), a_T the
target's own acceleration and b_a the error of the vehicle acceleration the IMU
gives in world axes (a_imu = a_true + b_a: accelerometer bias and attitude error
times g).

Process model over dt. The vehicle's motion is a known input, (dp_V, dv_V): its
velocity change dv_V and its displacement beyond constant velocity dp_V =
p_V(t1) - p_V(t0) - v_V(t0) dt, integrated from the IMU (the specific force
rotated to world axes plus gravity), or, where no IMU covers the interval, from
the odometry's velocity:

    p_rel' = p_rel + v_rel dt + a_T dt^2 / 2 - dp_V + [imu] b_a dt^2 / 2
    v_rel' = v_rel + a_T dt - dv_V + [imu] b_a dt
    a_T'   = Phi_a a_T + w_a                                 (manoeuvre model, below)
    b_a'   = phi_c b_a + w_c,   phi_c = exp(-dt / tau_c)    (first-order Gauss-Markov)

    var(w_c) = sigma_c^2 (1 - phi_c^2)  per axis,

plus the error of the input itself as white noise on (p_rel, v_rel) with density
q per axis: the accelerometer's white noise (IMU), or, from odometry, the change
of its correlated velocity error over dt (q = 2 sigma_b^2 (1 - phi_b) / dt);
Q_vv = q dt, Q_pv = q dt^2 / 2, Q_pp = q dt^3 / 3.

The manoeuvre model. Singer (the paper's rover and every target up to issue 17):
each axis of a_T decays to zero with phi_a = exp(-dt / tau_a), var(w_a) = sigma_a^2
(1 - phi_a^2). A car's acceleration is not isotropic: along its track it brakes or
speeds up for a second, across it holds the centripetal v omega for the whole turn
(3-6 s at 10 m/s). Singer pulls that turn acceleration back to zero between frames,
so a steady turn reads low and a blind second loses ~40 % of it; at 10 m/s the vehicle
fell behind the turn, tilted hard to catch up and looked out of the turn, off the beacon.
With ``turn_time_constant_s`` > 0 and the target faster than ``turn_min_speed_mps``, the
horizontal a_T is split in the frame of the target's velocity v_T (u along, n = z x u
across): along, Singer with (sigma_a, tau_a); across, Singer with (sigma_n, tau_n), so
the centripetal part persists like a turn does, and turns with the velocity: rotated
by omega dt, omega = (u x a_T)_z / |v_T|, a coordinated turn of slowly changing rate.
Linear in the state for a given (v_T, a_T), taken from the prior estimate as an extended
Kalman filter takes its linearisation point (the rotation's own Jacobian is left out: at
omega dt <= 0.02 rad per frame it is second order). Slower targets,
and the vertical axis, keep Singer.

Why the IMU. The camera sees the relative position only. When the vehicle's
velocity changes - because its controller follows an odometry velocity whose
error (0.1-0.3 m/s, correlated over seconds) has changed, or a gust - the
odometry says nothing happened, and a filter driven by it learns the new relative
velocity only from the positions, a filter time constant late; and when the
beacon is lost in the last metre it dead-reckons with an odometry error that
keeps wandering (about 4 cm per axis after 0.5 s at 0.2 m/s and 2 s). The
accelerometer sees every real velocity change at once, with an error that
barely moves over a landing: PX4's landing_target_estimator and ArduPilot's
AC_PrecLand also take the vehicle's inertial data as the input. The target's
own velocity is not a state: v_target = v_rel + v_odom carries the odometry's
error, and only the turn rate and the platform heading use it.

Measurement: z = p_rel from the camera ray and plane height, H = [I 0 0 0],
covariance R from :func:`ir_beacon_tracker.core.geometry.measure_relative_position`.
The innovation y = z - H x is gated by its Mahalanobis distance
d^2 = y^T S^-1 y (S = H P H^T + R) against a chi-square quantile (3 dof).

Pure ``predict`` / ``update`` functions (as in filterpy) plus the process
model; the gating, initialisation and reset policy live in the tracker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

N = 12
P_REL, V_REL, A_T, B_A = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
H = np.hstack((np.eye(3), np.zeros((3, N - 3))))


@dataclass(frozen=True)
class ProcessModel:
    """Noise of the target's manoeuvres and of the vehicle-motion input (per axis)."""

    sigma_a_horizontal_mps2: float  # std of the target acceleration (Singer)
    sigma_a_vertical_mps2: float
    tau_a_s: float  # correlation time of the target acceleration
    sigma_b_mps: float  # std of the odometry velocity error (input from odometry)
    tau_b_s: float  # its correlation time
    sigma_c_mps2: float = 0.15  # std of the IMU's world-axes acceleration error b_a
    tau_c_s: float = 30.0  # its correlation time
    accel_noise_mps2_per_sqrt_hz: float = 0.004  # the accelerometer's white noise density
    # Across the target's velocity (a turn's centripetal acceleration), module docstring; 0 = off.
    turn_accel_sigma_mps2: float = 0.0
    turn_time_constant_s: float = 0.0
    turn_min_speed_mps: float = 0.3

    def sigma_a(self) -> np.ndarray:
        """Initial std of a_T per axis: the larger of the along- and across-track figures
        horizontally (the target's direction is not known yet)."""
        h, v = self.sigma_a_horizontal_mps2, self.sigma_a_vertical_mps2
        if self.turn_time_constant_s > 0.0:
            h = max(h, self.turn_accel_sigma_mps2)
        return np.array([h, h, v])

    def manoeuvre(self, dt_s: float, v_T_W_mps: np.ndarray | None,
                  a_T_W_mps2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(Phi_a, Q_aa), 3x3, of a_T over dt_s for a target moving at v_T with acceleration a_T
        (module docstring; a_T None: no rotation)."""
        h, v = self.sigma_a_horizontal_mps2, self.sigma_a_vertical_mps2
        phi = math.exp(-dt_s / self.tau_a_s)
        Phi = np.eye(3) * phi
        Q = np.diag(np.array([h, h, v]) ** 2 * (1.0 - phi * phi))
        if self.turn_time_constant_s <= 0.0 or v_T_W_mps is None:
            return Phi, Q
        speed = math.hypot(float(v_T_W_mps[0]), float(v_T_W_mps[1]))
        if speed < self.turn_min_speed_mps:
            return Phi, Q
        u = np.array([v_T_W_mps[0], v_T_W_mps[1]], dtype=float) / speed
        U = np.array([[u[0], -u[1]], [u[1], u[0]]])  # columns: along, across
        phi_n = math.exp(-dt_s / self.turn_time_constant_s)
        Phi[:2, :2] = U @ np.diag([phi, phi_n]) @ U.T
        if a_T_W_mps2 is not None:  # the held turn acceleration turns with the velocity: rotate by omega dt
            omega = float(u[0] * a_T_W_mps2[1] - u[1] * a_T_W_mps2[0]) / speed
            c, s = math.cos(omega * dt_s), math.sin(omega * dt_s)
            Phi[:2, :2] = np.array([[c, -s], [s, c]]) @ Phi[:2, :2]
        Q[:2, :2] = U @ np.diag([h * h * (1.0 - phi * phi),
                                 self.turn_accel_sigma_mps2 ** 2 * (1.0 - phi_n * phi_n)]) @ U.T
        return Phi, Q

    def input_noise_density(self, dt_s: float, imu: bool) -> float:
        """q (m^2/s^3) of the motion input's error over an interval of dt_s."""
        if imu:
            return self.accel_noise_mps2_per_sqrt_hz ** 2
        phi_b = math.exp(-dt_s / self.tau_b_s)
        return 2.0 * self.sigma_b_mps ** 2 * (1.0 - phi_b) / dt_s if dt_s > 0.0 else 0.0


def step_matrices(dt_s: float, model: ProcessModel, imu: bool = True, v_T_W_mps: np.ndarray | None = None,
                  a_T_W_mps2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of one step (:func:`transition`, :func:`process_noise`), the manoeuvre model
    evaluated once: the tracker's prediction of every frame."""
    Phi_a, Q_aa = model.manoeuvre(dt_s, v_T_W_mps, a_T_W_mps2)
    return _transition(dt_s, model, imu, Phi_a), _process_noise(dt_s, model, imu, Q_aa)


def transition(dt_s: float, model: ProcessModel, imu: bool = True,
               v_T_W_mps: np.ndarray | None = None, a_T_W_mps2: np.ndarray | None = None) -> np.ndarray:
    """F over dt_s; ``imu``: the motion input came from the IMU (b_a enters the relative motion);
    ``v_T_W_mps``, ``a_T_W_mps2``: the target's velocity and acceleration at the start (the turn
    model's frame and rate; None: Singer)."""
    return _transition(dt_s, model, imu, model.manoeuvre(dt_s, v_T_W_mps, a_T_W_mps2)[0])


def process_noise(dt_s: float, model: ProcessModel, imu: bool = True,
                  v_T_W_mps: np.ndarray | None = None) -> np.ndarray:
    """Discrete noise of one step: the manoeuvre, the IMU error's innovation and the input's error
    (the manoeuvre's noise does not depend on a_T)."""
    return _process_noise(dt_s, model, imu, model.manoeuvre(dt_s, v_T_W_mps)[1])


def _transition(dt_s: float, model: ProcessModel, imu: bool, Phi_a: np.ndarray) -> np.ndarray:
    phi_c = math.exp(-dt_s / model.tau_c_s)
    eye = np.eye(3)
    F = np.eye(N)
    F[P_REL, V_REL] = dt_s * eye
    F[P_REL, A_T] = 0.5 * dt_s * dt_s * eye
    F[V_REL, A_T] = dt_s * eye
    F[A_T, A_T] = Phi_a
    F[B_A, B_A] = phi_c * eye
    if imu:
        F[P_REL, B_A] = 0.5 * dt_s * dt_s * eye
        F[V_REL, B_A] = dt_s * eye
    return F


def _process_noise(dt_s: float, model: ProcessModel, imu: bool, Q_aa: np.ndarray) -> np.ndarray:
    phi_c = math.exp(-dt_s / model.tau_c_s)
    Q = np.zeros((N, N))
    Q[A_T, A_T] = Q_aa
    Q[B_A, B_A] = np.eye(3) * model.sigma_c_mps2 ** 2 * (1.0 - phi_c * phi_c)
    q = model.input_noise_density(dt_s, imu)
    eye = np.eye(3)
    Q[P_REL, P_REL] = q * dt_s ** 3 / 3.0 * eye
    Q[P_REL, V_REL] = Q[V_REL, P_REL] = q * dt_s ** 2 / 2.0 * eye
    Q[V_REL, V_REL] = q * dt_s * eye
    return Q


def input_vector(dp_V_m: np.ndarray, dv_V_mps: np.ndarray) -> np.ndarray:
    """The vehicle's motion (dp_V beyond constant velocity, dv_V) enters p_rel and v_rel."""
    u = np.zeros(N)
    u[P_REL] = -np.asarray(dp_V_m, dtype=float)
    u[V_REL] = -np.asarray(dv_V_mps, dtype=float)
    return u


def predict(x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray,
            u: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    x_new = F @ x if u is None else F @ x + u
    P_new = F @ P @ F.T + Q
    return x_new, 0.5 * (P_new + P_new.T)


def innovation(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray,
               Hm: np.ndarray = H) -> tuple[np.ndarray, np.ndarray, float]:
    """(y, S, d^2) of measurement z against state (x, P)."""
    y = z - Hm @ x
    S = Hm @ P @ Hm.T + R
    d2 = float(y @ np.linalg.solve(S, y))
    return y, S, d2


def update(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray,
           Hm: np.ndarray = H) -> tuple[np.ndarray, np.ndarray]:
    """Kalman update, Joseph form (stays symmetric positive definite)."""
    y, S, _ = innovation(x, P, z, R, Hm)
    K = np.linalg.solve(S, Hm @ P).T  # P H^T S^-1 (S symmetric)
    x_new = x + K @ y
    A = np.eye(len(x)) - K @ Hm
    P_new = A @ P @ A.T + K @ R @ K.T
    return x_new, 0.5 * (P_new + P_new.T)


def turn_rate_radps(v_xy_mps: np.ndarray, a_xy_mps2: np.ndarray, min_speed_mps: float) -> float | None:
    """Rate at which the target's horizontal velocity turns, (v x a)_z / |v|^2; None when too slow."""
    speed2 = float(v_xy_mps[0] ** 2 + v_xy_mps[1] ** 2)
    if speed2 < min_speed_mps ** 2:
        return None
    return float(v_xy_mps[0] * a_xy_mps2[1] - v_xy_mps[1] * a_xy_mps2[0]) / speed2
