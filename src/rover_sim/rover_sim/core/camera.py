"""Down-looking IR camera (Pixy / IR-LOCK class): blob rendering through the shared pinhole model.

The projection is the workspace's one pinhole model
(precland_common.core.camera.CameraModel, the tracker's too): the camera
parameters below build it (:meth:`CameraParams.pinhole`), the node publishes it
as CameraInfo, and the in-process loop hands the same object to the tracker.
The projection itself is tested against hand-computed pixels
(test_rover_sim_sensors.py), so a shared bug cannot hide.

Frames: camera_optical has x right in the image, y down, z along the optical
axis. ``mount_R_BC`` (row-major 3x3) takes camera vectors into the body:
v_B = R_BC v_C. The default looks down (z_C = -z_B) with image x = -y_B and
image y = -x_B, so the nose points to the top of the image.

Pinhole (no distortion, OpenCV pixel convention: pixel (i, j) has its centre
at u = i, v = j):
    u = fx x_C / z_C + cx,   v = fy y_C / z_C + cy.
Defaults: the IR-LOCK's 320 x 200 px over 60 x 35 deg (precland_common.core.camera).

The beacon renders as a Gaussian blob: its total signal falls off with the
inverse square of the distance (``beacon_flux_dn_at_1m`` DN px^2 at 1 m), its
width is the projected emitter radius, never sharper than the optics' blur
``blob_min_sigma_px``; pixels saturate at 255. The background is a constant
level plus Gaussian read noise taken from a bank of pre-drawn, quantised
noise frames of twice the image height (a random frame of the bank from a
random row each time, all from the seeded Generator): drawing 64 000
normals per frame would cost more than the rest of the frame. Only a window
of +-4 sigma around each blob is touched (added in float, rounded, clipped
at 255).

Timing (:class:`CameraTiming`). Each frame is delivered ``latency_s`` after
its exposure (moved once per landing by a uniform draw within
+-``latency_per_landing_spread_s``: the pipeline's lag differs between
companions, drivers and loads, and the tracker is not told), plus optional per-frame jitter (uniform within
+-``latency_jitter_s``) and a slowly drifting part (first-order Gauss-Markov,
``latency_drift_std_s`` over ``latency_drift_time_constant_s``), rounded to
whole steps and never before the previous frame. ``stamp_on_arrival`` says
what the stamp is: false (default) the exposure instant, as if the camera
reported it; true the delivery instant, as a companion computer stamps a
Pixy's blocks, which carry no exposure time. The defaults (20 ms, no
jitter, no drift, stamped at exposure) are the behaviour before issue 13.
Values for a Pixy on I2C (README "Camera timing"): ArduPilot reads the
IR-LOCK at 50 Hz (AP_IRLock_I2C.cpp, ``register_periodic_callback(20000,
...)``), so a frame waits 0-20 ms for the next poll: +-10 ms around the mean;
the pipeline to the companion adds 20-60 ms (issue 13).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from precland_common.core import camera as pinhole
from precland_common.core.camera import CameraModel, check_rotation_matrix
from precland_common.core.rotations import rotation_from_quat
from precland_common.core.validation import (
    ParameterError,
    require_finite,
    require_in_range,
    require_non_negative,
    require_positive,
)

from rover_sim.core.noise import DelayLine, GaussMarkov


@dataclass(frozen=True)
class CameraParams:
    rate_hz: float = 50.0
    width_px: int = pinhole.DEFAULT_WIDTH_PX
    height_px: int = pinhole.DEFAULT_HEIGHT_PX
    fx_px: float = pinhole.DEFAULT_FX_PX  # 277.1
    fy_px: float = pinhole.DEFAULT_FY_PX  # 317.2
    cx_px: float = pinhole.DEFAULT_CX_PX
    cy_px: float = pinhole.DEFAULT_CY_PX
    latency_s: float = 0.02  # exposure to delivery (the mean when jitter or drift are on)
    # Timing (see the module docstring): stamp = delivery instant instead of exposure, the
    # per-frame jitter (uniform half-width) and the slowly drifting part of the latency.
    stamp_on_arrival: bool = False
    latency_per_landing_spread_s: float = 0.0  # uniform half-width of the per-landing lag; issue 13: 0.02
    latency_jitter_s: float = 0.0  # Pixy on I2C polled at 50 Hz: 0.01
    latency_drift_std_s: float = 0.0
    latency_drift_time_constant_s: float = 30.0
    mount_offset_B_m: tuple[float, float, float] = pinhole.DEFAULT_P_BC_B_M
    mount_R_BC: tuple[float, ...] = pinhole.DEFAULT_R_BC_ROWMAJOR
    beacon_radius_m: float = 0.02  # emitting area of the IR-LOCK MarkOne beacon (~4 cm across)
    beacon_flux_dn_at_1m: float = 60000.0  # total blob signal at 1 m; ~40 DN peak at 15 m
    blob_min_sigma_px: float = 0.8  # optics blur
    background_dn: float = 8.0
    noise_std_dn: float = 2.0
    noise_bank_frames: int = 4
    distractor_count: int = 0  # IR sources on the ground (sun glints, lamps) near the path
    distractor_area_m: float = 30.0  # scattered uniformly in a square of this side around the start
    distractor_flux_dn_at_1m: float = 40000.0
    # Scenario switches for tests and campaigns: a beacon that is off, or hidden
    # (occluded, e.g. by the vehicle's own shadow or a bridge) for a while.
    beacon_enabled: bool = True
    occlusion_start_s: float = -1.0  # sim time the beacon disappears; < 0: never
    occlusion_duration_s: float = 0.0

    def __post_init__(self):
        for name in ("rate_hz", "width_px", "height_px", "fx_px", "fy_px", "beacon_radius_m",
                     "beacon_flux_dn_at_1m", "blob_min_sigma_px", "distractor_area_m",
                     "distractor_flux_dn_at_1m", "latency_drift_time_constant_s"):
            require_positive(name, getattr(self, name))
        for name in ("latency_s", "background_dn", "noise_std_dn", "distractor_count", "latency_jitter_s",
                     "latency_drift_std_s", "latency_per_landing_spread_s"):
            require_non_negative(name, getattr(self, name))
        require_in_range("noise_bank_frames", self.noise_bank_frames, 1, 64)
        require_finite("occlusion_start_s", self.occlusion_start_s)
        require_non_negative("occlusion_duration_s", self.occlusion_duration_s)
        require_finite("cx_px", self.cx_px)
        require_finite("cy_px", self.cy_px)
        if len(self.mount_offset_B_m) != 3:
            raise ParameterError("mount_offset_B_m", "needs 3 values")
        for i, value in enumerate(self.mount_offset_B_m):
            require_finite(f"mount_offset_B_m[{i}]", value)
        check_rotation_matrix("mount_R_BC", self.mount_R_BC)
        self.pinhole()  # the intrinsics' own checks (integer image size)

    def pinhole(self) -> CameraModel:
        """The shared pinhole model of these intrinsics (what CameraInfo carries; no distortion)."""
        return CameraModel(width_px=int(self.width_px), height_px=int(self.height_px),
                           fx_px=float(self.fx_px), fy_px=float(self.fy_px),
                           cx_px=float(self.cx_px), cy_px=float(self.cy_px))

    def camera_matrix(self) -> np.ndarray:
        return self.pinhole().K


@dataclass(frozen=True)
class Projection:
    u_px: float
    v_px: float
    depth_m: float  # z_C
    distance_m: float
    in_image: bool  # centre inside the image and in front of the camera


@dataclass(frozen=True)
class Frame:
    image: np.ndarray  # (height, width) uint8, mono8
    beacon: Projection  # where the beacon's centre projects (truth, for tests and evaluation)


class CameraRenderer:
    def __init__(self, params: CameraParams, rng: np.random.Generator,
                 distractors_W_m: np.ndarray | None = None):
        self.params = params
        self.pinhole = params.pinhole()
        self._rng = rng
        self._r_bc = np.array(params.mount_R_BC, dtype=float).reshape(3, 3)
        self._t_b = np.array(params.mount_offset_B_m, dtype=float)
        # Background + read noise, pre-drawn and quantised, twice the image height: a frame
        # is a random bank frame from a random row (a view, one 64 kB copy per image).
        shape = (params.noise_bank_frames, 2 * params.height_px, params.width_px)
        bank = params.background_dn + params.noise_std_dn * rng.normal(size=shape)
        self._bank = np.clip(np.rint(bank), 0, 255).astype(np.uint8)
        if distractors_W_m is None:
            half = 0.5 * params.distractor_area_m
            n = int(params.distractor_count)
            distractors_W_m = np.column_stack((rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                                               np.zeros(n)))
        self.distractors_W_m = np.asarray(distractors_W_m, dtype=float).reshape(-1, 3)

    def world_to_camera(self, p_W_m: np.ndarray, q_WB_xyzw: np.ndarray, point_W_m: np.ndarray) -> np.ndarray:
        """A world point in camera_optical coordinates."""
        r_wb = rotation_from_quat(q_WB_xyzw)
        p_cam_W = p_W_m + r_wb @ self._t_b
        return self._r_bc.T @ (r_wb.T @ (np.asarray(point_W_m, dtype=float) - p_cam_W))

    def project(self, p_C_m: np.ndarray) -> Projection:
        x, y, z = (float(c) for c in p_C_m)
        dist = math.sqrt(x * x + y * y + z * z)
        if z <= 1e-6:
            return Projection(math.nan, math.nan, z, dist, False)
        u, v = (float(c) for c in self.pinhole.project_C(np.array([x, y, z])))
        return Projection(u, v, z, dist, self.pinhole.contains((u, v)))

    def beacon_shown(self, t_s: float) -> bool:
        """False while the beacon is switched off or inside the occlusion window."""
        p = self.params
        if not p.beacon_enabled:
            return False
        return not (p.occlusion_start_s >= 0.0
                    and p.occlusion_start_s <= t_s < p.occlusion_start_s + p.occlusion_duration_s)

    def render(self, p_W_m: np.ndarray, q_WB_xyzw: np.ndarray, beacon_W_m: np.ndarray,
               beacon_shown: bool = True) -> Frame:
        """The mono8 image the camera sees with the vehicle at (p, q)."""
        p = self.params
        k = int(self._rng.integers(p.noise_bank_frames))
        row = int(self._rng.integers(p.height_px))
        img = self._bank[k, row:row + p.height_px].copy()
        beacon = self.project(self.world_to_camera(p_W_m, q_WB_xyzw, beacon_W_m))
        if beacon_shown:
            self._draw(img, beacon, p.beacon_flux_dn_at_1m, p.beacon_radius_m)
        for src in self.distractors_W_m:
            self._draw(img, self.project(self.world_to_camera(p_W_m, q_WB_xyzw, src)),
                       p.distractor_flux_dn_at_1m, p.beacon_radius_m)
        return Frame(img, beacon)

    def _draw(self, img: np.ndarray, proj: Projection, flux_at_1m: float, radius_m: float) -> None:
        if not proj.depth_m > 1e-6:
            return
        p = self.params
        sigma = max(p.blob_min_sigma_px, p.fx_px * radius_m / proj.depth_m)
        peak = flux_at_1m / (proj.distance_m * proj.distance_m) / (2.0 * math.pi * sigma * sigma)
        half = int(math.ceil(4.0 * sigma)) + 1
        ui, vi = int(math.floor(proj.u_px)), int(math.floor(proj.v_px))
        u0, u1 = max(0, ui - half), min(p.width_px, ui + half + 1)
        v0, v1 = max(0, vi - half), min(p.height_px, vi + half + 1)
        if u0 >= u1 or v0 >= v1:
            return
        gu = np.exp(-0.5 * ((np.arange(u0, u1) - proj.u_px) / sigma) ** 2)
        gv = np.exp(-0.5 * ((np.arange(v0, v1) - proj.v_px) / sigma) ** 2)
        win = img[v0:v1, u0:u1] + peak * np.outer(gv, gu)
        img[v0:v1, u0:u1] = np.clip(np.rint(win), 0.0, 255.0)


class CameraTiming(DelayLine):
    """When each frame is delivered and what it is stamped with (module docstring: Timing).

    A DelayLine whose latency is drawn per frame; ``pop_due`` gives (stamp_ns, frame)."""

    def __init__(self, params: CameraParams, step_ns: int, rng: np.random.Generator):
        self._step_ns = int(step_ns)
        self._rng = rng
        latency_s = params.latency_s
        if params.latency_per_landing_spread_s > 0.0:  # no draw otherwise: the random streams stay
            spread = params.latency_per_landing_spread_s
            latency_s = max(0.0, latency_s + float(rng.uniform(-spread, spread)))
            latency_s = round(latency_s * 1e9 / self._step_ns) * self._step_ns * 1e-9
            params = dataclasses.replace(params, latency_s=latency_s)
        super().__init__(round(latency_s * 1e9))
        self.params = params
        self._drift = (GaussMarkov(params.latency_drift_std_s, params.latency_drift_time_constant_s,
                                   1.0 / params.rate_hz, rng) if params.latency_drift_std_s > 0.0 else None)
        self._last_delivery_ns: int | None = None
        self.last_latency_s = params.latency_s  # of the newest frame pushed (truth, for tests)

    def _draw_latency_ns(self) -> int:
        p = self.params
        if self._drift is None and p.latency_jitter_s <= 0.0:
            return self.latency_ns  # no draw: the default run's random streams stay as they were
        latency_s = p.latency_s
        if self._drift is not None:
            latency_s += float(self._drift.step()[0])
        if p.latency_jitter_s > 0.0:
            latency_s += float(self._rng.uniform(-p.latency_jitter_s, p.latency_jitter_s))
        return max(0, int(round(latency_s * 1e9 / self._step_ns))) * self._step_ns

    def push(self, exposure_ns: int, frame) -> None:
        delivery_ns = exposure_ns + self._draw_latency_ns()
        if self._last_delivery_ns is not None:  # the link delivers in order, one frame per step at most
            delivery_ns = max(delivery_ns, self._last_delivery_ns + self._step_ns)
        self._last_delivery_ns = delivery_ns
        self.last_latency_s = (delivery_ns - exposure_ns) * 1e-9
        stamp_ns = delivery_ns if self.params.stamp_on_arrival else exposure_ns
        self._queue.append((delivery_ns, stamp_ns, frame))
