"""Pixel -> relative target position, and its inverse (no ROS).

Chain: pixel (u, v) -> undistorted normalised (x_n, y_n) -> ray r_C = (x_n, y_n, 1)
-> r_B = R_BC r_C -> r_W = R_WB r_B (world-aligned ENU axes, vehicle origin).
The camera centre is at c_W = R_WB p_BC_B relative to the vehicle. The beacon
lies on the horizontal plane z = -h (h = height of the vehicle origin above
the beacon plane, from the lidar or the altitude estimate), so

    p_rel_W = c_W + s r_W,   s = (-h - c_W,z) / r_W,z   (needs r_W,z < 0, s > 0).

The measurement covariance is the first-order propagation of independent
pixel noise (sigma_px on u and v), plane-height noise (sigma_h) and attitude
noise (sigma_att, a small world-frame rotation about each axis) through this
map, with numerical derivatives of the same function: R = J diag(...) J^T.
It grows with range as the physics says (lateral ~ h sigma_px / f for the
pixel term, ~ h sigma_att / cos^2 for attitude, ~ tan(off-nadir) sigma_h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.rotations import rotation_from_quat

_MIN_DOWN_COMPONENT = 0.05  # ray must point at least ~3 deg below the horizon


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _small_rotation(w: np.ndarray) -> np.ndarray:
    """exp([w]x) to second order (w is a few mrad here)."""
    K = _skew(w)
    return np.eye(3) + K + 0.5 * K @ K


def intersect_plane(n_C: np.ndarray, R_WB: np.ndarray, mount: CameraMount,
                    height_above_plane_m: float) -> np.ndarray | None:
    """Relative position (ENU axes) of the plane point seen along normalised coords n_C."""
    r_W = R_WB @ (mount.R_BC @ np.array([n_C[0], n_C[1], 1.0]))
    r_W /= np.linalg.norm(r_W)
    if r_W[2] > -_MIN_DOWN_COMPONENT:
        return None
    c_W = R_WB @ mount.p_BC_B
    s = (-height_above_plane_m - c_W[2]) / r_W[2]
    if s <= 0.0:
        return None
    return c_W + s * r_W


def project_relative(p_rel_W_m: np.ndarray, q_WB_xyzw: np.ndarray, camera: CameraModel,
                     mount: CameraMount) -> np.ndarray | None:
    """Pixel where a point at p_rel_W (relative to the vehicle, ENU axes) appears; None if not in front."""
    R_WB = rotation_from_quat(np.asarray(q_WB_xyzw, dtype=float))
    p_B = R_WB.T @ np.asarray(p_rel_W_m, dtype=float)
    p_C = mount.R_BC.T @ (p_B - mount.p_BC_B)
    return camera.project_C(p_C)


@dataclass(frozen=True)
class PositionMeasurement:
    p_rel_W_m: np.ndarray  # target minus vehicle, ENU axes
    R_m2: np.ndarray  # 3x3 covariance


def measure_relative_position(uv_px: np.ndarray, camera: CameraModel, mount: CameraMount,
                              q_WB_xyzw: np.ndarray, height_above_plane_m: float,
                              sigma_px: float, sigma_height_m: float,
                              sigma_att_rad: float) -> PositionMeasurement | None:
    """Back-project one pixel onto the beacon plane; None if the ray misses it."""
    R_WB = rotation_from_quat(np.asarray(q_WB_xyzw, dtype=float))
    n_C = camera.pixels_to_normalised(np.asarray(uv_px, dtype=float))[0]
    return measurement_from_ray(n_C, R_WB, camera, mount, height_above_plane_m, sigma_px,
                                sigma_height_m, sigma_att_rad)


def measurement_from_ray(n_C: np.ndarray, R_WB: np.ndarray, camera: CameraModel, mount: CameraMount,
                         height_above_plane_m: float, sigma_px: float, sigma_height_m: float,
                         sigma_att_rad: float) -> PositionMeasurement | None:
    """:func:`measure_relative_position` from undistorted normalised coordinates and R_WB."""
    p0 = intersect_plane(n_C, R_WB, mount, height_above_plane_m)
    if p0 is None:
        return None
    columns = []
    # Pixel noise, mapped to normalised coordinates (local scale of the pinhole part).
    if sigma_px > 0.0:
        for k, step in ((0, sigma_px / camera.fx_px), (1, sigma_px / camera.fy_px)):
            n = n_C.copy()
            n[k] += step
            columns.append(intersect_plane(n, R_WB, mount, height_above_plane_m))
    if sigma_height_m > 0.0:
        columns.append(intersect_plane(n_C, R_WB, mount, height_above_plane_m + sigma_height_m))
    if sigma_att_rad > 0.0:
        for axis in range(3):
            w = np.zeros(3)
            w[axis] = sigma_att_rad
            columns.append(intersect_plane(n_C, _small_rotation(w) @ R_WB, mount, height_above_plane_m))
    if any(c is None for c in columns):
        return None
    if not columns:
        return PositionMeasurement(p0, np.zeros((3, 3)))
    J = np.column_stack(columns) - p0[:, None]  # columns already scaled by the sigmas
    return PositionMeasurement(p0, J @ J.T)


_RATE_STEP_S = 1e-3  # finite-difference step of plane_point_rate (body rates ~1 rad/s: ~1 mrad)


def plane_point_rate(n_C: np.ndarray, R_WB: np.ndarray, w_B_radps: np.ndarray, climb_mps: float,
                     mount: CameraMount, height_above_plane_m: float) -> np.ndarray | None:
    """How fast the plane point seen along a fixed n_C moves (m/s, ENU axes) as the vehicle turns at
    w_B (R_WB' = R_WB [w_B]x) and climbs at climb_mps: what pairing an image with the odometry of the
    wrong instant does to the measurement (the tracker's time-offset Jacobian). None if the ray
    leaves the plane."""
    p0 = intersect_plane(n_C, R_WB, mount, height_above_plane_m)
    p1 = intersect_plane(n_C, R_WB @ _small_rotation(np.asarray(w_B_radps, dtype=float) * _RATE_STEP_S),
                         mount, height_above_plane_m + climb_mps * _RATE_STEP_S)
    if p0 is None or p1 is None:
        return None
    return (p1 - p0) / _RATE_STEP_S


@dataclass(frozen=True)
class PlaneHeight:
    height_m: float  # vehicle origin above the beacon plane
    sigma_m: float
    source: str  # 'lidar_platform', 'lidar_ground', 'lidar_edge', 'altitude'


def plane_height_from_lidar(range_m: float, R_WB: np.ndarray, beacon_xy_rel_W_m: np.ndarray | None,
                            platform_height_m: float, platform_length_m: float, platform_width_m: float,
                            sigma_range_m: float, heading_xy: np.ndarray | None = None) -> PlaneHeight | None:
    """Height above the beacon plane from a body -z lidar that sees platform top or ground.

    Two hypotheses, each checked where the lidar ray crosses the top's level
    relative to the beacon: *top* (the range ends on the top, so that point must
    lie on the platform) and *ground* (the range ends platform_height lower, so
    the ray crossed the top's level off the platform). With the platform's
    heading known (``heading_xy``, unit vector of its long side: the rover
    drives along it) the rectangle decides; without it only the inscribed
    circle (surely on) and the circumscribed circle (surely off) do. If exactly
    one hypothesis fits it is used; if both or neither fit (near an edge, or
    the ray hit the side wall) the mean of the two is used with sigma = half
    the step. Without a beacon position the top is assumed.
    """
    down_W = -R_WB[:, 2]
    if down_W[2] > -0.5:  # tilted by more than 60 deg: lidar is useless
        return None
    vertical_m = -range_m * down_W[2]
    top = PlaneHeight(vertical_m, sigma_range_m, "lidar_platform")
    if beacon_xy_rel_W_m is None:
        return top
    b = np.asarray(beacon_xy_rel_W_m)[:2]
    p_top = range_m * down_W[:2] - b
    p_gnd = (range_m - platform_height_m / -down_W[2]) * down_W[:2] - b
    if heading_xy is not None:
        def on_platform(p):
            along = float(p @ heading_xy)
            across = float(p[0] * -heading_xy[1] + p[1] * heading_xy[0])
            return abs(along) <= 0.5 * platform_length_m and abs(across) <= 0.5 * platform_width_m
        top_fits, ground_fits = on_platform(p_top), not on_platform(p_gnd)
    else:
        top_fits = float(np.linalg.norm(p_top)) < 0.5 * math.hypot(platform_length_m, platform_width_m)
        ground_fits = float(np.linalg.norm(p_gnd)) > 0.5 * min(platform_length_m, platform_width_m)
    if top_fits and not ground_fits:
        return top
    if ground_fits and not top_fits:
        return PlaneHeight(vertical_m - platform_height_m, sigma_range_m, "lidar_ground")
    return PlaneHeight(vertical_m - 0.5 * platform_height_m,
                       float(np.hypot(sigma_range_m, 0.5 * platform_height_m)), "lidar_edge")
