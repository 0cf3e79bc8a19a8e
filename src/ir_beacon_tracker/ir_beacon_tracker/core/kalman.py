"""Kalman filter of the landing target relative to the vehicle (no ROS).

State (ENU axes, vehicle-centred):  x = [p_rel (3) m, v_T (3) m/s]
with p_rel = p_target - p_vehicle and v_T the target's own velocity.

Process model over dt, with the vehicle displacement d_V = integral of the
vehicle velocity (from odometry, a known input):

    p_rel' = p_rel + v_T dt - d_V
    v_T'   = v_T + w,   w ~ white acceleration, sigma_a (horizontal, vertical)

    F = [[I, dt I], [0, I]],  u = [-d_V, 0]
    Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]] per axis (q = sigma_a^2)
        + (sigma_vV dt)^2 on the position block (vehicle-velocity error).

Measurement: z = p_rel from the camera ray and plane height, H = [I 0],
covariance R from :func:`ir_beacon_tracker.core.geometry.measure_relative_position`.
The innovation y = z - H x is gated by its Mahalanobis distance
d^2 = y^T S^-1 y (S = H P H^T + R) against a chi-square quantile (3 dof).

Pure ``predict`` / ``update`` functions (as in filterpy) plus the process
model; the gating, initialisation and reset policy live in the tracker.
"""

from __future__ import annotations

import numpy as np

H = np.hstack((np.eye(3), np.zeros((3, 3))))


def transition(dt_s: float) -> np.ndarray:
    F = np.eye(6)
    F[0:3, 3:6] = dt_s * np.eye(3)
    return F


def process_noise(dt_s: float, sigma_a_horizontal_mps2: float, sigma_a_vertical_mps2: float,
                  sigma_vehicle_velocity_mps: float) -> np.ndarray:
    q = np.array([sigma_a_horizontal_mps2, sigma_a_horizontal_mps2, sigma_a_vertical_mps2]) ** 2
    Q = np.zeros((6, 6))
    idx = np.arange(3)
    Q[idx, idx] = q * dt_s ** 3 / 3.0 + (sigma_vehicle_velocity_mps * dt_s) ** 2
    Q[idx, idx + 3] = Q[idx + 3, idx] = q * dt_s ** 2 / 2.0
    Q[idx + 3, idx + 3] = q * dt_s
    return Q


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
