"""The tracker's health in words (no ROS): filter phase and visibility, input rates, rejections.

:func:`tracker_health` turns what the node tracks into precland_common HealthItems:

* ``filter``: WARN without a valid CameraInfo (images are held, nothing is tracked); otherwise
  OK with the phase (empty: no beacon in view, initialising, tracking) and whether the last
  frame saw the beacon; the camera time offset and the frame notes are values;
* ``inputs``: images against init_detections / init_window_s (slower, the filter can never
  collect its first detections in time), odometry against 1 / odom_max_gap_s (slower, every
  gap is too long to interpolate an image's pose); the lidar is optional (altitude fallback);
* ``rejections``: by reason; a filter reset and an implausible estimate are internal faults,
  REP 117 ranges without a distance are counted, never warned.
"""

from __future__ import annotations

from collections.abc import Mapping

from precland_common.core import health as common
from precland_common.core.health import OK, WARN, HealthItem

from ir_beacon_tracker.core.tracker import Phase, TrackerParams

INTERNAL_FAULTS = ("filter_reset_nonfinite", "filter_reset_linalg", "estimate_implausible")
QUIET = ("range_no_return", "range_too_close")


def _filter(phase: Phase, camera_valid: bool, camera_info_topic: str, visible: bool, frames_out: int,
            time_offset_s: float, time_offset_sigma_s: float, frame_notes: dict,
            p: TrackerParams) -> HealthItem:
    values = {"phase": phase.value, "visible": visible, "frames_out": frames_out,
              "time_offset_s": time_offset_s, "time_offset_sigma_s": time_offset_sigma_s,
              **{f"frame_notes.{k}": v for k, v in sorted(frame_notes.items())}}
    if not camera_valid:
        return HealthItem("filter", WARN, f"no valid CameraInfo on {camera_info_topic} yet: images are "
                          "held, nothing is tracked; is the camera driver (or the simulator) publishing it?",
                          values)
    if phase is Phase.TRACKING:
        seen = ("beacon visible" if visible else
                f"beacon not in the last frame, predicting (reset after {p.reset_timeout_s:g} s without one)")
        return HealthItem("filter", OK, f"tracking: {seen}; {frames_out} estimates published", values)
    if phase is Phase.INITIALISING:
        return HealthItem("filter", OK, f"beacon seen: initialising ({p.init_detections} detections within "
                          f"{p.init_window_s:g} s before the first estimate)", values)
    return HealthItem("filter", OK, "no beacon in view: nothing to publish", values)


def tracker_health(phase: Phase, camera_valid: bool, visible: bool, frames_out: int,
                   time_offset_s: float, time_offset_sigma_s: float, frame_notes: dict,
                   rates: Mapping[str, common.RateReading], p: TrackerParams, rejected: dict,
                   rejected_recent: dict) -> list[HealthItem]:
    """``camera_valid``: a valid CameraInfo came; ``rates``: 'image', 'odom', 'range' and
    'camera_info'; ``rejected`` / ``rejected_recent``: counts by reason since the start / since
    the last report."""
    inputs = common.input_rates({
        "image": (rates["image"], common.Expectation(p.init_detections / p.init_window_s, consequence=(
            f"the filter cannot collect init_detections ({p.init_detections}) within init_window_s "
            f"({p.init_window_s:g} s): it never starts tracking"))),
        "odom": (rates["odom"], common.Expectation(1.0 / p.odom_max_gap_s, consequence=(
            f"gaps longer than odom_max_gap_s ({p.odom_max_gap_s:g} s) cannot be interpolated: "
            "frames are refused"))),
        "range": (rates["range"], common.Expectation(required=False)),
    })
    return [_filter(phase, camera_valid, rates["camera_info"].topic, visible, frames_out, time_offset_s,
                    time_offset_sigma_s, frame_notes, p),
            inputs, common.rejections(rejected, rejected_recent, errors=INTERNAL_FAULTS, quiet=QUIET)]
