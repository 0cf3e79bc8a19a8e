"""Vehicle sensors: IMU, the flight controller's state estimate, downward lidar, rover GPS.

Each model owns the Generator it is given, takes the true state and time as
arguments and returns a plain sample type; rates and latencies are applied by
rover_sim.core.sim (which samples each model at its rate and delays the
sample through a DelayLine).

Default noise levels and their sources are in the README's sensor table:
IMU from the Pixhawk's MPU-6000/ICM-20602 class datasheets, the state
estimate from what PX4's EKF2 reports with a u-blox M8 GPS and a lidar-fused
height, the lidar from the LidarLite v3 datasheet, the rover GPS from a
consumer GPS receiver without RTK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from precland_common.core.rotations import quat_from_euler, quat_multiply, rotation_from_quat
from precland_common.core.validation import require_non_negative, require_positive
from precland_common.core.vehicle import GRAVITY_MPS2

from rover_sim.core.noise import GaussMarkov
from rover_sim.core.quadrotor import QuadState


def _check(obj, positive=(), non_negative=()):
    for name in positive:
        require_positive(name, getattr(obj, name))
    for name in non_negative:
        require_non_negative(name, getattr(obj, name))


# -- IMU --------------------------------------------------------------------------


@dataclass(frozen=True)
class ImuParams:
    rate_hz: float = 400.0
    accel_noise_std_mps2: float = 0.02  # white, per sample (150 ug/sqrt(Hz) over ~200 Hz)
    accel_bias_std_mps2: float = 0.05  # turn-on bias, drawn once
    gyro_noise_std_radps: float = 0.002  # white, per sample (0.005 deg/s/sqrt(Hz) over ~200 Hz)
    gyro_bias_std_radps: float = 0.002  # turn-on bias, drawn once
    latency_s: float = 0.0  # measurement to delivery (whole steps)

    def __post_init__(self):
        _check(self, ("rate_hz",), ("accel_noise_std_mps2", "accel_bias_std_mps2",
                                    "gyro_noise_std_radps", "gyro_bias_std_radps", "latency_s"))


@dataclass(frozen=True)
class ImuSample:
    accel_B_mps2: np.ndarray  # specific force, body FLU: +g on z at rest
    gyro_B_radps: np.ndarray
    q_WB_xyzw: np.ndarray  # orientation the IMU message carries (the estimator's)


def specific_force_B(q_WB_xyzw: np.ndarray, accel_W_mps2: np.ndarray) -> np.ndarray:
    """f_B = R_WB^T (a_W - g_W), g_W = (0, 0, -g): what an accelerometer measures."""
    r_wb = rotation_from_quat(q_WB_xyzw)
    return r_wb.T @ (np.asarray(accel_W_mps2) + np.array([0.0, 0.0, GRAVITY_MPS2]))


class ImuModel:
    def __init__(self, params: ImuParams, rng: np.random.Generator):
        self.params = params
        self._rng = rng
        self.accel_bias_B_mps2 = params.accel_bias_std_mps2 * rng.normal(size=3)
        self.gyro_bias_B_radps = params.gyro_bias_std_radps * rng.normal(size=3)

    def sample(self, state: QuadState, accel_W_mps2: np.ndarray, q_est_WB_xyzw: np.ndarray) -> ImuSample:
        p = self.params
        f = specific_force_B(state.q_WB_xyzw, accel_W_mps2)
        accel = f + self.accel_bias_B_mps2 + p.accel_noise_std_mps2 * self._rng.normal(size=3)
        gyro = state.w_B_radps + self.gyro_bias_B_radps + p.gyro_noise_std_radps * self._rng.normal(size=3)
        return ImuSample(accel, gyro, q_est_WB_xyzw)


# -- flight-controller state estimate (/quad/odom) ------------------------------------


@dataclass(frozen=True)
class StateEstimateParams:
    """Errors of an EKF (PX4 EKF2 / ArduPilot EKF3 class) fusing GPS, baro, lidar and IMU."""

    horizontal_drift_std_m: float = 0.5  # GPS-grade slow wander (u-blox M8: CEP ~ 1-2.5 m)
    horizontal_drift_time_constant_s: float = 60.0
    horizontal_noise_std_m: float = 0.02  # fast part left after EKF smoothing
    vertical_drift_std_m: float = 0.03  # lidar/baro-fused height: a few cm
    vertical_drift_time_constant_s: float = 30.0
    vertical_noise_std_m: float = 0.01
    velocity_noise_std_mps: float = 0.05
    velocity_noise_time_constant_s: float = 0.2  # EKF velocity errors are coloured
    attitude_noise_std_deg: float = 0.3
    attitude_noise_time_constant_s: float = 0.5
    rate_noise_std_radps: float = 0.003  # gyro noise after the FCU's filter, white
    rate_bias_std_radps: float = 0.001  # residual gyro bias, drawn once
    latency_s: float = 0.0  # estimate time to delivery (whole steps); the stamp is the estimate's time

    def __post_init__(self):
        _check(self, (), tuple(self.__dataclass_fields__))


@dataclass(frozen=True)
class StateEstimate:
    p_W_m: np.ndarray
    v_W_mps: np.ndarray  # world ENU
    q_WB_xyzw: np.ndarray
    w_B_radps: np.ndarray

    @property
    def v_B_mps(self) -> np.ndarray:
        """Velocity in body FLU axes (what nav_msgs/Odometry's twist carries)."""
        return rotation_from_quat(self.q_WB_xyzw).T @ self.v_W_mps


class StateEstimateModel:
    """Ground truth plus the errors of :class:`StateEstimateParams`, sampled at ``dt_s``."""

    def __init__(self, params: StateEstimateParams, dt_s: float, rng: np.random.Generator):
        self.params = params
        p = params
        self._rng = rng
        self._horizontal = GaussMarkov(p.horizontal_drift_std_m, p.horizontal_drift_time_constant_s,
                                       dt_s, rng, 2)
        self._vertical = GaussMarkov(p.vertical_drift_std_m, p.vertical_drift_time_constant_s, dt_s, rng, 1)
        self._velocity = GaussMarkov(p.velocity_noise_std_mps, p.velocity_noise_time_constant_s, dt_s, rng, 3)
        self._attitude = GaussMarkov(math.radians(p.attitude_noise_std_deg), p.attitude_noise_time_constant_s,
                                     dt_s, rng, 3)
        self.rate_bias_B_radps = p.rate_bias_std_radps * rng.normal(size=3)

    def sample(self, state: QuadState) -> StateEstimate:
        p = self.params
        h = self._horizontal.step()
        v = self._vertical.step()
        noise = self._rng.normal(size=6)
        pos = state.p_W_m + np.array([h[0] + p.horizontal_noise_std_m * noise[0],
                                      h[1] + p.horizontal_noise_std_m * noise[1],
                                      v[0] + p.vertical_noise_std_m * noise[2]])
        vel = state.v_W_mps + self._velocity.step()
        e = self._attitude.step()
        # Small rotation error applied in the body frame: q_est = q_true * dq.
        q = quat_multiply(state.q_WB_xyzw, quat_from_euler(e[0], e[1], e[2]))
        q /= np.linalg.norm(q)
        rates = state.w_B_radps + self.rate_bias_B_radps + p.rate_noise_std_radps * noise[3:6]
        return StateEstimate(pos, vel, q, rates)


# -- downward lidar ---------------------------------------------------------------------


@dataclass(frozen=True)
class LidarParams:
    """LidarLite v3: 0.05-40 m, +-2.5 cm above 1 m, 100 Hz here (it can do 500 Hz)."""

    rate_hz: float = 100.0
    noise_std_m: float = 0.02
    min_range_m: float = 0.0  # readings below are reported as min_range_m (the sensor saturates)
    max_range_m: float = 40.0  # beyond: +inf (REP 117: no return)
    latency_s: float = 0.0
    field_of_view_rad: float = 0.008  # LidarLite v3 beam divergence

    def __post_init__(self):
        _check(self, ("rate_hz", "max_range_m", "field_of_view_rad"),
               ("noise_std_m", "min_range_m", "latency_s"))


def lidar_true_range_m(p_W_m: np.ndarray, q_WB_xyzw: np.ndarray, surface_height_fn,
                       raised_heights_m: tuple[float, ...] = ()) -> float:
    """Distance along body -z from the vehicle origin to the first horizontal surface it hits.

    ``surface_height_fn(p_W)`` gives the surface height under a world point and
    ``raised_heights_m`` the heights of the horizontal tops above the ground
    (the platform). The ray is intersected with each top's plane, highest
    first, and the hit kept if that top is really there; else the ground
    plane z = 0. Returns +inf when the ray points at or above the horizon.
    """
    d = -rotation_from_quat(q_WB_xyzw)[:, 2]
    if d[2] >= -1e-9:
        return math.inf
    for height in sorted(raised_heights_m, reverse=True):
        # 1 mm of slack: a vehicle resting on the top sits at its height up to rounding,
        # and must not see the ground 0.2 m below through it.
        if 0.0 < height <= p_W_m[2] + 1e-3:
            t = max(0.0, (p_W_m[2] - height) / -d[2])
            if surface_height_fn(p_W_m + d * t) >= height - 1e-9:
                return float(t)
    return float(max(p_W_m[2], 0.0) / -d[2])


class LidarModel:
    def __init__(self, params: LidarParams, rng: np.random.Generator):
        self.params = params
        self._rng = rng

    def sample(self, state: QuadState, surface_height_fn, raised_heights_m: tuple[float, ...] = ()) -> float:
        p = self.params
        r = lidar_true_range_m(state.p_W_m, state.q_WB_xyzw, surface_height_fn, raised_heights_m)
        if not math.isfinite(r) or r > p.max_range_m:
            return math.inf
        return max(p.min_range_m, r + p.noise_std_m * float(self._rng.normal()))


# -- rover GPS -----------------------------------------------------------------------------


@dataclass(frozen=True)
class RoverGpsParams:
    """A consumer GPS on the rover, reporting the landing area (platform centre)."""

    rate_hz: float = 5.0
    drift_std_m: float = 1.0
    drift_time_constant_s: float = 60.0
    noise_std_m: float = 0.3
    vertical_noise_std_m: float = 0.5
    latency_s: float = 0.2

    def __post_init__(self):
        _check(self, ("rate_hz",), ("drift_std_m", "drift_time_constant_s", "noise_std_m",
                                    "vertical_noise_std_m", "latency_s"))


class RoverGpsModel:
    def __init__(self, params: RoverGpsParams, rng: np.random.Generator):
        self.params = params
        self._rng = rng
        self._drift = GaussMarkov(params.drift_std_m, params.drift_time_constant_s,
                                  1.0 / params.rate_hz, rng, 2)

    def sample(self, p_W_m: np.ndarray) -> np.ndarray:
        p = self.params
        d = self._drift.step()
        n = self._rng.normal(size=3)
        return np.asarray(p_W_m, dtype=float) + np.array([
            d[0] + p.noise_std_m * n[0], d[1] + p.noise_std_m * n[1], p.vertical_noise_std_m * n[2]])
