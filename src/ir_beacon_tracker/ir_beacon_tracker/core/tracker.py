"""The whole tracker: frame -> detection -> measurement -> filter -> estimate (no ROS).

Per camera frame (stamp t; exposure at t - t_d on the odometry clock, t_d the
camera time offset, estimated online, see "Time offset" below):

1. The frame waits until the odometry history covers t_p = t - t_d_hat (the
   image arrives after its exposure; odometry may still be in flight), then
   the vehicle state at t_p is interpolated (or carried forward from the newest sample by
   up to ``odom_max_extrapolation_s``: a lockstep simulator with zero camera
   latency publishes the image before that step's odometry and waits for our
   answer). Frames with no vehicle state, the wrong size or
   type, or a stamp not after the previous frame are *rejected*: no output.
2. The filter is reset when no detection has been accepted for
   ``reset_timeout_s``; otherwise it is predicted to t with the vehicle's
   motion since the previous frame: integrated from the IMU (``motion_input``
   'imu', where /quad/imu covers the interval), else from the odometry's
   velocity (core/kalman.py says why the IMU).
3. Each blob is back-projected with the plane height (lidar or altitude) and
   its measurement covariance. Tracking: the blob with the smallest innovation
   d^2 inside the chi-square gate is fused. Empty filter: the most confident
   blob starts it.
4. Switching: while the main filter gates every blob out, a candidate filter
   tracks them (the most confident one starts it, later ones are gated against
   it, a miss restarts it). Once it has fused ``switch_detections`` detections
   in a row it becomes the main filter (we were locked on the wrong source, or
   the first lock was poor) - unless that means the target braked harder than
   ``target_max_accel_mps2`` since the last fusion: the usual distractors
   stand still, and a hidden moving beacon must not hand over to one of them.
   A source that does not move consistently never takes over.
5. Initialisation window: after a (re)start the filter publishes nothing until
   ``init_detections`` detections are fused within ``init_window_s``; a window
   that runs out restarts it.
6. An estimate is output while tracking, also for frames without a fused
   detection (prediction only) until the reset timeout. The filter lives at
   t_p; the estimate is carried to the frame's stamp t (the node publishes
   it with that stamp).

Time offset. A Pixy sends no exposure time, so real images are stamped on
arrival, 20-60 ms after the exposure, and the offset drifts. t_d is
estimated online by core/time_offset.py from the detections themselves
(prior ``time_offset_initial_s`` +- ``time_offset_sigma_s``, random walk
``time_offset_random_walk_s_per_sqrt_s``, bounds ``time_offset_min_s`` ..
``time_offset_max_s``; ``time_offset_estimation`` false keeps the prior
value). Its uncertainty enters every measurement: with G = d(point)/d(pairing
instant) (the vehicle turning and climbing under a fixed pixel, from the
odometry) R grows by sigma_td^2 G G^T, and per-frame jitter
(``timestamp_sigma_s``) by sigma_j^2 h h^T with h = G - v_rel (the point and
the frame's instant both move). So an offset not yet known widens the gate
instead of rejecting the beacon. The estimate belongs to the camera, not to
a track: it survives filter resets. Every FrameResult reports it
(``time_offset_s``, ``time_offset_sigma_s``). When a completed segment moves
the estimate away from the value the track was built with (by more than
REPLAY_MIN_SHIFT_S and twice its new sigma), the filter is rebuilt from the
detections of the last REPLAY_WINDOW_S, re-paired with the new offset: a
track started while the vehicle rocked at several rad/s with the prior's
40 ms where the truth was 0 had a relative velocity 7 m/s wrong and would
have flown the vehicle away from the beacon.

The tracker guards its own state: a filter state or covariance that is not
finite (an overflow no plausibility check upstream caught) resets the filter
to EMPTY, is reported in the frame's ``filter_reset`` and never reaches an
estimate. These guards only read the normal path's numbers, so a normal
frame is processed bit for bit as without them.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import math
from dataclasses import dataclass, field

import numpy as np
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.rotations import rotation_from_quat
from precland_common.core.state import VehicleState
from precland_common.core.validation import (
    ParameterError,
    require_in_range,
    require_non_negative,
    require_positive,
)

from ir_beacon_tracker.core import kalman
from ir_beacon_tracker.core.detection import Blob, DetectionResult, DetectorParams, detect_blobs
from ir_beacon_tracker.core.geometry import (
    PlaneHeight,
    PositionMeasurement,
    intersect_plane,
    measurement_from_ray,
    plane_height_from_lidar,
    plane_point_rate,
)
from ir_beacon_tracker.core.history import ImuHistory, ImuSample, OdomHistory, RangeHistory, RangeSample
from ir_beacon_tracker.core.time_offset import Detection, TimeOffsetEstimator, TimeOffsetParams

REPLAY_MIN_SHIFT_S = 0.005  # an offset correction below this is not worth rebuilding the track
REPLAY_WINDOW_S = 0.6  # frames kept for a rebuild (inside the 1 s odometry history)
MOTION_INPUTS = ("imu", "odometry")


@dataclass(frozen=True)
class TrackerParams:
    # Measurement model.
    pixel_sigma_px: float = 0.5
    attitude_sigma_rad: float = 0.01
    timestamp_sigma_s: float = 0.01  # stamp jitter the offset cannot explain (Pixy on I2C: 0.006; tuned)
    range_sigma_m: float = 0.03
    range_max_age_s: float = 0.05
    altitude_sigma_m: float = 0.5  # fallback without a lidar sample
    beacon_plane_z_m: float = 0.2  # map altitude of the beacon plane, for the fallback
    platform_height_m: float = 0.2
    platform_length_m: float = 0.95
    platform_width_m: float = 0.75
    heading_min_speed_mps: float = 0.3  # target speed above which its heading orients the platform
    # Process model (core/kalman.py).
    target_accel_sigma_horizontal_mps2: float = 0.5  # std of the target's acceleration (tuned, README)
    target_accel_sigma_vertical_mps2: float = 0.1
    target_accel_time_constant_s: float = 1.0  # how long a manoeuvre lasts (Singer model)
    # Across the target's track (a turn's centripetal acceleration, core/kalman.py): its std and
    # how long a turn lasts; 0 s = Singer on every axis, the default: the turn model (8 s) tracks
    # turns better but landed fewer 10 m/s landings in the closed loop (14/50 against 22/50 on
    # evaluation seeds, README issue 17), 2 m/s alike (3.9 against 4.4 cm).
    target_turn_accel_sigma_mps2: float = 1.0
    target_turn_time_constant_s: float = 0.0
    # The vehicle's motion between frames: 'imu' integrates /quad/imu where it covers the interval
    # (else the odometry's velocity, counted); 'odometry' always the odometry's velocity.
    motion_input: str = "imu"
    imu_accel_error_sigma_mps2: float = 0.15  # world-axes IMU acceleration error: bias + attitude error x g
    imu_accel_error_time_constant_s: float = 30.0  # it drifts slowly (temperature, attitude error)
    imu_accel_noise_mps2_per_sqrt_hz: float = 0.004  # accelerometer white noise (MPU-6000: 400 ug/sqrt(Hz))
    # A longer gap between IMU samples (or from the last to the interval's end: a MAVLink IMU arrives
    # 10-30 ms late, the last sample is held) and the interval's motion comes from the odometry.
    imu_max_gap_s: float = 0.05
    vehicle_velocity_sigma_mps: float = 0.2  # std of the odometry velocity error (the EKF's own figure)
    vehicle_velocity_time_constant_s: float = 2.0  # its correlation time (EKF velocity errors: seconds)
    initial_target_speed_sigma_mps: float = 3.0
    # A track lost (reset timeout) at most this long ago gives the next track its velocity and
    # acceleration as the prior, predicted by the process model; 0 = off (start from rest, +-3 m/s).
    velocity_prior_max_age_s: float = 3.0
    # Gating, initialisation, reset.
    gate_chi2: float = 11.34  # 3 dof, 99 %
    switch_detections: int = 25  # consistent detections of a gated-out source before switching to it
    target_max_accel_mps2: float = 1.0  # braking bound: a switch may not imply harder braking
    init_detections: int = 10  # 0.2 s at 50 Hz: longer than a sun glint (0.1 s)
    init_window_s: float = 0.5
    reset_timeout_s: float = 1.0
    # Synchronisation with odometry.
    odom_history_s: float = 1.0
    odom_max_gap_s: float = 0.1
    odom_max_extrapolation_s: float = 0.005  # frames newer than the odometry by up to this are processed
    max_pending_frames: int = 3
    # Camera time offset t_d = image stamp - exposure instant (odometry clock), estimated online.
    # The defaults are the paper's camera: a Pixy read by a companion, stamped on arrival 20-60 ms
    # after the exposure. A camera stamped at exposure learns t_d = 0 from the same prior (README).
    time_offset_estimation: bool = True  # False: t_d stays at time_offset_initial_s
    time_offset_initial_s: float = 0.04  # prior mean (stamped at exposure: 0; on arrival: the pipeline lag)
    time_offset_sigma_s: float = 0.02  # prior sigma
    time_offset_min_s: float = -0.05
    time_offset_max_s: float = 0.15
    time_offset_random_walk_s_per_sqrt_s: float = 0.0005  # how fast the offset may drift

    def __post_init__(self):
        for name in ("pixel_sigma_px", "range_sigma_m", "range_max_age_s", "altitude_sigma_m",
                     "platform_length_m", "platform_width_m", "heading_min_speed_mps",
                     "initial_target_speed_sigma_mps", "target_max_accel_mps2",
                     "gate_chi2", "init_window_s", "reset_timeout_s", "odom_history_s", "odom_max_gap_s",
                     "target_accel_sigma_horizontal_mps2", "target_accel_sigma_vertical_mps2",
                     "target_accel_time_constant_s", "vehicle_velocity_time_constant_s",
                     "imu_accel_error_time_constant_s", "imu_max_gap_s"):
            require_positive(name, getattr(self, name))
        for name in ("attitude_sigma_rad", "timestamp_sigma_s", "platform_height_m",
                     "vehicle_velocity_sigma_mps", "odom_max_extrapolation_s", "time_offset_sigma_s",
                     "time_offset_random_walk_s_per_sqrt_s", "velocity_prior_max_age_s",
                     "target_turn_accel_sigma_mps2", "target_turn_time_constant_s",
                     "imu_accel_error_sigma_mps2", "imu_accel_noise_mps2_per_sqrt_hz"):
            require_non_negative(name, getattr(self, name))
        if self.motion_input not in MOTION_INPUTS:
            raise ParameterError("motion_input", f"must be one of {', '.join(MOTION_INPUTS)}, "
                                                 f"got {self.motion_input!r}")
        if not isinstance(self.time_offset_estimation, bool):
            raise ParameterError("time_offset_estimation",
                                 f"must be true or false, got {self.time_offset_estimation!r}")
        require_in_range("time_offset_min_s", self.time_offset_min_s, -0.5, self.time_offset_max_s)
        # The estimator pairs each image with the odometry at every offset in the bounds: the
        # history must hold them all (with a margin for the odometry still in flight).
        require_in_range("time_offset_max_s", self.time_offset_max_s - self.time_offset_min_s, 0.0,
                         self.odom_history_s - 0.1)
        require_in_range("time_offset_initial_s", self.time_offset_initial_s, self.time_offset_min_s,
                         self.time_offset_max_s)
        require_in_range("beacon_plane_z_m", self.beacon_plane_z_m, -1000.0, 10000.0)
        for name in ("switch_detections", "init_detections", "max_pending_frames"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ParameterError(name, f"must be an integer >= 1, got {value!r}")
        if self.switch_detections < self.init_detections:
            raise ParameterError("switch_detections", "must be >= init_detections")
        if self.init_window_s >= self.reset_timeout_s:
            raise ParameterError("init_window_s", "must be shorter than reset_timeout_s")


class Phase(enum.Enum):
    EMPTY = "empty"
    INITIALISING = "initialising"
    TRACKING = "tracking"


@dataclass(frozen=True)
class CameraFrame:
    t_s: float
    image: np.ndarray
    camera: CameraModel
    key: int = 0  # caller's handle (the node: the stamp in ns), returned in the result


@dataclass(frozen=True)
class TargetEstimate:
    t_s: float
    p_rel_W_m: np.ndarray  # target - vehicle, ENU axes
    v_rel_W_mps: np.ndarray  # v_target - v_vehicle (true), ENU axes
    v_target_W_mps: np.ndarray  # the target's own velocity: v_rel + the odometry's (with its error)
    P_p_m2: np.ndarray  # 3x3
    P_v_rel_m2ps2: np.ndarray  # 3x3
    a_target_W_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    b_accel_W_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))  # IMU acceleration error
    turn_rate_radps: float | None = None  # (v x a)_z / |v|^2; None while the target is too slow
    turn_rate_var_rad2ps2: float = math.inf


@dataclass(frozen=True)
class FrameResult:
    t_s: float
    rejected: str | None  # reason, or None when the frame was processed
    visible: bool = False  # a detection was fused in this frame
    estimate: TargetEstimate | None = None
    phase: Phase = Phase.EMPTY
    blobs: tuple[Blob, ...] = ()
    frame_note: str | None = None  # 'saturated', 'too_many_candidates', 'gated', 'restarted', ...
    plane: PlaneHeight | None = None
    key: int = 0
    fused_uv_px: np.ndarray | None = None  # pixel of the fused blob when visible
    filter_reset: str | None = None  # 'filter_reset_nonfinite' / '_linalg': the filter was emptied
    time_offset_s: float | None = None  # camera time offset estimate t_d after this frame
    time_offset_sigma_s: float | None = None


@dataclass(frozen=True)
class _Candidate:
    """One back-projected blob: the measurement and how it moves with the pairing instant."""

    blob: Blob
    n_C: np.ndarray  # undistorted normalised coordinates of the blob
    meas: PositionMeasurement
    plane: PlaneHeight
    G_mps: np.ndarray  # d(measured point)/d(pairing time), ENU axes


@dataclass(frozen=True)
class _LostTrack:
    """The target's own velocity and acceleration when its track timed out (a velocity prior)."""

    t_s: float
    x_va: np.ndarray  # [v_T (3), a_T (3)]
    P_va: np.ndarray  # 6x6


