"""Synthetic IR camera images and scenarios for tests and the benchmark (no ROS).

The beacon is drawn as an anti-aliased disc (4 x 4 supersampled pixel
coverage) whose radius is the beacon's physical radius projected at its depth,
never smaller than ``min_radius_px`` (the optics' blur spot); background and
sensor noise come from a numpy Generator passed in.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.rotations import rotation_from_quat
from precland_common.core.state import VehicleState
from precland_common.core.vehicle import GRAVITY_MPS2

from ir_beacon_tracker.core.geometry import project_relative
from ir_beacon_tracker.core.history import ImuSample, RangeSample
from ir_beacon_tracker.core.tracker import BeaconTracker, CameraFrame, FrameResult

_SS = 4  # supersampling per axis


def blank_image(camera: CameraModel, background_dn: float, noise_sigma_dn: float,
                rng: np.random.Generator | None) -> np.ndarray:
    img = np.full((camera.height_px, camera.width_px), float(background_dn))
    if noise_sigma_dn > 0.0 and rng is not None:
        img += rng.normal(0.0, noise_sigma_dn, img.shape)
    return img


def draw_ellipse(img: np.ndarray, uv_px, radius_u_px: float, radius_v_px: float, peak_dn: float,
                 angle_rad: float = 0.0) -> None:
    """Add an anti-aliased filled ellipse (in place, float image)."""
    u0, v0 = float(uv_px[0]), float(uv_px[1])
    reach = max(radius_u_px, radius_v_px) + 1.0
    j0, j1 = int(np.floor(u0 - reach)), int(np.ceil(u0 + reach)) + 1
    i0, i1 = int(np.floor(v0 - reach)), int(np.ceil(v0 + reach)) + 1
    j0, i0 = max(j0, 0), max(i0, 0)
    j1, i1 = min(j1, img.shape[1]), min(i1, img.shape[0])
    if j0 >= j1 or i0 >= i1:
        return
    offs = (np.arange(_SS) + 0.5) / _SS - 0.5
    us = (np.arange(j0, j1)[:, None] + offs[None, :]).ravel()
    vs = (np.arange(i0, i1)[:, None] + offs[None, :]).ravel()
    du, dv = us[None, :] - u0, vs[:, None] - v0
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    a, b = c * du + s * dv, -s * du + c * dv
    inside = (a / radius_u_px) ** 2 + (b / radius_v_px) ** 2 <= 1.0
    coverage = inside.reshape(i1 - i0, _SS, j1 - j0, _SS).mean(axis=(1, 3))
    img[i0:i1, j0:j1] += peak_dn * coverage


def to_mono8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def beacon_radius_px(p_rel_W_m, q_WB_xyzw, camera: CameraModel, mount: CameraMount,
                     beacon_radius_m: float, min_radius_px: float) -> float:
    R_WB = rotation_from_quat(np.asarray(q_WB_xyzw, dtype=float))
    p_C = mount.R_BC.T @ (R_WB.T @ np.asarray(p_rel_W_m, dtype=float) - mount.p_BC_B)
    return max(min_radius_px, camera.fx_px * beacon_radius_m / max(p_C[2], 1e-6))


def render_beacon(p_rel_W_m, q_WB_xyzw, camera: CameraModel, mount: CameraMount,
                  rng: np.random.Generator | None, beacon_radius_m: float = 0.03,
                  min_radius_px: float = 1.5, peak_dn: float = 255.0, background_dn: float = 8.0,
                  noise_sigma_dn: float = 2.0) -> tuple[np.ndarray, np.ndarray | None]:
    """(float image, true pixel or None) of a beacon at p_rel_W seen from attitude q_WB."""
    img = blank_image(camera, background_dn, noise_sigma_dn, rng)
    uv = project_relative(p_rel_W_m, q_WB_xyzw, camera, mount)
    if uv is not None and camera.contains(uv):
        r = beacon_radius_px(p_rel_W_m, q_WB_xyzw, camera, mount, beacon_radius_m, min_radius_px)
        draw_ellipse(img, uv, r, r, peak_dn)
    else:
        uv = None
    return img, uv


@dataclass(frozen=True)
class Truth:
    """True vehicle and beacon state at one instant (ENU, map frame)."""

    t_s: float
    p_V_W_m: np.ndarray
    v_V_W_mps: np.ndarray
    q_WB_xyzw: np.ndarray
    w_B_radps: np.ndarray
    p_T_W_m: np.ndarray  # the beacon (centre of the platform top)
    v_T_W_mps: np.ndarray

    @property
    def p_rel_W_m(self) -> np.ndarray:
        return self.p_T_W_m - self.p_V_W_m

    def vehicle_sample(self) -> VehicleState:
        return VehicleState(self.t_s, self.p_V_W_m, self.v_V_W_mps, self.q_WB_xyzw, self.w_B_radps)


def lidar_range(truth: Truth, platform_length_m: float, platform_width_m: float,
                platform_height_m: float) -> float:
    """Body -z lidar range to the platform top (if the ray hits it) or to flat ground z = 0.

    The platform is centred on the beacon, its long side along the target velocity
    (along x when the target stands still), top at the beacon's altitude.
    """
    down_W = -rotation_from_quat(truth.q_WB_xyzw)[:, 2]
    top_z = float(truth.p_T_W_m[2])
    r_top = (truth.p_V_W_m[2] - top_z) / -down_W[2]
    hit = truth.p_V_W_m + r_top * down_W - truth.p_T_W_m
    speed = float(np.linalg.norm(truth.v_T_W_mps[:2]))
    heading = truth.v_T_W_mps[:2] / speed if speed > 1e-6 else np.array([1.0, 0.0])
    along, across = hit[:2] @ heading, hit[:2] @ np.array([-heading[1], heading[0]])
    if abs(along) <= 0.5 * platform_length_m and abs(across) <= 0.5 * platform_width_m:
        return float(r_top)
    return float((truth.p_V_W_m[2] - (top_z - platform_height_m)) / -down_W[2])


def ideal_imu(truth_at: Callable[[float], Truth], h_s: float = 1e-4) -> Callable[[Truth], ImuSample]:
    """An exact IMU for a scenario: the specific force R_WB^T (a_W + g e_z), a_W from the
    truth's velocity by central differences."""
    def imu(truth: Truth) -> ImuSample:
        a_W = (truth_at(truth.t_s + h_s).v_V_W_mps - truth_at(truth.t_s - h_s).v_V_W_mps) / (2.0 * h_s)
        R_WB = rotation_from_quat(np.asarray(truth.q_WB_xyzw, dtype=float))
        return ImuSample(truth.t_s, R_WB.T @ (a_W + np.array([0.0, 0.0, GRAVITY_MPS2])), truth.q_WB_xyzw)
    return imu


