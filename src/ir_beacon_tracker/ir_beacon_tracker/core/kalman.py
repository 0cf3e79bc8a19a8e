"""Kalman filter of the landing target relative to the vehicle (no ROS).

State (ENU axes, vehicle-centred), 12 numbers:

    x = [p_rel (3) m, v_T (3) m/s, a_T (3) m/s^2, b_V (3) m/s]

with p_rel = p_target - p_vehicle, v_T and a_T the target's own velocity and
acceleration, and b_V the error of the odometry velocity (v_odom = v_true + b_V).

Process model over dt, with the vehicle displacement d_V = integral of the
odometry velocity (a known input):

    p_rel' = p_rel + v_T dt + a_T dt^2 / 2 - d_V + b_V tau_b (1 - phi_b)
    v_T'   = v_T + a_T dt
    a_T'   = phi_a a_T + w_a,   phi_a = exp(-dt / tau_a)   (Singer manoeuvre model)
    b_V'   = phi_b b_V + w_b,   phi_b = exp(-dt / tau_b)   (first-order Gauss-Markov)

    var(w_a) = sigma_a^2 (1 - phi_a^2),  var(w_b) = sigma_b^2 (1 - phi_b^2)  per axis.

Why the two extra blocks. a_T: a rover in a turn accelerates sideways at
~1 m/s^2 for a second or more; a constant-velocity filter lags it and, once
the beacon leaves the view during the final descent, predicts the turn as a
straight line (0.5 a t^2 = 0.35 m after 0.8 s). b_V: an EKF's velocity error
is coloured (tenths of a second). A filter without it reads that error as
target velocity (the relative velocity it sees is v_T - v_true), and when the
beacon is lost the frozen v_T error makes the prediction drift at 0.1-0.2 m/s
while the odometry error itself has long moved on. With b_V modelled the
filter attributes what comes and goes within tau_b to the odometry.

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
P_REL, V_T, A_T, B_V = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
H = np.hstack((np.eye(3), np.zeros((3, N - 3))))


@dataclass(frozen=True)
class ProcessModel:
    """Noise of the target's manoeuvres and of the odometry velocity (per axis)."""

    sigma_a_horizontal_mps2: float  # std of the target acceleration (Singer)
    sigma_a_vertical_mps2: float
    tau_a_s: float  # correlation time of the target acceleration
    sigma_b_mps: float  # std of the odometry velocity error
    tau_b_s: float  # its correlation time

    def sigma_a(self) -> np.ndarray:
        h, v = self.sigma_a_horizontal_mps2, self.sigma_a_vertical_mps2
        return np.array([h, h, v])


def transition(dt_s: float, model: ProcessModel) -> np.ndarray:
    phi_a, phi_b = math.exp(-dt_s / model.tau_a_s), math.exp(-dt_s / model.tau_b_s)
    eye = np.eye(3)
    F = np.eye(N)
    F[P_REL, V_T] = dt_s * eye
    F[P_REL, A_T] = 0.5 * dt_s * dt_s * eye
    F[P_REL, B_V] = model.tau_b_s * (1.0 - phi_b) * eye
    F[V_T, A_T] = dt_s * eye
    F[A_T, A_T] = phi_a * eye
    F[B_V, B_V] = phi_b * eye
    return F


def process_noise(dt_s: float, model: ProcessModel) -> np.ndarray:
    """Discrete noise: the manoeuvre and odometry-error innovations of one step."""
    phi_a, phi_b = math.exp(-dt_s / model.tau_a_s), math.exp(-dt_s / model.tau_b_s)
    Q = np.zeros((N, N))
    Q[A_T, A_T] = np.diag(model.sigma_a() ** 2 * (1.0 - phi_a * phi_a))
    Q[B_V, B_V] = np.eye(3) * model.sigma_b_mps ** 2 * (1.0 - phi_b * phi_b)
    return Q


def input_vector(d_V_m: np.ndarray) -> np.ndarray:
    """The odometry displacement enters the relative position only."""
    u = np.zeros(N)
    u[P_REL] = -np.asarray(d_V_m, dtype=float)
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
