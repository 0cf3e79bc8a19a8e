"""The whole simulated world, stepped at the control rate: plant, rover, disturbances, sensors.

One :class:`Simulation` is what the node wraps and what the benchmark and the
in-process tests drive. Time is an integer step count k (t_k = k dt, kept in
integer nanoseconds so stamps never drift); per step:

1. :meth:`Simulation.sense` returns the measurements stamped t_k: the state
   estimate and IMU every step (optionally delayed), lidar / truth / rover GPS / camera /
   the companion's state estimate at their rates (each rate must divide the control
   rate: checked at start-up), the delayed ones (camera, GPS, lidar, companion
   estimate) once their latency has passed, with the stamp of the instant they were taken;
2. :meth:`Simulation.step` applies a wrench for [t_k, t_k + dt): eq. (28)
   and wind, the plant, the rover, and the touchdown/crash bookkeeping.

Every random draw comes from Generators spawned from one seed
(numpy SeedSequence), one per component, so the same seed gives the same
run, and changing one sensor's noise leaves the others' draws unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from precland_common.core.rotations import quat_from_euler
from precland_common.core.validation import (
    ParameterError,
    require_finite,
    require_non_negative,
    require_positive,
)

from rover_sim.core.camera import CameraParams, CameraRenderer, CameraTiming, Frame, Motion
from rover_sim.core.disturbances import (
    PaperDisturbanceParams,
    WindModel,
    WindParams,
    paper_disturbance,
)
from rover_sim.core.mismatch import CalibrationErrorParams, ModelMismatchParams, true_camera, true_plant
from rover_sim.core.noise import DelayLine
from rover_sim.core.quadrotor import ContactEvent, Disturbance, PlantParams, QuadrotorPlant, QuadState
from rover_sim.core.rover import PlatformMotion, PlatformMotionParams, Rover, RoverParams, RoverState
from rover_sim.core.sensors import (
    CompanionEstimateModel,
    CompanionEstimateParams,
    ImuModel,
    ImuParams,
    ImuSample,
    LidarModel,
    LidarParams,
    RoverGpsModel,
    RoverGpsParams,
    StateEstimate,
    StateEstimateModel,
    StateEstimateParams,
)


@dataclass(frozen=True)
class SimParams:
    plant: PlantParams = field(default_factory=PlantParams)
    rover: RoverParams = field(default_factory=RoverParams)
    platform: PlatformMotionParams = field(default_factory=PlatformMotionParams)  # drawn per landing
    wind: WindParams = field(default_factory=WindParams)
    paper_disturbance: PaperDisturbanceParams = field(
        default_factory=lambda: PaperDisturbanceParams(enabled=False))
    imu: ImuParams = field(default_factory=ImuParams)
    estimate: StateEstimateParams = field(default_factory=StateEstimateParams)
    companion_estimate: CompanionEstimateParams = field(default_factory=CompanionEstimateParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    camera: CameraParams = field(default_factory=CameraParams)
    rover_gps: RoverGpsParams = field(default_factory=RoverGpsParams)
    # Drawn once per landing, never told to the tracker or the controller (core/mismatch.py).
    calibration: CalibrationErrorParams = field(default_factory=CalibrationErrorParams)
    mismatch: ModelMismatchParams = field(default_factory=ModelMismatchParams)
    truth_rate_hz: float = 100.0
    seed: int = 1
    initial_x_m: float = -6.0  # vehicle start, world ENU
    initial_y_m: float = 0.0
    initial_z_m: float = 0.0  # 0 = standing on the ground
    initial_yaw_deg: float = 0.0

    def __post_init__(self):
        for name in ("initial_x_m", "initial_y_m", "initial_yaw_deg"):
            require_finite(name, getattr(self, name))
        require_non_negative("initial_z_m", self.initial_z_m)
        require_non_negative("seed", self.seed)
        rate = self.plant.control_rate_hz
        rates = (("imu.rate_hz", self.imu.rate_hz), ("lidar.rate_hz", self.lidar.rate_hz),
                 ("camera.rate_hz", self.camera.rate_hz), ("rover_gps.rate_hz", self.rover_gps.rate_hz),
                 ("truth_rate_hz", self.truth_rate_hz),
                 ("companion_estimate.rate_hz", self.companion_estimate.rate_hz))
        for name, r in rates:
            require_positive(name, r)
            _whole_steps(name, rate / r, f"{r} Hz does not divide the control rate {rate} Hz")
        if self.platform.vibration_hz > rate / 4.0:
            raise ParameterError("platform.vibration_hz",
                                 f"{self.platform.vibration_hz} Hz: the {rate} Hz steps must sample it at "
                                 "least 4 times a period")
        latencies = (("camera.latency_s", self.camera.latency_s), ("lidar.latency_s", self.lidar.latency_s),
                     ("rover_gps.latency_s", self.rover_gps.latency_s), ("imu.latency_s", self.imu.latency_s),
                     ("estimate.latency_s", self.estimate.latency_s),
                     ("companion_estimate.latency_s", self.companion_estimate.latency_s))
        for name, lat in latencies:
            _whole_steps(name, lat * rate, f"{lat} s is not a whole number of {1.0 / rate} s steps",
                         zero_ok=True)

    @property
    def dt_ns(self) -> int:
        return int(round(1e9 / self.plant.control_rate_hz))

    def every(self, rate_hz: float) -> int:
        return int(round(self.plant.control_rate_hz / rate_hz))

    def steps(self, seconds: float) -> int:
        return int(round(seconds * self.plant.control_rate_hz))


def _whole_steps(name: str, ratio: float, message: str, zero_ok: bool = False) -> None:
    if abs(ratio - round(ratio)) > 1e-6 or (round(ratio) < 1 and not (zero_ok and round(ratio) == 0)):
        raise ParameterError(name, message)


@dataclass(frozen=True)
class Touchdown:
    """A contact, scored against the platform centre (platform axes: x forward, y left)."""

    t_s: float
    surface: str  # 'platform' or 'ground'
    error_platform_m: np.ndarray  # (forward, left) of the touchdown point from the platform centre
    error_m: float  # planar distance
    vertical_speed_mps: float  # relative to the surface (negative = descending)
    relative_speed_mps: float  # horizontal, relative to the surface
    tilt_deg: float
    crashed: bool
    reason: str

    def as_dict(self) -> dict:
        return {"t_s": self.t_s, "surface": self.surface,
                "x_platform_m": float(self.error_platform_m[0]),
                "y_platform_m": float(self.error_platform_m[1]),
                "error_m": self.error_m, "vertical_speed_mps": self.vertical_speed_mps,
                "relative_speed_mps": self.relative_speed_mps, "tilt_deg": self.tilt_deg,
                "crashed": self.crashed, "reason": self.reason}


@dataclass
class Measurements:
    """What the sensors deliver at t_k (None / empty when not due).

    ``estimate`` / ``imu`` are the samples delivered now, taken at
    ``estimate_stamp_ns`` / ``imu_stamp_ns`` (= stamp_ns without latency;
    None during the first latency after the start, and ``imu`` None between
    the samples of an IMU slower than the control rate). ``fcu_imu``: the
    flight controller's own IMU sample of this step (every step, no latency:
    what its attitude and climb-rate loops use, the in-process stock-FCU path
    of precland_bringup). ``companion``: the
    companion's estimates delivered now (/quad/odom_companion), each with its
    estimate's stamp; by default the same (stamp, sample) as ``estimate``.
    """

    stamp_ns: int
    estimate: StateEstimate | None
    imu: ImuSample | None
    range_m: list[tuple[int, float]]  # (stamp_ns, range)
    camera: list[tuple[int, Frame]]
    rover_gps: list[tuple[int, np.ndarray]]
    truth_due: bool
    estimate_stamp_ns: int | None = None
    imu_stamp_ns: int | None = None
    companion: list[tuple[int, StateEstimate]] = field(default_factory=list)
    fcu_imu: ImuSample | None = None


def _latest(delivered: list) -> tuple:
    """(stamp, sample) of the newest delivered sample, (None, None) when none is due yet."""
    return delivered[-1] if delivered else (None, None)


class Simulation:
    def __init__(self, params: SimParams):
        self.params = params
        # spawn(n) children are indexed: the 9th-16th (issue 13: camera timing, companion estimate,
        # lidar outliers, calibration error, model mismatch, platform motion, throttle steps, sun
        # glints) leave the first 8 unchanged.
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(params.seed).spawn(16)]
        self._rng_dist, self._rng_wind = rngs[0], rngs[1]
        self.rover = Rover(params.rover, rngs[2], motion=PlatformMotion(params.platform, rngs[13]),
                           throttle_rng=rngs[14])
        q0 = quat_from_euler(0.0, 0.0, math.radians(params.initial_yaw_deg))
        start = QuadState(p_W_m=np.array([params.initial_x_m, params.initial_y_m, params.initial_z_m]),
                          q_WB_xyzw=q0)
        if params.initial_z_m <= 0.0:
            start.p_W_m[2] = self.rover.surface_height_m(start.p_W_m)
        # The airframe and camera as they are (the nominal ones unless a spread is set); params keeps
        # the nominal ones, which CameraInfo carries.
        self.true_plant_params = true_plant(params.plant, params.mismatch, rngs[12])
        self.true_camera_params = true_camera(params.camera, params.calibration, rngs[11])
        self.plant = QuadrotorPlant(self.true_plant_params, start, self.rover.surface, 0.0)
        self.wind = WindModel(params.wind, self._rng_wind)
        dt_s = params.dt_ns * 1e-9
        self.imu = ImuModel(params.imu, rngs[3])
        self.estimator = StateEstimateModel(params.estimate, dt_s, rngs[4])
        self.lidar = LidarModel(params.lidar, rngs[5], rngs[10])
        self.companion = CompanionEstimateModel(params.companion_estimate, rngs[9])
        self.camera = CameraRenderer(self.true_camera_params, rngs[6], glint_rng=rngs[15])
        self.rover_gps = RoverGpsModel(params.rover_gps, rngs[7])
        self._camera_delay = CameraTiming(params.camera, params.dt_ns, rngs[8])
        self._lidar_delay = DelayLine(round(params.lidar.latency_s * 1e9))
        self._gps_delay = DelayLine(round(params.rover_gps.latency_s * 1e9))
        self._estimate_delay = DelayLine(round(params.estimate.latency_s * 1e9))
        self._imu_delay = DelayLine(round(params.imu.latency_s * 1e9))
        # Sampled from /quad/odom as delivered (pushed with the estimate's stamp): its latency, then
        # the companion's own.
        companion_latency_s = params.estimate.latency_s + params.companion_estimate.latency_s
        self._companion_delay = DelayLine(round(companion_latency_s * 1e9))
        self._every_companion = params.every(params.companion_estimate.rate_hz)
        self._every_imu = params.every(params.imu.rate_hz)
        self._every_camera = params.every(params.camera.rate_hz)
        self._every_lidar = params.every(params.lidar.rate_hz)
        self._every_gps = params.every(params.rover_gps.rate_hz)
        self._every_truth = params.every(params.truth_rate_hz)
        self.k = 0
        self.touchdowns: list[Touchdown] = []
        self._n_contacts = 0
        self.last_wind_W_mps = np.zeros(3)

    @property
    def t_ns(self) -> int:
        return self.k * self.params.dt_ns

    @property
    def t_s(self) -> float:
        return self.t_ns * 1e-9

    @property
    def truth(self) -> QuadState:
        return self.plant.state

    @property
    def rover_state(self) -> RoverState:
        return self.rover.state

    @property
    def camera_latency_s(self) -> float:
        """This landing's camera lag, exposure to delivery (drawn per landing; jitter and drift
        come on top): the true offset of images stamped on arrival, never told to the tracker."""
        return self._camera_delay.params.latency_s

    @property
    def crash(self) -> ContactEvent | None:
        return self.plant.crash

    @property
    def landing(self) -> Touchdown | None:
        """The last touchdown: where the vehicle came to rest (what a landing is scored on).

        A vehicle that touches, lifts off (a hop on the gear, or a go-around) and
        touches again is scored where it stays, not where it first touched.
        """
        return self.touchdowns[-1] if self.touchdowns else None

    def sense(self) -> Measurements:
        """Measurements at t_k; call once per step, before :meth:`step`."""
        k, t = self.k, self.t_ns
        s = self.plant.state
        est = self.estimator.sample(s)
        # Drawn every step whatever the delivered rate, so a slower /quad/imu leaves every other
        # random stream (and the flight controller's own IMU) as it was.
        fcu_imu = self.imu.sample(s, self.plant.last_accel_W_mps2, est.q_WB_xyzw)
        imu = fcu_imu if k % self._every_imu == 0 else None
        est_stamp, imu_stamp = t, (t if imu is not None else None)
        if self._estimate_delay.latency_ns:
            self._estimate_delay.push(t, est)
            est_stamp, est = _latest(self._estimate_delay.pop_due(t))
        if self._imu_delay.latency_ns:
            if imu is not None:
                self._imu_delay.push(t, imu)
            imu_stamp, imu = _latest(self._imu_delay.pop_due(t))
        if est is not None and (est_stamp // self.params.dt_ns) % self._every_companion == 0:
            self._companion_delay.push(est_stamp, self.companion.sample(est))
        if k % self._every_lidar == 0:
            self._lidar_delay.push(t, self.lidar.sample(s, self.rover.surface_height_m,
                                                        (self.rover.platform_top(),)))
        if k % self._every_camera == 0:
            self._camera_delay.push(t, self._render(s, t * 1e-9))
        if k % self._every_gps == 0:
            self._gps_delay.push(t, self.rover_gps.sample(self.rover.platform_center_W_m()))
        return Measurements(t, est, imu, self._lidar_delay.pop_due(t), self._camera_delay.pop_due(t),
                            self._gps_delay.pop_due(t), k % self._every_truth == 0, est_stamp, imu_stamp,
                            self._companion_delay.pop_due(t), fcu_imu)

    def _render(self, s: QuadState, t_s: float) -> Frame:
        """The camera frame of instant t_s (the middle of its exposure), with the motion that blurs
        it and the platform that carries glints."""
        beacon = self.rover.beacon_W_m()
        motion = platform = None  # built only for the models that use them (blur, glints)
        if self.camera.params.exposure_s > 0.0:
            motion = Motion(s.v_W_mps, s.w_B_radps, self.rover.platform_velocity_W_mps(beacon))
        if self.camera.glints is not None:
            platform = self.rover.platform_pose()
        return self.camera.render(s.p_W_m, s.q_WB_xyzw, beacon, self.camera.beacon_shown(t_s), t_s,
                                  motion, platform)

    def disturbance(self) -> Disturbance:
        t = self.t_s
        d = paper_disturbance(t, self.params.paper_disturbance, self._rng_dist)
        self.last_wind_W_mps = self.wind.sample(t, self.params.dt_ns * 1e-9)
        return Disturbance(accel_z_mps2=float(d[0]), ang_accel_B_radps2=d[1:],
                           wind_W_mps=self.last_wind_W_mps)

    def step(self, u: np.ndarray) -> list[Touchdown]:
        """Apply wrench u over [t_k, t_k + dt); returns the touchdowns that happened in it."""
        self.plant.step(u, self.disturbance())
        new = []
        for ev in self.plant.contacts[self._n_contacts:]:
            new.append(self._score(ev))
        self._n_contacts = len(self.plant.contacts)
        self.touchdowns.extend(new)
        self.rover.step(self.params.dt_ns * 1e-9)
        self.k += 1
        return new

    def _score(self, ev: ContactEvent) -> Touchdown:
        err = self.rover.to_platform_frame(ev.p_W_m, ev.t_s)
        sv = (self.rover.platform_velocity_W_mps(ev.p_W_m) if ev.surface == "platform" else np.zeros(3))
        rel = math.hypot(ev.v_W_mps[0] - sv[0], ev.v_W_mps[1] - sv[1])
        return Touchdown(ev.t_s, ev.surface, err, float(math.hypot(err[0], err[1])), ev.vertical_speed_mps,
                         rel, ev.tilt_deg, ev.crashed, ev.reason)