def run_scenario(tracker: BeaconTracker, truth_at: Callable[[float], Truth], t_end_s: float,
                 render: Callable[[Truth], np.ndarray], camera: CameraModel,
                 camera_rate_hz: float = 50.0, odom_rate_hz: float = 400.0, range_rate_hz: float = 100.0,
                 lidar: Callable[[Truth], float | None] | None = None,
                 odom: Callable[[Truth], VehicleState] | None = None,
                 camera_latency_s: float = 0.02,
                 imu: Callable[[Truth], ImuSample] | None = None) -> list[tuple[FrameResult, Truth]]:
    """Feed a tracker odometry, lidar and rendered frames as the simulator's lockstep loop does.

    Per odometry step k (time t_k): frames exposed ``camera_latency_s`` earlier are
    delivered (stamped with their exposure), then the IMU sample of t_k (when ``imu`` is
    given, e.g. :func:`ideal_imu`), the odometry of t_k, then the lidar. Returns each
    processed frame's result with the truth at its stamp. ``odom`` maps truth to the
    (possibly noisy) odometry sample; default exact.
    """
    odom = odom or (lambda tr: tr.vehicle_sample())
    n_odom = int(round(t_end_s * odom_rate_hz))
    range_every = max(1, int(round(odom_rate_hz / range_rate_hz)))
    camera_every = max(1, int(round(odom_rate_hz / camera_rate_hz)))
    latency_steps = int(round(camera_latency_s * odom_rate_hz))
    out: list[tuple[FrameResult, Truth]] = []
    truths: dict[int, Truth] = {}
    in_flight: list[tuple[int, CameraFrame]] = []
    for k in range(n_odom + 1 + latency_steps):
        t = k / odom_rate_hz
        truth = truth_at(t)
        if k % camera_every == 0 and 0 < k <= n_odom:
            truths[k] = truth
            in_flight.append((k + latency_steps, CameraFrame(t, render(truth), camera, key=k)))
        results = []
        while in_flight and in_flight[0][0] <= k:
            results += tracker.submit_frame(in_flight.pop(0)[1])
        if imu is not None:
            results += tracker.add_imu(imu(truth))[1]
        _, more = tracker.add_odom(odom(truth))
        results += more
        if lidar is not None and k % range_every == 0:
            r = lidar(truth)
            if r is not None:
                tracker.add_range(RangeSample(t, r), 0.05, 40.0)
        out += [(res, truths.pop(res.key)) for res in results]
    return out
