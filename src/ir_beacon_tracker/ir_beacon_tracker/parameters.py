"""The node's parameters: names, documentation, and the dataclasses they build (no ROS).

ROS parameter names are ``<prefix><field>``: detector fields under
``detector.``, camera mounting under ``camera_mount.``, the plausibility
bounds of the inputs and the output under ``envelope.``
(:class:`precland_common.core.envelope.Envelope`, shared by every node),
everything else (measurement model, filter, synchronisation, node) without a
prefix.
Everything may change while tracking (:meth:`BeaconTracker.reconfigure`
keeps the filter state) except the sizes of the odometry and lidar
histories, which are read-only after start-up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from precland_common.core.camera import CameraMount
from precland_common.core.envelope import ENVELOPE_DOCS, Envelope
from precland_common.core.frames import normalized_prefix
from precland_common.core.params import Doc, ParamSpec, build_dataclass, specs
from precland_common.core.validation import require_finite, require_non_negative

from ir_beacon_tracker.core.detection import DetectorParams
from ir_beacon_tracker.core.tracker import TrackerParams


@dataclass(frozen=True)
class NodeParams:
    max_image_age_s: float = 0.5  # image older than this (node clock) is stale; 0 disables
    # Plausibility of /quad/odom and of the published estimate (the node's, not the core's: the
    # in-process campaign runs the core on the simulator's own values).
    envelope: Envelope = field(default_factory=Envelope)
    frame_prefix: str = ""  # this vehicle's frame ids: '<prefix>camera_optical', ... (core.frames)
    # Lockstep only (the start script sets it): each frame's answer waits for odometry stamped at
    # or after (image stamp - this), the moment the simulator waits for it. < 0: answer at once.
    lockstep_answer_slack_s: float = -1.0

    def __post_init__(self):
        require_non_negative("max_image_age_s", self.max_image_age_s)
        require_finite("lockstep_answer_slack_s", self.lockstep_answer_slack_s)
        normalized_prefix(self.frame_prefix)  # ParameterError naming frame_prefix


GROUPS: tuple[tuple[str, type], ...] = (
    ("detector.", DetectorParams),
    ("camera_mount.", CameraMount),
    ("", TrackerParams),
    ("", NodeParams),
)


def _run(text: str, unit: str | None = None, low: float | None = None, high: float | None = None) -> Doc:
    return Doc(text, low=low, high=high, runtime=True, unit=unit)


DOCS: dict[str, Doc] = {
    "detector.threshold_dn": _run("mono8 level a beacon pixel must exceed", low=1, high=254),
    "detector.min_blob_area_px": _run("smallest accepted blob area", unit="px", low=1),
    "detector.max_blob_area_px": _run("largest accepted blob area, far field or height unknown", unit="px",
                                      low=1),
    "detector.max_blob_area_px_m2": _run("close range: largest blob area x camera height^2, 0 = fixed",
                                         low=0.0),
    "detector.min_fill_ratio": _run("smallest blob area / bounding-box area (disc 0.785)", unit="-",
                                    low=0.0, high=1.0),
    "detector.max_elongation": _run("largest sqrt(lambda_max/lambda_min) of the blob's second moments",
                                    unit="-", low=1.0),
    "detector.max_bright_fraction": _run("frame refused above this fraction of pixels over threshold",
                                         unit="-", low=0.0, high=1.0),
    "detector.max_candidates": _run("frame refused when it has more bright components than this", unit="-",
                                    low=1),
    "detector.min_confidence": _run("smallest accepted blob confidence", unit="-", low=0.0, high=1.0),
    "camera_mount.R_BC_rowmajor": _run("R_BC optical -> body FLU, 9 numbers row-major (columns x_c, y_c, "
                                       "z_c)", unit="-"),
    "camera_mount.p_BC_B_m": _run("camera centre in the body frame FLU"),
    "pixel_sigma_px": _run("centroid noise, each image axis", low=0.0),
    "attitude_sigma_rad": _run("attitude error of the odometry, each axis", low=0.0),
    "timestamp_sigma_s": _run("per-frame image stamp jitter the offset cannot explain (white); Pixy polled "
                              "at 50 Hz: 0.006", low=0.0),
    "time_offset_estimation": _run("estimate the camera time offset t_d = image stamp - exposure online "
                                   "(images stamped on arrival); false: t_d = time_offset_initial_s",
                                   unit="-"),
    "time_offset_initial_s": _run("prior of the camera time offset t_d (stamped at exposure: 0; a Pixy "
                                  "stamped on arrival: 0.04)",
                                  low=-0.5, high=0.9),
    "time_offset_sigma_s": _run("prior sigma of t_d; also its largest uncertainty", low=0.0),
    "time_offset_min_s": _run("lower bound of t_d (the search grid starts here)", low=-0.5, high=0.9),
    "time_offset_max_s": _run("upper bound of t_d (max - min <= odom_history_s - 0.1)", low=-0.5, high=0.9),
    "time_offset_random_walk_s_per_sqrt_s": _run("how fast t_d may drift (random walk)", unit="s/sqrt(s)",
                                                 low=0.0),
    "range_sigma_m": _run("lidar range noise", low=0.0),
    "range_max_age_s": Doc("largest |lidar stamp - image stamp| for a lidar sample to be used "
                           "(sizes the lidar history)", low=0.0),
    "altitude_sigma_m": _run("plane-height noise when the odometry altitude replaces the lidar", low=0.0),
    "beacon_plane_z_m": _run("map altitude of the beacon plane, used only without lidar", low=-1000.0,
                             high=10000.0),
    "platform_height_m": _run("step from the ground to the platform top the lidar may see", low=0.0),
    "platform_length_m": _run("platform length, to tell platform from ground under the lidar", low=0.0),
    "platform_width_m": _run("platform width, to tell platform from ground under the lidar", low=0.0),
    "heading_min_speed_mps": _run("target speed above which its direction orients the platform rectangle",
                                  low=0.0),
    "target_accel_sigma_horizontal_mps2": _run("std of the target acceleration (Singer model), horizontal",
                                               low=0.0),
    "target_accel_sigma_vertical_mps2": _run("std of the target acceleration (Singer model), vertical",
                                             low=0.0),
    "target_accel_time_constant_s": _run("correlation time of the target acceleration (along its track "
                                         "with the turn model)", low=0.0),
    "target_turn_accel_sigma_mps2": _run("std of the target acceleration across its track (a turn's "
                                         "centripetal acceleration)", low=0.0),
    "target_turn_time_constant_s": _run("correlation time of the acceleration across the track (how long "
                                        "a turn lasts), 0 = the Singer model on every axis", low=0.0),
    "motion_input": Doc("the vehicle's motion between frames: 'imu' integrates /quad/imu where it covers "
                        "the interval (else the odometry's velocity, counted in the status), 'odometry' "
                        "always the odometry's velocity", runtime=True, unit="-",
                        choices=("imu", "odometry")),
    "imu_accel_error_sigma_mps2": _run("std of the IMU world-axes acceleration error (accelerometer bias + "
                                       "attitude error x g), each axis", low=0.0),
    "imu_accel_error_time_constant_s": _run("correlation time of that error", low=0.0),
    "imu_accel_noise_mps2_per_sqrt_hz": _run("accelerometer white noise density", unit="m/s^2/sqrt(Hz)",
                                             low=0.0),
    "imu_max_gap_s": Doc("an interval with a longer gap between IMU samples (or from the last one to its "
                         "end) is predicted from the odometry", low=0.0),
    "vehicle_velocity_sigma_mps": _run("std of the odometry velocity error, each axis", low=0.0),
    "vehicle_velocity_time_constant_s": _run("correlation time of the odometry velocity error", low=0.0),
    "initial_target_speed_sigma_mps": _run("prior sigma of the target velocity at filter start", low=0.0),
    "velocity_prior_max_age_s": _run("a track lost at most this long ago gives the next its velocity as the "
                                     "prior (process model); 0 = off", low=0.0),
    "gate_chi2": _run("chi-square gate on the 3-dof innovation d^2 (11.34 = 99 %)", unit="-", low=0.0),
    "switch_detections": _run("consistent detections of a gated-out source before the filter may switch "
                              "to it", unit="-", low=1),
    "target_max_accel_mps2": _run("largest target braking; a switch implying harder braking is refused",
                                  low=0.0),
    "init_detections": _run("fused detections needed before the first estimate is published", unit="-",
                            low=1),
    "init_window_s": _run("time allowed to collect init_detections", low=0.0),
    "reset_timeout_s": _run("filter reset (estimate stops) after this long without a fused detection",
                            low=0.0),
    "odom_history_s": Doc("length of the odometry history kept for stamp interpolation", low=0.0),
    "odom_max_gap_s": Doc("no interpolation across odometry gaps longer than this", low=0.0),
    "odom_max_extrapolation_s": Doc("frames up to this much newer than the newest odometry are processed",
                                    low=0.0),
    "max_pending_frames": _run("frames kept waiting for odometry that covers their stamp", unit="-", low=1),
    "max_image_age_s": _run("image older than this (node clock, honours use_sim_time) is stale; 0 disables",
                            low=0.0),
    "lockstep_answer_slack_s": _run("lockstep simulation only (landing_run sets it): each frame's answer "
                                    "(/landing_target/odom, then /visible) is held until odometry stamped at "
                                    "or after image stamp - this has arrived, when the simulator waits for "
                                    "it, so a run repeats bit for bit; < 0 = answer at once (a vehicle)",
                                    low=-1.0, high=1.0),
    **{f"envelope.{name}": doc for name, doc in ENVELOPE_DOCS.items()},
    "frame_prefix": Doc("prefix of this vehicle's frame ids ('uav1/': uav1/camera_optical, uav1/base_link; "
                        "map is shared); the images' frame_id must carry it", unit="-", read_only=True),
}


def parameter_specs() -> list[ParamSpec]:
    """Every ROS parameter of ir_beacon_tracker_node."""
    out = []
    for prefix, cls in GROUPS:
        docs = {name[len(prefix):]: doc for name, doc in DOCS.items() if name.startswith(prefix)}
        out += specs(cls(), docs, prefix)
    return out


def parameter_defaults() -> dict[str, object]:
    """Every ROS parameter name -> its default."""
    return {s.name: s.default for s in parameter_specs()}


def build(values: dict[str, object]) -> tuple[DetectorParams, CameraMount, TrackerParams, NodeParams]:
    """The dataclasses from parameter values; ParameterError names the ROS parameter."""
    return tuple(build_dataclass(cls, values, prefix) for prefix, cls in GROUPS)  # type: ignore[return-value]