@dataclass
class _FilterState:
    x: np.ndarray = field(default_factory=lambda: np.zeros(kalman.N))
    P: np.ndarray = field(default_factory=lambda: np.eye(kalman.N))
    t_s: float = -math.inf
    phase: Phase = Phase.EMPTY
    t_last_fused_s: float = -math.inf
    t_init_start_s: float = -math.inf
    n_init: int = 0  # detections fused since the start
    P_v_fused: np.ndarray = field(default_factory=lambda: np.eye(3))  # velocity covariance at last fusion


def _estimate_is_finite(e: TargetEstimate) -> bool:
    arrays = (e.p_rel_W_m, e.v_rel_W_mps, e.v_target_W_mps, e.P_p_m2, e.P_v_rel_m2ps2, e.a_target_W_mps2,
              e.b_accel_W_mps2)
    return all(bool(np.all(np.isfinite(a))) for a in arrays) and (
        e.turn_rate_radps is None or math.isfinite(e.turn_rate_radps))


class BeaconTracker:
    """Owns the odometry/range histories, pending frames, the filter state and the time offset."""

    def __init__(self, params: TrackerParams, detector: DetectorParams, mount: CameraMount,
                 wait_for_imu: bool = False):
        self.odom = OdomHistory(params.odom_history_s, params.odom_max_gap_s, params.odom_max_extrapolation_s)
        self.imu = ImuHistory(params.odom_history_s, params.imu_max_gap_s)
        self.ranges = RangeHistory(params.range_max_age_s * 4.0 + 0.1)
        self.motion_from_odometry = 0  # predictions with motion_input 'imu' that had no IMU to use
        # Lockstep simulation (the node's lockstep_answer_slack_s >= 0): a frame also waits for the
        # IMU (_processable), so the result never depends on which stream arrived first. Not on a
        # vehicle: the IMU comes over MAVLink 10-30 ms late, and the estimate would wait for it.
        self.wait_for_imu = wait_for_imu
        self._pending: list[CameraFrame] = []
        self._f = _FilterState()
        self._cand: _FilterState | None = None  # track of what the main filter gates out
        self._lost: _LostTrack | None = None  # the last track that timed out (velocity prior)
        self._t_last_frame_s = -math.inf
        # (frame, its blobs) of the last REPLAY_WINDOW_S, for a rebuild after an offset correction
        self._recent: collections.deque[tuple[CameraFrame, tuple]] = collections.deque()
        self._replaying = False
        self._td_track_s: float | None = None  # the offset the current track was built with
        self.replays = 0
        self._set(params, detector, mount)
        self.offset = TimeOffsetEstimator(self._offset_params(params), params.time_offset_estimation)

    # Fields that size the histories: fixed for the tracker's life (read-only parameters).
    HISTORY_FIELDS = ("odom_history_s", "odom_max_gap_s", "odom_max_extrapolation_s", "range_max_age_s",
                      "imu_max_gap_s")

    @staticmethod
    def _offset_params(p: TrackerParams) -> TimeOffsetParams:
        return TimeOffsetParams(p.time_offset_initial_s, p.time_offset_sigma_s, p.time_offset_min_s,
                                p.time_offset_max_s, p.time_offset_random_walk_s_per_sqrt_s)

    def _set(self, params: TrackerParams, detector: DetectorParams, mount: CameraMount) -> None:
        model = kalman.ProcessModel(params.target_accel_sigma_horizontal_mps2,
                                    params.target_accel_sigma_vertical_mps2,
                                    params.target_accel_time_constant_s,
                                    params.vehicle_velocity_sigma_mps,
                                    params.vehicle_velocity_time_constant_s,
                                    params.imu_accel_error_sigma_mps2,
                                    params.imu_accel_error_time_constant_s,
                                    params.imu_accel_noise_mps2_per_sqrt_hz,
                                    params.target_turn_accel_sigma_mps2,
                                    params.target_turn_time_constant_s,
                                    params.heading_min_speed_mps)
        self.params, self.detector, self.mount, self.model = params, detector, mount, model

    def reconfigure(self, params: TrackerParams, detector: DetectorParams, mount: CameraMount) -> None:
        """New measurement/process-model parameters, detector or mount while tracking.

        The filter state (estimate, covariance, phase, time offset), the histories and pending
        frames are kept: the next frame is processed with the new values (the offset is moved into
        new bounds; with the estimation switched off it is set to ``time_offset_initial_s``). The
        history sizes cannot change.
        """
        for name in self.HISTORY_FIELDS:
            if getattr(params, name) != getattr(self.params, name):
                raise ValueError(f"{name} cannot change while running")
        self._set(params, detector, mount)
        self.offset.reconfigure(self._offset_params(params), params.time_offset_estimation)

    # --- inputs -----------------------------------------------------------------------------
    def add_odom(self, sample: VehicleState) -> tuple[bool, list[FrameResult]]:
        """Store a vehicle sample; returns (accepted, results of frames it made processable)."""
        if not self.odom.add(sample):
            return False, []
        return True, self._drain()

    def add_imu(self, sample: ImuSample) -> tuple[bool, list[FrameResult]]:
        """Store an IMU sample (body FLU specific force); returns (accepted: False if not finite or
        out of range, results of frames it made processable)."""
        if not self.imu.add(sample):
            return False, []
        return True, self._drain()

    def add_range(self, sample: RangeSample, min_range_m: float, max_range_m: float) -> bool:
        return self.ranges.add(sample, min_range_m, max_range_m)

    def submit_frame(self, frame: CameraFrame) -> list[FrameResult]:
        """Queue a frame; returns the results of every frame processed now (maybe none yet)."""
        reason = self._check_frame(frame)
        if reason is not None:
            return [FrameResult(frame.t_s, reason, key=frame.key)]
        oldest = self.odom.oldest_t_s
        if oldest is not None and frame.t_s - self._offset_s() < oldest:
            return [FrameResult(frame.t_s, "no_vehicle_state", key=frame.key)]
        self._pending.append(frame)
        self._pending.sort(key=lambda f: f.t_s)
        results = []
        while len(self._pending) > self.params.max_pending_frames:
            # The newest goes: the queue keeps the frames the odometry reaches first, so a frame
            # stamped far ahead (a wrong clock) is always the first to go and can never push out
            # the good frames behind it (dropping the oldest let three such frames blind us).
            dropped = self._pending.pop()
            results.append(FrameResult(dropped.t_s, "no_vehicle_state", key=dropped.key))
        return results + self._drain()

    @property
    def phase(self) -> Phase:
        return self._f.phase

    @property
    def time_offset(self) -> tuple[float, float]:
        """(t_d, its sigma) in s: image stamp minus exposure instant on the odometry clock."""
        return self.offset.value_s, self.offset.sigma_s

    def reset(self) -> None:
        """Empty the filter; the time offset is kept (a property of the camera, not of a track)."""
        self._f = _FilterState()
        self._cand = None

    def _offset_s(self) -> float:
        return self.offset.value_s

    # --- processing -------------------------------------------------------------------------
    def _check_frame(self, frame: CameraFrame) -> str | None:
        img, cam = frame.image, frame.camera
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 2:
            return "image_type"
        if img.shape != (cam.height_px, cam.width_px):
            return "image_size"
        if not math.isfinite(frame.t_s):
            return "bad_stamp"
        return None

    def _processable(self, frame: CameraFrame) -> bool:
        """The odometry covers the frame's pairing instant and (wait_for_imu, motion_input 'imu',
        the IMU alive) the IMU every instant its processing integrates to, so the result never
        depends on which of the two streams arrived first (lockstep stays exact)."""
        t_p = frame.t_s - self._offset_s()
        if not self.odom.covers(t_p):
            return False
        if not self.wait_for_imu or self.params.motion_input != "imu":
            return True
        return self.imu.covers(max(t_p, frame.t_s), self.odom.latest_t_s)

    def _drain(self) -> list[FrameResult]:
        results = []
        while self._pending and self._processable(self._pending[0]):
            results.append(self.process_frame(self._pending.pop(0)))
        return results

    def process_frame(self, frame: CameraFrame) -> FrameResult:
        """Process one frame now (the odometry must already cover its pairing instant)."""
        try:
            result = self._process(frame)
            if self._needs_replay():
                result = dataclasses.replace(self._replay(), key=frame.key)
        except np.linalg.LinAlgError:
            # A singular innovation covariance: only a broken state gets here. Start again.
            self.reset()
            result = FrameResult(frame.t_s, None, key=frame.key, filter_reset="filter_reset_linalg")
        td, sigma = self.time_offset
        return dataclasses.replace(result, time_offset_s=td, time_offset_sigma_s=sigma)

    def _remember(self, frame: CameraFrame, detection: DetectionResult) -> None:
        self._recent.append((frame, detection.blobs))
        while self._recent and self._recent[0][0].t_s < frame.t_s - REPLAY_WINDOW_S:
            self._recent.popleft()

    def _needs_replay(self) -> bool:
        if self._td_track_s is None or self._f.phase is Phase.EMPTY:
            return False
        shift = abs(self.offset.value_s - self._td_track_s)
        return shift > max(REPLAY_MIN_SHIFT_S, 2.0 * self.offset.sigma_s)

    def _replay(self) -> FrameResult:
        """Rebuild the filter from the recent frames with the current offset (module docstring);
        the result of the newest frame, as if it had been processed with that offset."""
        self.replays += 1
        frames = list(self._recent)
        self.reset()
        self._t_last_frame_s = -math.inf
        self._replaying = True
        try:
            result = None
            for frame, blobs in frames:
                result = self._process(frame, blobs)
        finally:
            self._replaying = False
        return result

    def _state_is_finite(self, state: _FilterState | None) -> bool:
        return state is None or bool(np.all(np.isfinite(state.x)) and np.all(np.isfinite(state.P)))

    def _guard_state(self) -> str | None:
        """Reset a non-finite main filter (and drop a non-finite candidate); the reason, or None."""
        if not self._state_is_finite(self._cand):
            self._cand = None
        if self._f.phase is not Phase.EMPTY and not self._state_is_finite(self._f):
            self.reset()
            return "filter_reset_nonfinite"
        return None

    def _process(self, frame: CameraFrame, blobs: tuple | None = None) -> FrameResult:
        """One frame through the filter; ``blobs``: its detection already made (a replay)."""
        reason = self._check_frame(frame)
        if reason is not None:
            return FrameResult(frame.t_s, reason, key=frame.key)
        t = frame.t_s
        if t <= self._t_last_frame_s:
            return FrameResult(t, "out_of_order", key=frame.key)
        td_used = self._offset_s()
        t_p = t - td_used  # the odometry instant this image is paired with
        vehicle = self.odom.at(t_p)
        if vehicle is None:
            return FrameResult(t, "no_vehicle_state", key=frame.key)
        self._t_last_frame_s = t
        p, f = self.params, self._f

        # Timeouts count on the stamps (frame to frame), the filter lives at the pairing instants.
        if f.phase is not Phase.EMPTY and t - f.t_last_fused_s > p.reset_timeout_s:
            if f.phase is Phase.TRACKING:
                self._lost = self._lost_track(f)
            self.reset()
            f = self._f
        if f.phase is Phase.INITIALISING and t - f.t_init_start_s > p.init_window_s:
            self.reset()
            f = self._f
        if f.phase is not Phase.EMPTY:
            self._predict(t_p, vehicle)
        filter_reset = self._guard_state()
        f = self._f

        if blobs is None:
            detection = detect_blobs(frame.image, self.detector, self._camera_height_m(t_p))
            if not self._replaying:
                self._remember(frame, detection)
        else:
            detection = DetectionResult(blobs, None, len(blobs))
        note = detection.refused
        R_WB = rotation_from_quat(vehicle.q_WB_xyzw)
        measurements = []
        plane = None
        for blob in detection.blobs:
            item = self._measure(blob, frame.camera, vehicle, R_WB)
            if item is not None:
                measurements.append(item)
        visible, fused = False, None
        if measurements:
            if f.phase is Phase.EMPTY:
                fused = measurements[0]
                plane = fused.plane
                self._start(t_p, t, fused.meas, vehicle)
                visible, note = True, "started"
            else:
                best = self._best_in_gate(f, measurements, vehicle)
                if best is not None:
                    self._fuse(f, t, best[1])
                    fused, plane = best[0], best[0].plane
                    self._cand = None
                    visible = True
                else:
                    note = "gated"
                    switched = self._feed_candidate(t_p, t, vehicle, measurements)
                    if switched is not None:
                        fused, plane = switched, switched.plane
                        visible, note = True, "switched"
        if fused is None and note == "gated" and len(measurements) == 1:
            fused_or_only = measurements[0]  # gated, maybe by a wrong offset: the search can tell
        else:
            fused_or_only = fused
        if self._replaying:
            pass  # the offset has seen these detections already
        elif fused_or_only is not None:
            R_xy = fused_or_only.meas.R_m2[:2, :2]
            sigma_m = max(math.sqrt(0.5 * float(R_xy[0, 0] + R_xy[1, 1])), 0.01)
            self.offset.add(Detection(t, fused_or_only.n_C, fused_or_only.plane.height_m, sigma_m),
                            self.odom, self.mount)
        else:
            self.offset.add(None, self.odom, self.mount, t)
        filter_reset = self._guard_state() or filter_reset
        f = self._f
        self._td_track_s = td_used if f.phase is not Phase.EMPTY else None
        estimate = self._estimate(t, t_p, vehicle) if f.phase is Phase.TRACKING else None
        if estimate is not None and not _estimate_is_finite(estimate):
            self.reset()
            f, estimate, visible, filter_reset = self._f, None, False, "filter_reset_nonfinite"
        return FrameResult(t, None, visible, estimate, f.phase, detection.blobs, note, plane, frame.key,
                           None if fused is None else fused.blob.uv_px, filter_reset)

    def _camera_height_m(self, t: float) -> float | None:
        """Camera above the surface under the vehicle (lidar, no tilt correction), for the blob-size gate.

        Where the lidar sees the ground beside the platform this is the larger height,
        so the area limit errs on the strict side.
        """
        rng = self.ranges.nearest(t, self.params.range_max_age_s)
        if rng is None:
            return None
        return max(float(rng.range_m) + float(self.mount.p_BC_B[2]), 0.05)

    def _plane_height(self, t: float, vehicle: VehicleState, R_WB: np.ndarray,
                      beacon_xy: np.ndarray | None) -> PlaneHeight | None:
        p = self.params
        rng = self.ranges.nearest(t, p.range_max_age_s)
        if rng is not None:
            plane = plane_height_from_lidar(rng.range_m, R_WB, beacon_xy, p.platform_height_m,
                                            p.platform_length_m, p.platform_width_m, p.range_sigma_m,
                                            self._platform_heading(vehicle.v_W_mps))
            if plane is not None:
                return plane
        h = float(vehicle.p_W_m[2]) - p.beacon_plane_z_m
        return PlaneHeight(h, p.altitude_sigma_m, "altitude") if h > 0.0 else None

    def _platform_heading(self, v_V_W_mps: np.ndarray) -> np.ndarray | None:
        """Unit vector of the rover's direction of travel, if it is moving clearly enough
        (its velocity: the filter's relative one plus the vehicle's, ``v_V_W_mps``)."""
        f = self._f
        if f.phase is Phase.EMPTY:
            return None
        v_xy = f.x[3:5] + v_V_W_mps[:2]
        speed = float(np.linalg.norm(v_xy))
        sigma = math.sqrt(max(f.P[3, 3], f.P[4, 4]))
        if speed < self.params.heading_min_speed_mps or speed < 3.0 * sigma:
            return None
        return v_xy / speed

    def _measure(self, blob: Blob, camera: CameraModel, vehicle: VehicleState,
                 R_WB: np.ndarray) -> _Candidate | None:
        p = self.params
        n_C = camera.pixels_to_normalised(blob.uv_px)[0]
        # First pass assumes the lidar sees the platform top, to place the beacon; the
        # second pass uses that place to decide what the lidar hit.
        first = self._plane_height(vehicle.t_s, vehicle, R_WB, None)
        if first is None:
            return None
        p_first = intersect_plane(n_C, R_WB, self.mount, first.height_m)
        if p_first is None:
            return None
        plane = self._plane_height(vehicle.t_s, vehicle, R_WB, p_first[:2])
        if plane is None:
            return None
        meas = measurement_from_ray(n_C, R_WB, camera, self.mount, plane.height_m, p.pixel_sigma_px,
                                    plane.sigma_m, p.attitude_sigma_rad)
        if meas is None:
            return None
        G = plane_point_rate(n_C, R_WB, vehicle.w_B_radps, float(vehicle.v_W_mps[2]), self.mount,
                             plane.height_m)
        if G is None or not (np.all(np.isfinite(meas.p_rel_W_m)) and np.all(np.isfinite(meas.R_m2))
                             and np.all(np.isfinite(G))):
            return None  # e.g. absurd intrinsics: never into the filter
        return _Candidate(blob, n_C, meas, plane, G)

    def _timed(self, state: _FilterState, item: _Candidate,
               vehicle: VehicleState) -> tuple[np.ndarray, np.ndarray]:
        """(z, R) of one blob against one filter, R with the timing terms (module docstring):
        the offset's sigma moves the point by G per second; per-frame jitter moves the point
        and the frame's instant, hence the predicted relative motion: h = G - v_rel."""
        h = item.G_mps - state.x[kalman.V_REL]
        R = (item.meas.R_m2 + self.offset.var_s2 * np.outer(item.G_mps, item.G_mps)
             + self.params.timestamp_sigma_s ** 2 * np.outer(h, h))
        return item.meas.p_rel_W_m, R

    def _new_state(self, t: float, t_stamp: float, meas: PositionMeasurement,
                   vehicle: VehicleState) -> _FilterState:
        """A filter at pairing instant t started by the frame stamped t_stamp: the target at rest
        (+- initial_target_speed_sigma_mps), so v_rel = -v_vehicle with the odometry's error on top."""
        p = self.params
        P = np.zeros((kalman.N, kalman.N))
        P[kalman.P_REL, kalman.P_REL] = meas.R_m2
        P[kalman.V_REL, kalman.V_REL] = np.eye(3) * (p.initial_target_speed_sigma_mps ** 2
                                                     + p.vehicle_velocity_sigma_mps ** 2)
        P[5, 5] = (p.target_accel_sigma_vertical_mps2 * p.init_window_s) ** 2 + 0.01 \
            + p.vehicle_velocity_sigma_mps ** 2
        P[kalman.A_T, kalman.A_T] = np.diag(self.model.sigma_a() ** 2)
        P[kalman.B_A, kalman.B_A] = np.eye(3) * p.imu_accel_error_sigma_mps2 ** 2
        x = np.zeros(kalman.N)
        x[kalman.P_REL] = meas.p_rel_W_m
        x[kalman.V_REL] = -np.asarray(vehicle.v_W_mps, dtype=float)
        state = _FilterState(x=x, P=P, t_s=t,
                             phase=Phase.INITIALISING, t_last_fused_s=t_stamp, t_init_start_s=t_stamp,
                             n_init=1, P_v_fused=P[3:6, 3:6].copy())
        if p.init_detections <= 1:
            state.phase = Phase.TRACKING
        return state

    def _start(self, t: float, t_stamp: float, meas: PositionMeasurement, vehicle: VehicleState) -> None:
        self._f = self._new_state(t, t_stamp, meas, vehicle)
        self._cand = None
        self._prior_from_lost_track(self._f, vehicle)

    def _lost_track(self, f: _FilterState) -> _LostTrack | None:
        """The target's own velocity and acceleration of a track that timed out (None without the
        vehicle's velocity at its last instant). The odometry's velocity error enters v_T."""
        vehicle = self.odom.at(f.t_s)
        if vehicle is None:
            return None
        va = slice(kalman.V_REL.start, kalman.A_T.stop)
        x_va = f.x[va].copy()
        x_va[:3] += vehicle.v_W_mps
        P_va = f.P[va, va].copy()
        P_va[:3, :3] += np.eye(3) * self.params.vehicle_velocity_sigma_mps ** 2
        return _LostTrack(f.t_s, x_va, P_va)

    def _prior_from_lost_track(self, state: _FilterState, vehicle: VehicleState) -> None:
        """Start a new main track from the target velocity and acceleration of the track lost
        last (at most velocity_prior_max_age_s ago), predicted to now by the process model: the
        rover cannot change its velocity faster than the model lets it. A filter started from
        rest at +-3 m/s takes its velocity from the first few detections, which are poorest
        right after a search (the vehicle swinging round): 1-5 m/s wrong, and the planner chases
        that for the reset timeout. A source that does not move like the lost target (a glint
        standing still) now fails the gate and stays a candidate."""
        lost, max_age = self._lost, self.params.velocity_prior_max_age_s
        if lost is None or max_age <= 0.0 or not 0.0 <= state.t_s - lost.t_s <= max_age:
            return
        # The target's (v_T, a_T) through the process model (the vehicle's motion plays no part).
        dt = state.t_s - lost.t_s
        va = slice(kalman.V_REL.start, kalman.A_T.stop)
        v_T, a_T = lost.x_va[:3], lost.x_va[3:]
        F, Q = kalman.step_matrices(dt, self.model, imu=False, v_T_W_mps=v_T, a_T_W_mps2=a_T)
        F, Q = F[va, va], Q[va, va]
        x_va, P_va = F @ lost.x_va, F @ lost.P_va @ F.T + Q
        if np.max(np.diag(P_va[:3, :3])) >= self.params.initial_target_speed_sigma_mps ** 2:
            return  # the prior says no more than starting from rest
        x_va[:3] -= vehicle.v_W_mps  # relative to the vehicle now (its odometry error: again)
        P_va[:3, :3] += np.eye(3) * self.params.vehicle_velocity_sigma_mps ** 2
        state.x[va] = x_va
        state.P[va, va] = 0.5 * (P_va + P_va.T)
        state.P_v_fused = state.P[kalman.V_REL, kalman.V_REL].copy()

    def _best_in_gate(self, state: _FilterState, measurements: list[_Candidate],
                      vehicle: VehicleState) -> tuple[_Candidate, tuple] | None:
        """(blob item, (z, R)) with the smallest innovation d^2 inside the gate, or None."""
        best, best_d2 = None, self.params.gate_chi2
        for item in measurements:
            zR = self._timed(state, item, vehicle)
            _, _, d2 = kalman.innovation(state.x, state.P, zR[0], zR[1])
            if d2 <= best_d2:
                best, best_d2 = (item, zR), d2
        return best

    def _fuse(self, state: _FilterState, t_stamp: float, zR: tuple) -> None:
        state.x, state.P = kalman.update(state.x, state.P, zR[0], zR[1])
        state.t_last_fused_s = t_stamp
        state.P_v_fused = state.P[3:6, 3:6].copy()
        state.n_init += 1
        if state.phase is Phase.INITIALISING and state.n_init >= self.params.init_detections:
            state.phase = Phase.TRACKING

    def _feed_candidate(self, t: float, t_stamp: float, vehicle: VehicleState,
                        measurements: list[_Candidate]) -> _Candidate | None:
        """Track what the main filter gates out; switch to it once it is a consistent track.
        Returns the fused item on a switch."""
        p, c = self.params, self._cand
        best = None
        if c is not None and t_stamp - c.t_last_fused_s <= p.init_window_s:
            c.x, c.P = self._propagate(c.x, c.P, c.t_s, t)
            c.t_s = t
            best = self._best_in_gate(c, measurements, vehicle)
        if best is None:
            self._cand = self._new_state(t, t_stamp, measurements[0].meas, vehicle)
            return None
        self._fuse(c, t_stamp, best[1])
        if c.n_init >= p.switch_detections and not self._implausible_stop(c, t_stamp, vehicle.v_W_mps):
            c.phase = Phase.TRACKING
            self._f, self._cand = c, None
            return best[0]
        return None

    def _implausible_stop(self, cand: _FilterState, t: float, v_V_W_mps: np.ndarray) -> bool:
        """True if switching to the candidate means the target braked harder than it can.

        The common distractors (sun glints, lamps, hot ground) stand still; a moving beacon that
        is hidden must not hand over to one of them. Only slowing down is tested: a faster
        candidate passes, so a first lock on a static source can still give way to the beacon.
        Bound: speed at the last fusion - target_max_accel * time since then, minus 3 sigma of
        the two speed estimates (the vehicle's velocity is common to both and cancels)."""
        f, p = self._f, self.params
        v_main, v_cand = f.x[3:5] + v_V_W_mps[:2], cand.x[3:5] + v_V_W_mps[:2]
        speed_main = float(np.linalg.norm(v_main))
        speed_cand = float(np.linalg.norm(v_cand))
        if speed_main <= 1e-6:
            return False
        u = v_main / speed_main
        sigma = math.sqrt(float(u @ (cand.P[3:5, 3:5] + f.P_v_fused[0:2, 0:2]) @ u))
        slowest = speed_main - p.target_max_accel_mps2 * (t - f.t_last_fused_s) - 3.0 * sigma
        return speed_cand < slowest

    def _vehicle_motion(self, t0_s: float, t1_s: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """(dp_V, dv_V, from the IMU) over [t0, t1] (kalman.input_vector): the IMU's where it
        covers the interval and motion_input is 'imu'; else the odometry's velocity; without
        either, no change of the vehicle's velocity."""
        if self.params.motion_input == "imu":
            motion = self.imu.motion(t0_s, t1_s, self.odom)
            if motion is not None:
                return motion[0], motion[1], True
            self.motion_from_odometry += 1
        motion = self.odom.motion(t0_s, t1_s)
        if motion is None:
            return np.zeros(3), np.zeros(3), False
        return motion[0], motion[1], False

    def _turn_frame(self, x: np.ndarray, t_s: float) -> dict:
        """The turn model's (v_T, a_T) of state x at t_s (kalman.transition's keywords): v_T = v_rel +
        the odometry's velocity at t_s; none with the turn model off or without it (Singer). Off
        (the default), no odometry lookup: this runs on every prediction of every frame."""
        if self.model.turn_time_constant_s <= 0.0:
            return {}
        vehicle = self.odom.at(t_s)
        if vehicle is None:
            return {}
        return {"v_T_W_mps": x[kalman.V_REL] + vehicle.v_W_mps, "a_T_W_mps2": x[kalman.A_T]}

    def _propagate(self, x: np.ndarray, P: np.ndarray, t0_s: float,
                   t1_s: float) -> tuple[np.ndarray, np.ndarray]:
        dt = t1_s - t0_s
        dp_V, dv_V, imu = self._vehicle_motion(t0_s, t1_s)
        F, Q = kalman.step_matrices(dt, self.model, imu, **self._turn_frame(x, t0_s))
        return kalman.predict(x, P, F, Q, kalman.input_vector(dp_V, dv_V))

    def _predict(self, t: float, vehicle: VehicleState) -> None:
        f = self._f
        if t > f.t_s:
            f.x, f.P = self._propagate(f.x, f.P, f.t_s, t)
            f.t_s = t

    def _estimate(self, t_stamp: float, t_p: float, vehicle: VehicleState) -> TargetEstimate:
        """The filter (at the pairing instant t_p) carried to the image stamp, where the node
        publishes it: by t_d_hat of target and vehicle motion (nothing when t_d_hat = 0)."""
        f = self._f
        if t_stamp == t_p:
            return self._estimate_from(t_stamp, f.x, f.P, vehicle.v_W_mps)
        now = self.odom.at(t_stamp)
        v_now = vehicle.v_W_mps if now is None else now.v_W_mps
        if t_stamp > t_p:
            x, P = self._propagate(f.x, f.P, t_p, t_stamp)
        else:  # a negative offset (odometry stamped late): the mean moved back, no noise taken off
            dt = t_stamp - t_p
            dp_V, dv_V, imu = self._vehicle_motion(t_stamp, t_p)  # forward, from t_stamp to t_p
            # Backwards: dv = v(t_stamp) - v(t_p), dp = p(t_stamp) - p(t_p) - v(t_p) dt.
            F = kalman.transition(dt, self.model, imu, **self._turn_frame(f.x, t_p))
            x = F @ f.x + kalman.input_vector(dv_V * -dt - dp_V, -dv_V)
            P = f.P
        return self._estimate_from(t_stamp, x, P, v_now)

    def _estimate_from(self, t: float, x: np.ndarray, P: np.ndarray,
                       v_odom_W_mps: np.ndarray) -> TargetEstimate:
        v_rel, a_T = x[kalman.V_REL].copy(), x[kalman.A_T].copy()
        v_T = v_rel + np.asarray(v_odom_W_mps, dtype=float)  # the odometry's error included
        omega = kalman.turn_rate_radps(v_T[:2], a_T[:2], self.params.heading_min_speed_mps)
        omega_var = math.inf
        if omega is not None:
            # Only the acceleration across the velocity turns it: var = n^T P_aa n / |v|^2.
            n = np.array([-v_T[1], v_T[0]]) / float(v_T[0] ** 2 + v_T[1] ** 2)
            omega_var = float(n @ P[6:8, 6:8] @ n)
        return TargetEstimate(t, x[kalman.P_REL].copy(), v_rel, v_T, P[kalman.P_REL, kalman.P_REL].copy(),
                              P[kalman.V_REL, kalman.V_REL].copy(), a_T, x[kalman.B_A].copy(), omega,
                              omega_var)

    def extrapolate(self, estimate: TargetEstimate, t_now_s: float) -> TargetEstimate | None:
        """Latency compensation for a consumer: the estimate carried from its stamp to t_now
        with the target's acceleration and the vehicle's own motion (IMU, else odometry)."""
        now = self.odom.at(t_now_s)
        if now is None or t_now_s < estimate.t_s:
            return None
        x = np.concatenate((estimate.p_rel_W_m, estimate.v_rel_W_mps, estimate.a_target_W_mps2,
                            estimate.b_accel_W_mps2))
        P = np.zeros((kalman.N, kalman.N))
        P[kalman.P_REL, kalman.P_REL], P[kalman.V_REL, kalman.V_REL] = estimate.P_p_m2, estimate.P_v_rel_m2ps2
        x, P = self._propagate(x, P, estimate.t_s, t_now_s)
        return self._estimate_from(t_now_s, x, P, now.v_W_mps)
