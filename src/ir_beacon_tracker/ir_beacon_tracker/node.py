"""ir_beacon_tracker_node: camera + odometry + lidar -> /landing_target/odom and /visible.

Thin ROS wrapper around :class:`ir_beacon_tracker.core.tracker.BeaconTracker`:
parameters, subscriptions, publications, rejection counters and throttled
warnings. Every output carries the stamp of the image it was computed from.
"""

from __future__ import annotations

import math
import sys
from collections import Counter

from nav_msgs.msg import Odometry
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import stamp_to_ns
from precland_common.ros.node_main import run_node
from precland_common.ros.params import NodeParameters
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, Range
from std_msgs.msg import Bool

from ir_beacon_tracker.conversions import (
    InvalidMessage,
    camera_model_from_info,
    image_to_array,
    range_sample_from_msg,
    target_odom_msg,
    vehicle_state_from_odometry,
)
from ir_beacon_tracker.core.tracker import BeaconTracker, CameraFrame, FrameResult
from ir_beacon_tracker.parameters import build, parameter_specs

NODE_NAME = "ir_beacon_tracker"
FRAME_NOTES_WARNED = ("saturated", "too_many_candidates")


class IrBeaconTrackerNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # Raises ParameterError naming the parameter: run_node reports it and exits non-zero.
        self.parameters = NodeParameters(self, parameter_specs(), build, apply=self._apply)
        detector, mount, tracker_params, self.node_params = self.parameters.objects
        self.tracker = BeaconTracker(tracker_params, detector, mount)
        self.camera = None
        self._stamps: dict[int, object] = {}
        self.rejections: Counter[str] = Counter()
        self._loggers: dict[str, object] = {}
        self._held_image: Image | None = None
        self.range_no_return = 0
        self.frame_notes: Counter[str] = Counter()
        self.n_frames_out = 0

        self.pub_odom = self.create_publisher(Odometry, itf.LANDING_TARGET_ODOM, itf.COMMAND_QOS)
        self.pub_visible = self.create_publisher(Bool, itf.LANDING_TARGET_VISIBLE, itf.COMMAND_QOS)
        self.create_subscription(CameraInfo, itf.CAMERA_INFO, self._on_camera_info, itf.SENSOR_QOS)
        self.create_subscription(Image, itf.CAMERA_IMAGE, self._on_image, itf.SENSOR_QOS)
        self.create_subscription(Odometry, itf.QUAD_ODOM, self._on_odom, itf.SENSOR_QOS)
        self.create_subscription(Range, itf.QUAD_RANGE, self._on_range, itf.SENSOR_QOS)
        self.get_logger().info(
            f"tracking the IR beacon on {itf.CAMERA_IMAGE}; publishing {itf.LANDING_TARGET_ODOM} "
            f"and {itf.LANDING_TARGET_VISIBLE}")

    def _apply(self, objects, changed: set) -> None:
        """A run-time change: the next frame uses it; the filter state is kept."""
        detector, mount, tracker_params, self.node_params = objects
        self.tracker.reconfigure(tracker_params, detector, mount)

    # --- rejection bookkeeping ----------------------------------------------------------------
    def _reason_logger(self, reason: str):
        # One child logger per reason: rclpy throttles per logger and call site, so one
        # frequent reason cannot hide another.
        if reason not in self._loggers:
            self._loggers[reason] = self.get_logger().get_child(reason)
        return self._loggers[reason]

    def _reject(self, reason: str, detail: str = "") -> None:
        self.rejections[reason] += 1
        self._reason_logger(reason).warning(
            f"rejected input ({reason}{': ' + detail if detail else ''}); rejections so far: "
            f"{dict(self.rejections)}", throttle_duration_sec=2.0)

    def _convert(self, function, msg):
        """function(msg), or None after counting and warning when the message is unusable."""
        try:
            return function(msg)
        except InvalidMessage as exc:
            self._reject(exc.reason, str(exc))
            return None

    # --- callbacks ----------------------------------------------------------------------------
    def _on_camera_info(self, msg: CameraInfo) -> None:
        self.camera = self._convert(camera_model_from_info, msg)
        held, self._held_image = self._held_image, None
        if held is not None and self.camera is not None:
            self._on_image(held)

    def _on_image(self, msg: Image) -> None:
        if self.camera is None:
            # Held until the next CameraInfo: a simulator may publish a frame's image before
            # its CameraInfo, and waits for our answer to the image (lockstep barrier).
            if self._held_image is not None:
                self._reject("no_camera_info", f"no valid {itf.CAMERA_INFO} received yet")
            self._held_image = msg
            return
        if msg.header.frame_id != itf.CAMERA_OPTICAL_FRAME:
            self._reject("image_frame_id",
                         f"expected '{itf.CAMERA_OPTICAL_FRAME}', got '{msg.header.frame_id}'")
            return
        image = self._convert(image_to_array, msg)
        if image is None:
            return
        key = stamp_to_ns(msg.header.stamp)
        max_age_s = self.node_params.max_image_age_s
        now_ns = self.get_clock().now().nanoseconds
        if max_age_s > 0.0 and now_ns > 0 and (now_ns - key) * 1e-9 > max_age_s:
            self._reject("stale_image", f"{(now_ns - key) * 1e-9:.3f} s old")
            return
        self._stamps[key] = msg.header.stamp
        self._emit(self.tracker.submit_frame(CameraFrame(key * 1e-9, image, self.camera, key)))

    def _on_odom(self, msg: Odometry) -> None:
        sample = self._convert(vehicle_state_from_odometry, msg)
        if sample is None:
            return
        accepted, results = self.tracker.add_odom(sample)
        if not accepted:
            self._reject("odom_invalid", "sample not accepted by the odometry history")
        self._emit(results)

    def _on_range(self, msg: Range) -> None:
        sample, low, high = range_sample_from_msg(msg)
        if math.isinf(sample.range_m):
            # REP-117: +inf = no return within max_range, -inf = closer than min_range. Valid
            # messages with no usable distance: the altitude fallback is used, no warning.
            self.range_no_return += 1
            return
        if not self.tracker.add_range(sample, low, high):
            self._reject("range_invalid", f"range {sample.range_m} outside [{low}, {high}] or not finite")

    # --- output -------------------------------------------------------------------------------
    def _emit(self, results: list[FrameResult]) -> None:
        for result in results:
            stamp = self._stamps.pop(result.key, None)
            if result.rejected is not None:
                self._reject(result.rejected, f"frame at t = {result.t_s:.3f} s")
                continue
            if result.frame_note in FRAME_NOTES_WARNED:
                self.frame_notes[result.frame_note] += 1
                self._reason_logger(result.frame_note).warning(
                    f"frame without usable blobs ({result.frame_note}); so far {dict(self.frame_notes)}",
                    throttle_duration_sec=2.0)
            self.pub_visible.publish(Bool(data=bool(result.visible)))
            if result.estimate is not None and stamp is not None:
                self.pub_odom.publish(target_odom_msg(result.estimate, stamp))
                self.n_frames_out += 1


def main(args=None) -> int:
    return run_node(IrBeaconTrackerNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
