"""The node's parameters: names, descriptions, and the dataclasses they build (no ROS).

ROS parameter names are ``<prefix><field>``: detector fields under
``detector.``, camera mounting under ``camera_mount.``, everything else
(measurement model, filter, synchronisation, node) without a prefix.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from dob_controller.core.validation import require_non_negative
from dob_controller.params_util import build_dataclass

from ir_beacon_tracker.core.camera import CameraMount
from ir_beacon_tracker.core.detection import DetectorParams
from ir_beacon_tracker.core.tracker import TrackerParams


@dataclass(frozen=True)
class NodeParams:
    max_image_age_s: float = 0.5  # image older than this (node clock) is stale; 0 disables

    def __post_init__(self):
        require_non_negative("max_image_age_s", self.max_image_age_s)


GROUPS: tuple[tuple[str, type], ...] = (
    ("detector.", DetectorParams),
    ("camera_mount.", CameraMount),
    ("", TrackerParams),
    ("", NodeParams),
)

DESCRIPTIONS: dict[str, str] = {
    "detector.threshold_dn": "mono8 level a beacon pixel must exceed (0-255) [DN]",
    "detector.min_blob_area_px": "smallest accepted blob area [px]",
    "detector.max_blob_area_px": "largest accepted blob area, far field or height unknown [px]",
    "detector.max_blob_area_px_m2": "close range: largest blob area x camera height^2, 0 = fixed [px m^2]",
    "detector.min_fill_ratio": "smallest blob area / bounding-box area (disc 0.785) [-]",
    "detector.max_elongation": "largest sqrt(lambda_max/lambda_min) of the blob's second moments [-]",
    "detector.max_bright_fraction": "frame refused above this fraction of pixels over threshold [-]",
    "detector.max_candidates": "frame refused when it has more bright components than this [-]",
    "detector.min_confidence": "smallest accepted blob confidence (0-1) [-]",
    "camera_mount.R_BC_rowmajor": "R_BC optical -> body FLU, 9 numbers row-major (columns x_c, y_c, z_c)",
    "camera_mount.p_BC_B_m": "camera centre in the body frame FLU [m]",
    "pixel_sigma_px": "centroid noise, each image axis [px]",
    "attitude_sigma_rad": "attitude error of the odometry, each axis [rad]",
    "timestamp_sigma_s": "image stamp jitter; adds |body rate| * this to the attitude sigma [s]",
    "range_sigma_m": "lidar range noise [m]",
    "range_max_age_s": "largest |lidar stamp - image stamp| for a lidar sample to be used [s]",
    "altitude_sigma_m": "plane-height noise when the odometry altitude replaces the lidar [m]",
    "beacon_plane_z_m": "map altitude of the beacon plane, used only without lidar [m]",
    "platform_height_m": "step from the ground to the platform top the lidar may see [m]",
    "platform_length_m": "platform length, to tell platform from ground under the lidar [m]",
    "platform_width_m": "platform width, to tell platform from ground under the lidar [m]",
    "heading_min_speed_mps": "target speed above which its direction orients the platform rectangle [m/s]",
    "target_accel_sigma_horizontal_mps2": "std of the target acceleration (Singer model), horizontal [m/s^2]",
    "target_accel_sigma_vertical_mps2": "std of the target acceleration (Singer model), vertical [m/s^2]",
    "target_accel_time_constant_s": "correlation time of the target acceleration (how long a turn lasts) [s]",
    "vehicle_velocity_sigma_mps": "std of the odometry velocity error, each axis [m/s]",
    "vehicle_velocity_time_constant_s": "correlation time of the odometry velocity error [s]",
    "initial_target_speed_sigma_mps": "prior sigma of the target velocity at filter start [m/s]",
    "gate_chi2": "chi-square gate on the 3-dof innovation d^2 (11.34 = 99 %) [-]",
    "switch_detections": "consistent detections of a gated-out source before the filter may switch to it [-]",
    "target_max_accel_mps2": "largest target braking; a switch implying harder braking is refused [m/s^2]",
    "init_detections": "fused detections needed before the first estimate is published [-]",
    "init_window_s": "time allowed to collect init_detections [s]",
    "reset_timeout_s": "filter reset (estimate stops) after this long without a fused detection [s]",
    "odom_history_s": "length of the odometry history kept for stamp interpolation [s]",
    "odom_max_gap_s": "no interpolation across odometry gaps longer than this [s]",
    "odom_max_extrapolation_s": "frames up to this much newer than the newest odometry are processed [s]",
    "max_pending_frames": "frames kept waiting for odometry that covers their stamp [-]",
    "max_image_age_s": "image older than this (node clock, honours use_sim_time) is stale; 0 disables [s]",
}


def parameter_defaults() -> dict[str, object]:
    """Every ROS parameter name -> its default (lists for tuple fields)."""
    out: dict[str, object] = {}
    for prefix, cls in GROUPS:
        instance = cls()
        for f in dataclasses.fields(cls):
            value = getattr(instance, f.name)
            out[prefix + f.name] = list(value) if isinstance(value, tuple) else value
    return out


def build(values: dict[str, object]) -> tuple[DetectorParams, CameraMount, TrackerParams, NodeParams]:
    """The dataclasses from parameter values; ParameterError names the ROS parameter."""
    return tuple(build_dataclass(cls, values, prefix) for prefix, cls in GROUPS)  # type: ignore[return-value]
