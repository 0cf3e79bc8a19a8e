"""ir_beacon_tracker_node: camera + odometry + lidar -> /landing_target/odom and /visible.

Thin ROS wrapper around :class:`ir_beacon_tracker.core.tracker.BeaconTracker`:
parameters, subscriptions, publications, the input and output checks that need
the node's clock or its envelope, rejection counters and the status topic.
Every output carries the stamp of the image it was computed from.

No message may crash or blind the node: every callback is guarded (an exception
is counted as ``<callback>_error`` and logged), every rejection is counted by
reason (first occurrence logged at once, then a throttled summary:
:class:`precland_common.ros.guard.RejectionLog`) and published on
``/ir_beacon_tracker/status``.
"""

from __future__ import annotations

import json
import math
import sys

from nav_msgs.msg import Odometry
from precland_common.core.frames import FrameNames
from precland_common.core.health import CountDelta, RateMeter, StatusSchedule
from precland_common.core.stamps import age_violation
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import message_stamp_ns, stamp_from_ns, stamp_to_ns
from precland_common.ros.diagnostics import Diagnostics
from precland_common.ros.guard import RejectionLog, guarded
from precland_common.ros.node_main import run_node
from precland_common.ros.params import NodeParameters
from precland_common.ros.tf import TfBroadcaster, mount_transforms, odometry_transforms
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, Imu, Range
from std_msgs.msg import String

from ir_beacon_tracker.conversions import (
    InvalidMessage,
    camera_from_info,
    estimate_violation,
    image_to_array,
    imu_sample_from_msg,
    range_sample_from_msg,
    target_odom_msg,
    vehicle_state_from_odometry,
    visibility_msg,
)
from ir_beacon_tracker.core.answers import AnswerQueue
from ir_beacon_tracker.core.health import tracker_health
from ir_beacon_tracker.core.tracker import BeaconTracker, CameraFrame, FrameResult
from ir_beacon_tracker.parameters import build, parameter_specs
from precland_interfaces.msg import TargetVisibility

NODE_NAME = "ir_beacon_tracker"
# std_msgs/String JSON, STATE_QOS. Not (yet) in precland_common.ros.interfaces.
STATUS_TOPIC = itf.TRACKER_STATUS
# While frames are answered the status goes out with them, on their image stamps: at least every
# STATUS_PERIOD_S of image time and, on a change, at most every STATUS_MIN_INTERVAL_S. Sent just
# before the frame's /visible answer (the lockstep barrier), it is the same in every run; a timer
# on the node clock (which fires wherever the processes' speed puts it) would not be. Without
# answered frames for STATUS_IDLE_S (no camera, before the simulator starts) the timer sends it.
STATUS_PERIOD_S = 1.0
STATUS_MIN_INTERVAL_S = 0.1
STATUS_IDLE_S = 1.5  # node clock
FRAME_NOTES_COUNTED = ("saturated", "too_many_candidates")
# REP 117: +inf = no return within max_range, -inf = closer than min_range. Valid readings with
# no usable distance (the altitude fallback is used): counted, never warned.
RANGE_INF_REASONS = {math.inf: "range_no_return", -math.inf: "range_too_close"}


class IrBeaconTrackerNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # Raises ParameterError naming the parameter: run_node reports it and exits non-zero.
        self.parameters = NodeParameters(self, parameter_specs(), build, apply=self._apply)
        detector, mount, tracker_params, self.node_params = self.parameters.objects
        # In lockstep (the start script sets the slack) a frame also waits for its IMU samples.
        self.tracker = BeaconTracker(tracker_params, detector, mount,
                                     wait_for_imu=self.node_params.lockstep_answer_slack_s >= 0.0)
        self.frames = FrameNames.from_parameter(self.node_params.frame_prefix)
        self.camera = None
        self.log = RejectionLog(self.get_logger())
        # Frames processed but refused by the detector as a whole: not input errors, counted apart.
        self.frame_notes = RejectionLog(self.get_logger().get_child("frames"))
        self._held_image: Image | None = None
        self.n_frames_out = 0
        self._status_dirty = True
        self._status = StatusSchedule(STATUS_PERIOD_S, STATUS_MIN_INTERVAL_S)  # image stamps or node clock
        self._answered_at_ns: int | None = None  # node clock of the last answered frame
        self._phase = self.tracker.phase
        self._visible = False  # the last answer on /landing_target/visible
        # (image stamp, visible, estimate) per frame, until due (_release)
        self._answers = AnswerQueue(self.node_params.lockstep_answer_slack_s)
        self._rates: dict[str, RateMeter] = {}  # input rates on the node clock, for /diagnostics
        self._rejected_delta = CountDelta()

        self.pub_odom = self.create_publisher(Odometry, itf.LANDING_TARGET_ODOM, itf.COMMAND_QOS)
        self.pub_visible = self.create_publisher(TargetVisibility, itf.LANDING_TARGET_VISIBLE,
                                                 itf.COMMAND_QOS)
        self.pub_status = self.create_publisher(String, STATUS_TOPIC, itf.STATE_QOS)
        # Histories first, with deep queues: rclpy's executor takes messages that wait together
        # in creation order, so an image is matched against every odometry and lidar sample that
        # arrived before it, whatever the load (in lockstep the result is then the same each run).
        # The 400 Hz IMU and odometry as their bytes (raw), read without message objects (cdr.py).
        for msg_type, topic, callback, name, qos, raw in (
                (Imu, itf.QUAD_IMU, self._on_imu, "imu", itf.SENSOR_HISTORY_QOS, True),
                (Odometry, itf.QUAD_ODOM, self._on_odom, "odom", itf.SENSOR_HISTORY_QOS, True),
                (Range, itf.QUAD_RANGE, self._on_range, "range", itf.SENSOR_HISTORY_QOS, False),
                (CameraInfo, itf.CAMERA_INFO, self._on_camera_info, "camera_info", itf.SENSOR_QOS, False),
                (Image, itf.CAMERA_IMAGE, self._on_image, "image", itf.SENSOR_QOS, False)):
            counted = guarded(self._counted(name, callback), self.log, name)
            sub = self.create_subscription(msg_type, topic, counted, qos, raw=raw)
            self._rates[name] = RateMeter(sub.topic_name)
        # The camera and lidar mounts on /tf_static, from the parameters this node computes with.
        self._tf = TfBroadcaster(self)
        self._tf.send_static(mount_transforms(self.get_clock().now().to_msg(), self.frames, mount))
        self.create_timer(STATUS_MIN_INTERVAL_S, guarded(self._on_status_timer, self.log, "status"))
        Diagnostics(self).every_second(self._health, self.log)
        self.get_logger().info(
            f"tracking the IR beacon on {itf.CAMERA_IMAGE}; publishing {itf.LANDING_TARGET_ODOM}, "
            f"{itf.LANDING_TARGET_VISIBLE} and {STATUS_TOPIC}")
        self._publish_status()

    def _apply(self, objects, changed: set) -> None:
        """A run-time change: the next frame uses it; the filter state is kept."""
        detector, mount, tracker_params, self.node_params = objects
        self.tracker.reconfigure(tracker_params, detector, mount)
        self._answers.slack_s = self.node_params.lockstep_answer_slack_s  # held answers too
        if any(name.startswith("camera_mount.") for name in changed):  # a recalibrated mount
            self._tf.send_static(mount_transforms(self.get_clock().now().to_msg(), self.frames, mount))

    # --- rejection bookkeeping ----------------------------------------------------------------
    def _reject(self, reason: str, detail: str = "", error: bool = False) -> None:
        self.log.reject(reason, detail, error)
        self._status_changed()

    def _count_quietly(self, reason: str, first_text: str) -> None:
        """Count a valid message that carries nothing usable: in the status, never warned."""
        if self.log.counts[reason] == 0:
            self.get_logger().info(f"{first_text} (counted in {STATUS_TOPIC}, not warned)")
        self.log.counts[reason] += 1

    def _convert(self, function, msg):
        """function(msg), or None after counting and warning when the message is unusable."""
        try:
            return function(msg)
        except InvalidMessage as exc:
            self._reject(exc.reason, str(exc))
            return None

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _age_violation(self, t_s: float, max_age_s: float = math.inf) -> str | None:
        """'stale' / 'future' against the node clock; None also while the clock has not started
        (sim time before the first /clock): nothing to compare with."""
        now_ns = self._now_ns()
        if now_ns <= 0:
            return None
        return age_violation(t_s, now_ns * 1e-9, max_age_s)

    def _ahead_text(self, t_s: float) -> str:
        return f"stamped {t_s - self._now_ns() * 1e-9:.3f} s ahead of the node clock"

    # --- status -------------------------------------------------------------------------------
    def _counted(self, name: str, callback):
        """``callback`` after counting its message on the node clock (the rate in /diagnostics)."""
        def counted(msg) -> None:
            self._rates[name].tick(self._now_ns() * 1e-9)
            callback(msg)
        return counted

    def _health(self):
        now_s, rejected = self._now_ns() * 1e-9, self.log.as_dict()
        td_s, td_sigma_s = self.tracker.time_offset
        rates = {name: meter.read(now_s) for name, meter in self._rates.items()}
        return tracker_health(self.tracker.phase, self.camera is not None, self._visible, self.n_frames_out,
                              td_s, td_sigma_s, self.frame_notes.as_dict(), rates, self.tracker.params,
                              rejected, self._rejected_delta.update(rejected))

    def _frames_flowing(self) -> bool:
        """Frames answered within STATUS_IDLE_S of the node clock: they carry the status."""
        if self._answered_at_ns is None:
            return False
        return 0 <= self._now_ns() - self._answered_at_ns < STATUS_IDLE_S * 1e9

    def _status_due(self, now_ns: int) -> bool:
        if self.tracker.phase is not self._phase:
            self._phase, self._status_dirty = self.tracker.phase, True
        return self._status.due(now_ns, self._status_dirty)

    def _status_changed(self) -> None:
        self._status_dirty = True
        self._on_status_timer()

    def _on_status_timer(self) -> None:
        """Without answered frames the node clock carries the status (_release does otherwise)."""
        if not self._frames_flowing():
            now_ns = self._now_ns()
            if self._status_due(now_ns):
                self._publish_status(now_ns)

    def _publish_status(self, now_ns: int | None = None) -> None:
        now_ns = self._now_ns() if now_ns is None else now_ns
        status = {"t": round(now_ns * 1e-9, 3), "phase": self.tracker.phase.value,
                  "camera_info": self.camera is not None, "frames_out": self.n_frames_out,
                  "rejected": self.log.as_dict(), "frame_notes": self.frame_notes.as_dict()}
        # The camera time offset t_d (image stamp - exposure) and its sigma: what a user reads
        # off a flight to calibrate time_offset_initial_s.
        td_s, td_sigma_s = self.tracker.time_offset
        status["time_offset_s"], status["time_offset_sigma_s"] = round(td_s, 4), round(td_sigma_s, 4)
        # Predictions that wanted the IMU (motion_input 'imu') and fell back to the odometry's velocity.
        status["motion_from_odometry"] = self.tracker.motion_from_odometry
        self.pub_status.publish(String(data=json.dumps(status, separators=(",", ":"))))
        self._status.sent(now_ns)
        self._status_dirty = False

    # --- callbacks ----------------------------------------------------------------------------
    def _on_camera_info(self, msg: CameraInfo) -> None:
        camera = self._convert(camera_from_info, msg)
        if camera is not None:
            self.camera = camera  # an invalid CameraInfo is one bad message: the last valid model stays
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
        if msg.header.frame_id != self.frames.camera_optical:
            self._reject("image_frame_id",
                         f"expected '{self.frames.camera_optical}', got '{msg.header.frame_id[:40]}'")
            return
        if msg.header.stamp.nanosec >= 1_000_000_000:
            self._reject("bad_stamp", f"nanosec {msg.header.stamp.nanosec} >= 1e9")
            return
        image = self._convert(image_to_array, msg)
        if image is None:
            return
        key = stamp_to_ns(msg.header.stamp)
        max_age_s = self.node_params.max_image_age_s
        why = self._age_violation(key * 1e-9, max_age_s if max_age_s > 0.0 else math.inf)
        if why == "stale":
            self._reject("stale_image", f"{(self._now_ns() - key) * 1e-9:.3f} s old")
            return
        if why == "future":
            # A wrong clock: the frame would wait for odometry that never comes (and, processed,
            # make every later frame 'out_of_order').
            self._reject("image_future", self._ahead_text(key * 1e-9))
            return
        self._emit(self.tracker.submit_frame(CameraFrame(key * 1e-9, image, self.camera, key)))

    def _on_odom(self, msg: Odometry | bytes) -> None:  # bytes: a raw subscription (ros/cdr.py)
        envelope = self.node_params.envelope
        world, body = self.frames.world, self.frames.body
        sample = self._convert(lambda m: vehicle_state_from_odometry(m, envelope, world, body), msg)
        if sample is None:
            return
        accepted, results = self._into_history("odom", sample, self.tracker.add_odom,
                                               "sample not accepted by the odometry history")
        if accepted:
            self._answers.odometry(message_stamp_ns(msg, "odom"))
        self._emit(results)

    def _on_imu(self, msg: Imu | bytes) -> None:
        sample = self._convert(lambda m: imu_sample_from_msg(m, self.frames.body), msg)
        if sample is not None:
            self._emit(self._into_history("imu", sample, self.tracker.add_imu,
                                          "NaN/inf, beyond 16 g or a non-unit attitude")[1])

    def _into_history(self, kind: str, sample, add, invalid_text: str) -> tuple[bool, list[FrameResult]]:
        """An odometry or IMU sample into its history: (accepted, the frames it made processable).
        Refused as '<kind>_future' when stamped ahead of the node clock (as the newest sample it
        would push every real one out of the history), '<kind>_invalid' when the history refuses it."""
        if self._age_violation(sample.t_s) == "future":
            self._reject(f"{kind}_future", self._ahead_text(sample.t_s))
            return False, []
        accepted, results = add(sample)
        if not accepted:
            self._reject(f"{kind}_invalid", invalid_text)
        return accepted, results

    def _on_range(self, msg: Range) -> None:
        converted = self._convert(range_sample_from_msg, msg)  # 'range_malformed': a nanosec >= 1e9
        if converted is None:
            return
        sample, low, high = converted
        if self._age_violation(sample.t_s) == "future":
            self._reject("range_future", self._ahead_text(sample.t_s))
            return
        if math.isinf(sample.range_m):
            self._count_quietly(RANGE_INF_REASONS[sample.range_m],
                                f"lidar range {sample.range_m} (REP 117: no usable distance): "
                                "altitude fallback")
            return
        if not self.tracker.add_range(sample, low, high):
            self._reject("range_invalid", f"range {sample.range_m} outside [{low}, {high}] or not finite")

    # --- output -------------------------------------------------------------------------------
    def _emit(self, results: list[FrameResult]) -> None:
        if results:  # a frame's counts go out with its answer, not at the node clock's now
            self._answered_at_ns = self._now_ns()
        for result in results:
            self._answers.add(result.key, (result.key, *self._answer(result)))
        self._release()

    def _answer(self, result: FrameResult) -> tuple[bool, Odometry | None]:
        """The checks and counts of one processed frame -> (visible, the estimate to publish)."""
        if result.filter_reset is not None:
            self._reject(result.filter_reset, f"filter state not finite at t = {result.t_s:.3f} s: "
                                              "reset to empty", error=True)
        if result.rejected is not None:
            self._reject(result.rejected, f"frame at t = {result.t_s:.3f} s")
            # Still one answer per frame the tracker took (the lockstep simulator waits for
            # it): e.g. the first frames, whose pairing instant stamp - t_d lies before the
            # first odometry, would otherwise cost the simulator its dead-node limit.
            return False, None
        if result.frame_note in FRAME_NOTES_COUNTED:
            self.frame_notes.reject(result.frame_note, f"frame at t = {result.t_s:.3f} s")
            self._status_changed()
        visible, estimate = bool(result.visible), result.estimate
        if estimate is not None:
            why = estimate_violation(estimate, self.node_params.envelope)
            if why is not None:
                # Beyond what the camera can see: the filter state is wrong, not the world.
                self._reject("estimate_implausible", f"{why}: not published, filter reset", error=True)
                self.tracker.reset()
                return False, None
        return visible, None if estimate is None else target_odom_msg(estimate, stamp_from_ns(result.key),
                                                                      self.frames)

    def _release(self) -> None:
        """Publish the answers that are due (core.answers: at once on a vehicle; in lockstep when
        the simulator waits for them)."""
        for key_ns, visible, target in self._answers.due():
            # The estimate and the status before the answer on /visible: the simulator steps on
            # once it has that answer, so whatever it waits for must be the last of the frame's messages.
            if target is not None:
                self.pub_odom.publish(target)
                self._tf.send(odometry_transforms(target))  # quad_enu -> landing_target
                self.n_frames_out += 1
            if self._status_due(key_ns):
                self._publish_status(key_ns)
            self.pub_visible.publish(visibility_msg(stamp_from_ns(key_ns), visible, self.frames))
            self._visible = visible

def main(args=None) -> int:
    return run_node(IrBeaconTrackerNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
