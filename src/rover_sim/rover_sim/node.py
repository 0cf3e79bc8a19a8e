"""rover_sim_node: the simulated vehicle, rover and sensors on ROS topics.

Thin wrapper over rover_sim.core.sim.Simulation: parameters in, messages
out, the lockstep barrier and the real-time timer. No physics here.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections import deque

import numpy as np
import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.frames import FrameNames
from precland_common.core.health import CountDelta, RateMeter
from precland_common.core.stamps import FUTURE_TOLERANCE_S, IMU_COVER_PERIODS, NS_PER_S
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import message_stamp_ns, stamp_from_ns
from precland_common.ros.diagnostics import Diagnostics
from precland_common.ros.guard import RejectionLog, guarded, guarded_service, log_at
from precland_common.ros.node_main import STOP_REQUESTED, run_node
from precland_common.ros.params import NodeParameters
from precland_common.ros.tf import TfBroadcaster, odometry_transforms
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image, Imu, Range
from std_msgs.msg import String
from std_srvs.srv import Trigger

from precland_interfaces.msg import TargetVisibility
from rover_sim import conversions as conv
from rover_sim.core.health import BarrierState, sim_health
from rover_sim.core.sim import SimParams, Simulation
from rover_sim.params import NodeParams, build_all, clock_period_steps, parameter_specs, setpoint_period_steps

SIM_EVENTS = itf.SIM_EVENTS  # std_msgs/String, JSON, STATE_QOS
_NO_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
LINGER_GRACE_S = 0.5  # after a /sim/events subscriber matched: time to deliver the outcome
STOP_POLL_S = 0.1  # a barrier wait looks at STOP_REQUESTED at least this often (wall clock)
SERVICE_EVERY_STEPS = 100  # lockstep: let the executor run the node's other entities this often
# An image is answerable once the tracker's odometry reaches its stamp up to this: just under the
# tracker's default odom_max_extrapolation_s (5 ms), whose float comparison can go either way at
# exactly 5 ms (a 40 Hz stream against 50 Hz images meets it every 100 ms), and waiting for an
# answer it cannot give costs the dead-node limit. With the default companion stream (/quad/odom's
# samples) every image the tracker can answer at once is waited for at once, as before that stream.
IMAGE_ANSWER_SLACK_NS = itf.LOCKSTEP_IMAGE_ANSWER_SLACK_NS


class _SubscriptionWaiter:
    """Wait on just the barrier subscriptions and run their callbacks, without the executor.

    ``executor.spin_once`` rebuilds a wait set over every entity of the node
    (parameter services, timers, event handlers) each call, ~0.2 ms here,
    which alone would cap lockstep near real time. A wait set of the three
    barrier subscriptions, reused, takes ~15 us per message. Uses rclpy's
    implementation module (pinned rclpy 7.1.6); falls back to the executor
    if that is unavailable.
    """

    def __init__(self, node: Node, subs: list):
        self._subs = [s for s in subs if s is not None]
        try:
            from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
            self._ws = _rclpy.WaitSet(len(self._subs), 0, 0, 0, 0, 0, node.context.handle)
        except (ImportError, AttributeError, TypeError):  # pragma: no cover - other rclpy versions
            self._ws = None

    def wait(self, executor, timeout_s: float) -> None:
        if self._ws is None:
            executor.spin_once(timeout_sec=timeout_s)
            return
        ws = self._ws
        ws.clear_entities()
        for sub in self._subs:
            ws.add_subscription(sub.handle)
        ws.wait(int(timeout_s * 1e9))
        # Only the subscriptions the wait found ready: a take on an empty one cost ~40 us of CPU,
        # three of them per wake-up (what arrives meanwhile is taken at the next wait).
        ready = ws.get_ready_entities("subscription")
        for sub in self._subs:
            if sub.handle.pointer not in ready:
                continue
            while True:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                sub.callback(taken[0])


class _Barrier:
    """What lockstep has received on one topic it waits for.

    Each is stamped: the barrier for an output stamped t holds once a message
    stamped >= t has arrived (the wrench answers the odometry of step k, the
    setpoint opens step k, /landing_target/visible answers an image by its
    stamp). Lockstep waits for as long as it takes: a slow process
    never changes the flight. A peer is declared dead when it leaves the graph
    or stays silent for lockstep_timeout_s (the dead-node limit, wall clock):
    counted as a timeout. A 'visible'/'setpoint' barrier is then *stalled*,
    skipped until that topic delivers again (messages are still taken while
    waiting for others). The wrench barrier never stalls (each missing answer
    is one counted timeout, the step goes on with the last command) unless
    the controller has left the graph: then the vehicle falls instead of the
    world waiting the limit at every step.
    """

    def __init__(self, name: str, can_stall: bool):
        self.name = name
        self.can_stall = can_stall
        self.stamp_ns = -1
        self.count = 0
        self.stalled_at: int | None = None  # count when it stalled
        self.sub = None

    def present(self) -> bool:
        return self.sub is not None and self.sub.get_publisher_count() > 0

    def received(self, stamp_ns: int) -> None:
        self.count += 1
        self.stamp_ns = max(self.stamp_ns, stamp_ns)

    def active(self) -> bool:
        """False while stalled; un-stalls once messages flow again."""
        if self.stalled_at is None:
            return True
        if self.count > self.stalled_at:
            self.stalled_at = None
            return True
        return False


class RoverSimNode(Node):
    def __init__(self, **kwargs):
        super().__init__("rover_sim", **kwargs)
        # Raises ParameterError naming the parameter; main() reports it and exits non-zero.
        # `-p rover.speed_mps:=4` (an integer) is fine: it is widened to a double.
        self.parameters = NodeParameters(self, parameter_specs(), build_all, apply=self._apply)
        self.node_params: NodeParams
        self.sim_params: SimParams
        self.node_params, self.sim_params = self.parameters.objects
        self.sim = Simulation(self.sim_params)
        self.frames = FrameNames.from_parameter(self.node_params.frame_prefix)
        self._dt_ns = self.sim_params.dt_ns
        self._lockstep = self.node_params.mode == "lockstep"
        self._every_setpoint = setpoint_period_steps(self.node_params, self.sim_params)
        self._every_clock = clock_period_steps(self.node_params, self.sim_params)

        # Publishers without QoS-event handlers: each handler is one more waitable the
        # executor rebuilds its wait set from on every spin_once (measured: it doubled
        # the lockstep step time). QoS mismatches still show on the subscribers' side.
        def pub(msg_type, topic, qos=itf.SENSOR_QOS):
            return self.create_publisher(msg_type, topic, qos, event_callbacks=_NO_EVENTS)

        self._pub_odom = pub(Odometry, itf.QUAD_ODOM)
        self._pub_companion = pub(Odometry, itf.QUAD_ODOM_COMPANION)
        self._pub_imu = pub(Imu, itf.QUAD_IMU)
        self._pub_range = pub(Range, itf.QUAD_RANGE)
        self._pub_image = pub(Image, itf.CAMERA_IMAGE)
        self._pub_info = pub(CameraInfo, itf.CAMERA_INFO)
        self._pub_gps = pub(PointStamped, itf.ROVER_GPS)
        self._pub_truth = pub(Odometry, itf.SIM_QUAD_TRUTH)
        self._pub_rover = pub(Odometry, itf.SIM_ROVER_TRUTH)
        self._pub_clock = pub(ClockMsg, itf.CLOCK) if self._lockstep else None
        self._pub_events = pub(String, SIM_EVENTS, itf.STATE_QOS)
        self._tf = TfBroadcaster(self)

        self._u = np.zeros(4)
        p = self.sim_params
        self._write_odom = conv.OdometryWriter(p.estimate, frames=self.frames)
        self._write_companion = conv.OdometryWriter(p.estimate, p.companion_estimate, self.frames)
        self._write_imu = conv.ImuWriter(p.estimate, p.imu.accel_noise_std_mps2, p.imu.gyro_noise_std_radps,
                                         self.frames)
        self._odom: tuple | None = None  # (stamp ns, StateEstimate) of the newest /quad/odom
        self._odom_bytes = b""  # the newest /quad/odom as published, for a lockstep resend
        self._companion_bytes = b""  # the same for /quad/odom_companion
        self._clock_bytes = b""  # and /clock
        self._newest_odom_stamp_ns: int | None = None
        self._newest_companion_stamp_ns: int | None = None
        self._newest_imu_stamp_ns: int | None = None
        self._newest_image_stamp_ns = -1  # of the newest /camera/image_raw published
        # A tracker that integrates /quad/imu waits for the sample within IMU_COVER_PERIODS of the
        # image (ir_beacon_tracker ImuHistory.covers): an IMU later than the companion stream defers
        # the image's barrier until that sample is out, as the odometry does below.
        self._imu_answer_slack_ns = int(round(IMU_COVER_PERIODS * 1e9 / self.sim_params.imu.rate_hz))
        self._unanswered_images: deque[int] = deque()  # stamps of images lockstep has not yet waited for
        self.rejections = RejectionLog(self.get_logger())
        self.lockstep_timeouts: dict[str, int] = {b: 0 for b in ("visible", "setpoint", "wrench")}
        self.lockstep_resends: dict[str, int] = {"setpoint": 0, "wrench": 0}  # 'visible' is never resent
        self._barriers = {"visible": _Barrier("visible", True), "setpoint": _Barrier("setpoint", True),
                          "wrench": _Barrier("wrench", False)}
        # Guarded: nothing a message does may stop the simulated world (counted, logged).
        on_wrench = guarded(self._on_wrench, self.rejections, "wrench")
        self._barriers["wrench"].sub = self.create_subscription(WrenchStamped, itf.WRENCH_CMD, on_wrench,
                                                                itf.COMMAND_QOS, raw=True)  # bytes: cdr.py
        if self._lockstep:
            active = self.node_params.lockstep_barriers
            if "visible" in active:
                on_visible = guarded(self._on_visible, self.rejections, "visible")
                self._barriers["visible"].sub = self.create_subscription(
                    TargetVisibility, itf.LANDING_TARGET_VISIBLE, on_visible, itf.COMMAND_QUEUE_QOS)
            if "setpoint" in active:
                on_setpoint = guarded(self._on_setpoint, self.rejections, "setpoint")
                self._barriers["setpoint"].sub = self.create_subscription(
                    PoseStamped, itf.SETPOINT_ATT_ALT, on_setpoint, itf.COMMAND_QOS)
        self._waiter = _SubscriptionWaiter(self, [b.sub for b in self._barriers.values()])
        # /diagnostics on sim time, from the main loop (no timer: lockstep spins no executor for
        # it): once per simulated second, on pause and at the end.
        self._diagnostics = Diagnostics(self)
        self._diagnostics_s = 0  # the last whole simulated second published
        self._wrench_rate = RateMeter(self._barriers["wrench"].sub.topic_name)  # sim time
        self._rejected_delta, self._timeouts_delta = CountDelta(), CountDelta()
        self._info = conv.camera_info_msg(0, self.sim_params.camera, self.frames)
        self._stamp_offset_ns = 0 if self._lockstep else self.get_clock().now().nanoseconds
        self._events_dirty = True
        self._last_events_t_s = -math.inf  # sim time of the last /sim/events
        self._rest_since_s: float | None = None  # on a surface since (sim time), after a touchdown
        self.finished = False
        self._wall_start: float | None = None
        self._clock_sent_k = -1
        self.paused, self._resumed = False, False
        self._resume_srv = self.create_service(Trigger, itf.SIM_RESUME_SRV,
                                               guarded_service(self._on_resume, self.rejections, "resume"))
        self._publish_events()
        if not self._lockstep:
            self._wall0 = self._wall_start = time.monotonic()
            self.create_timer(self._dt_ns * 1e-9, self._on_realtime_tick,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"rover_sim: {self.node_params.mode} at {self.sim_params.plant.control_rate_hz:.0f} Hz, "
            f"seed {self.sim_params.seed}, rover {self.sim_params.rover.speed_mps} m/s")

    def _apply(self, objects, changed: set) -> None:
        """Run-time change of the pacing parameters (RUNTIME in rover_sim.params); the world is kept."""
        self.node_params = objects[0]

    # -- inputs -------------------------------------------------------------------------
    def _reject(self, what: str, message: str) -> None:
        self.rejections.reject(what, message)
        self._events_dirty = True

    def _on_wrench(self, msg: WrenchStamped | bytes) -> None:
        self._wrench_rate.tick(self.sim.t_s)
        try:
            u = conv.wrench_from_msg(msg, self.sim_params.plant.vehicle, self.frames)
            stamp = message_stamp_ns(msg, "wrench")
        except conv.InvalidMessage as exc:
            self._reject(exc.reason, str(exc))
            return
        # A command can answer only a state already published: one stamped later is not a
        # command for any step (in lockstep it would satisfy every later barrier for ever).
        newest_ns = self._newest_odom_stamp_ns if self._lockstep else (
            self.get_clock().now().nanoseconds + int(FUTURE_TOLERANCE_S * 1e9))
        if newest_ns is None or stamp > newest_ns:
            self._reject("wrench_future", f"stamped {stamp * 1e-9:.4f} s, after the newest state "
                                          f"({(newest_ns or 0) * 1e-9:.4f} s)")
            return
        if stamp < self._barriers["wrench"].stamp_ns:
            self._reject("wrench_stale", f"stamped {stamp * 1e-9:.4f} s, older than the last command "
                                         f"({self._barriers['wrench'].stamp_ns * 1e-9:.4f} s)")
            return
        self._u = u
        self._barriers["wrench"].received(stamp)

    def _on_setpoint(self, msg: PoseStamped) -> None:
        # Only its stamp matters here (the controller consumes the setpoint itself); one from
        # after the current step would satisfy every later setpoint barrier, as would a nanosec
        # not below 1e9 that adds up to a step's stamp ('setpoint_malformed').
        stamp = self._answer_stamp_ns(msg, "setpoint")
        if stamp is None:
            return
        if stamp > self._stamp(self.sim.t_ns):
            self._reject("setpoint_future", f"stamped {stamp * 1e-9:.4f} s, after the current step")
            return
        self._barriers["setpoint"].received(stamp)

    def _on_visible(self, msg: TargetVisibility) -> None:
        # Only its stamp matters here: the image it answers. One stamped after the newest image
        # would satisfy the barrier of images not yet taken ('visible_malformed': see _on_setpoint).
        stamp = self._answer_stamp_ns(msg, "visible")
        if stamp is None:
            return
        if stamp > self._newest_image_stamp_ns:
            self._reject("visible_future", f"stamped {stamp * 1e-9:.4f} s, after the newest image")
            return
        self._barriers["visible"].received(stamp)

    def _answer_stamp_ns(self, msg, what: str) -> int | None:
        """A barrier answer's stamp (ns); None, refused and counted, for one that is no stamp."""
        try:
            return message_stamp_ns(msg, what)
        except conv.InvalidMessage as exc:
            self._reject(exc.reason, str(exc))
            return None

    # -- outputs ------------------------------------------------------------------------
    def _stamp(self, t_ns: int) -> int:
        return t_ns + self._stamp_offset_ns

    def _summary(self) -> dict:
        sim = self.sim
        land = sim.landing
        crash = sim.crash
        return {
            "t_s": sim.t_s,
            "touchdown": land.as_dict() if land is not None else None,
            "touchdowns": [t.as_dict() for t in sim.touchdowns],
            "crash": None if crash is None else {"t_s": crash.t_s, "reason": crash.reason,
                                                  "surface": crash.surface},
            "lockstep_timeouts": sum(self.lockstep_timeouts.values()),
            "lockstep_timeouts_by_barrier": dict(self.lockstep_timeouts),
            "lockstep_resends": sum(self.lockstep_resends.values()),
            "lockstep_resends_by_barrier": dict(self.lockstep_resends),
            "rejected_inputs": self.rejections.as_dict(),
            "finished": self.finished,
            "paused": self.paused,
            "wall_time_s": self._wall_elapsed(),
            "realtime_factor": sim.t_s / self._wall_elapsed() if self._wall_elapsed() > 0 else None,
        }

    def _wall_elapsed(self) -> float:
        """Wall time since the first step (lockstep: after the start-up wait)."""
        return 0.0 if self._wall_start is None else time.monotonic() - self._wall_start

    def _publish_events(self, force: bool = True) -> None:
        # A change at most once per simulated second (not wall: in lockstep the messages would
        # depend on the machine's speed).
        now_s = self.sim.t_s
        if force or (self._events_dirty and now_s - self._last_events_t_s > 1.0):
            self._pub_events.publish(conv.events_msg(self._summary()))
            self._events_dirty = False
            self._last_events_t_s = now_s

    def _publish_diagnostics(self) -> None:
        sim, p = self.sim, self.node_params
        barriers = [BarrierState(b.name, b.name in p.lockstep_barriers, b.present(), b.stalled_at is not None,
                                 self.lockstep_timeouts[b.name]) for b in self._barriers.values()]
        rejected = self.rejections.as_dict()
        items = sim_health(self._lockstep, sim.t_s, self.sim_params.plant.control_rate_hz, self.paused,
                           self.finished, self._resume_srv.service_name, barriers,
                           self._timeouts_delta.update(self.lockstep_timeouts), p.lockstep_timeout_s,
                           self._wrench_rate.read(sim.t_s), sim.landing, len(sim.touchdowns), sim.crash,
                           rejected, self._rejected_delta.update(rejected))
        self._diagnostics.publish(items, stamp_from_ns(self._stamp(sim.t_ns)))

    def _publish_camera(self, frames) -> list[int]:
        stamps = []
        for stamp, frame in frames:
            s = self._stamp(stamp)
            # CameraInfo first: a tracker needs the intrinsics to use the image.
            self._info.header.stamp = stamp_from_ns(s)
            self._pub_info.publish(self._info)
            self._pub_image.publish(conv.image_msg(s, frame.image, self.frames))
            stamps.append(s)
            self._newest_image_stamp_ns = s
        return stamps

    def _publish_state(self, m) -> int | None:
        """Publish odom and imu (when delivered); returns the odom's stamp (None: none yet).
        As serialized bytes (ros/cdr.py): building the messages cost more than the physics."""
        if m.imu is not None:  # published below, in either branch
            self._newest_imu_stamp_ns = self._stamp(m.imu_stamp_ns)
            imu = self._write_imu(self._newest_imu_stamp_ns, m.imu)
        if m.estimate is None:
            if m.imu is not None:
                self._pub_imu.publish(imu)
            return None
        t = self._stamp(m.estimate_stamp_ns)
        self._newest_odom_stamp_ns = t
        self._odom = (t, m.estimate)
        odom = self._odom_bytes = self._write_odom(t, m.estimate)
        self._pub_odom.publish(odom)
        if m.imu is not None:
            self._pub_imu.publish(imu)
        for stamp, est in m.companion:
            s = self._stamp(stamp)
            self._newest_companion_stamp_ns = s
            if est is m.estimate and s == t and self.sim.companion.passes_through:
                # The default: this step's /quad/odom itself (same values and covariances).
                self._companion_bytes = odom
            else:
                self._companion_bytes = self._write_companion(s, est)
            self._pub_companion.publish(self._companion_bytes)
        return m.estimate_stamp_ns

    def _publish_clock(self, t_ns: int) -> None:
        self._clock_bytes = conv.clock_bytes(t_ns)
        self._pub_clock.publish(self._clock_bytes)

    # Lockstep resends (see _wait): each barrier's inputs as last published. Peers take a copy of
    # a stamp they have as a repeat: the controller counts it and sends that step's command
    # again; the planner, on a copy of its step's clock, sends that setpoint again (or steps
    # again if the step had no vehicle state); their odometry histories keep one sample per stamp.
    def _resend_odom(self) -> None:
        self._pub_odom.publish(self._odom_bytes)

    def _resend_setpoint_inputs(self) -> None:
        """What the planner's setpoint at this step needs: a vehicle state and the clock tick."""
        if self._companion_bytes:
            self._pub_companion.publish(self._companion_bytes)
        if self._clock_bytes:
            self._pub_clock.publish(self._clock_bytes)

    def _publish_slow(self, m) -> None:
        p = self.sim_params
        for stamp, r in m.range_m:
            self._pub_range.publish(conv.range_msg(self._stamp(stamp), r, p.lidar, self.frames))
        for stamp, g in m.rover_gps:
            self._pub_gps.publish(conv.point_msg(self._stamp(stamp), g))
        if not m.truth_due:
            return
        t = self._stamp(m.stamp_ns)
        # /tf at the ground-truth rate: the vehicle where its /quad/odom says (the state this
        # node provides, as an EKF's publisher would), the rover's platform where it truly is.
        # Each built only for a reader (a recorder, RViz): the lockstep loop's nodes read none.
        tf_wanted = self._tf.wanted()
        transforms = ([] if self._odom is None or not tf_wanted else odometry_transforms(
            conv.odometry_msg(*self._odom, p.estimate, frames=self.frames), self.frames.target_relative))
        if self.node_params.publish_ground_truth:
            if self._pub_truth.get_subscription_count() > 0:
                self._pub_truth.publish(conv.truth_odometry_msg(t, self.sim.truth, self.frames))
            if tf_wanted or self._pub_rover.get_subscription_count() > 0:
                rover = conv.rover_truth_msg(t, self.sim.rover_state, self.sim.rover.platform_pose(),
                                             self.frames)
                self._pub_rover.publish(rover)
                if tf_wanted:
                    transforms += odometry_transforms(rover)
        if tf_wanted:
            self._tf.send(transforms)

    def _advance(self) -> None:
        was_crashed = self.sim.crash is not None
        new = self.sim.step(self._u)
        if new or (self.sim.crash is not None and not was_crashed):
            first = len(self.sim.touchdowns) - len(new) + 1
            for n, td in enumerate(new, first):
                # The first contact once at INFO; the hops on the gear after it (dozens while
                # the vehicle settles) at DEBUG: all are in /sim/events, scored where it rests.
                log_at(self.get_logger(), 20 if n == 1 else 10, f"touchdown {n}: {json.dumps(td.as_dict())}")
            self._publish_events()
        d = self.node_params.duration_s
        if d > 0.0 and self.sim.t_s >= d - 1e-9:
            self.finished = True
        rest_s = self.node_params.finish_after_rest_s
        if self.sim.plant.on_surface is None or not self.sim.touchdowns:
            self._rest_since_s = None
        elif self._rest_since_s is None:
            self._rest_since_s = self.sim.t_s
        resting_s = None if self._rest_since_s is None else self.sim.t_s - self._rest_since_s
        if rest_s >= 0.0 and resting_s is not None and resting_s >= rest_s - 1e-9:
            self.finished = True
        if self.finished or self.sim.t_ns // NS_PER_S > self._diagnostics_s:
            self._diagnostics_s = self.sim.t_ns // NS_PER_S
            self._publish_diagnostics()
        if self.finished:
            self._publish_events()

    # -- lockstep -------------------------------------------------------------------------
    def _wait(self, executor, name: str, stamp_ns: int, resend=None) -> None:
        """Block (wall clock, bounded) until barrier ``name`` holds for the output stamped stamp_ns;
        ``resend()`` publishes that output again, each lockstep_resend_s without an answer."""
        barrier = self._barriers[name]
        if name not in self.node_params.lockstep_barriers or not barrier.present() or not barrier.active():
            return
        def held() -> bool:
            return barrier.stamp_ns >= stamp_ns
        now = time.monotonic()
        deadline = now + self.node_params.lockstep_timeout_s
        resend_s = self.node_params.lockstep_resend_s
        resend_at = now + resend_s if resend is not None and resend_s > 0.0 else math.inf
        silent = False  # woken once already without the barrier holding
        while not held():
            if STOP_REQUESTED.is_set():  # SIGINT/SIGTERM: the main loop stops after this step
                return
            now = time.monotonic()
            if now >= resend_at:
                # What it answers, again, byte for byte: a best-effort message can be lost (a
                # reader that matched our writer late: the first odometry). A peer that had it
                # and is only slow takes the copy as a repeat (same stamp), changing nothing.
                resend()
                self.lockstep_resends[name] += 1
                resend_at = now + resend_s
            left = deadline - now
            # Its publisher left the graph: a graph query, so not before the first wait (the
            # barrier usually holds after it), not on every step of this 400 Hz loop.
            gone = silent and not barrier.present()
            if left <= 0.0 or gone:
                self.lockstep_timeouts[name] += 1
                # Reported at once, not at the next simulated second: with a peer that is dead but
                # still in the graph every step waits the limit, and the start script waits for
                # this report (a timeout depends on the wall clock anyway: no repeatable bag to keep).
                self._publish_events()
                if barrier.can_stall or gone:
                    barrier.stalled_at = barrier.count
                limit_s = self.node_params.lockstep_timeout_s
                why = "its publisher left" if gone else f"nothing within {limit_s} s"
                self.get_logger().warning(
                    f"lockstep: {name} peer declared dead at the output stamped {stamp_ns * 1e-9:.4f} s "
                    f"({why}; {self.lockstep_timeouts[name]} timeouts); "
                    + ("not waiting for it until it publishes again" if barrier.can_stall or gone
                       else "going on with the last command"),
                    throttle_duration_sec=2.0)
                return
            self._waiter.wait(executor, min(left, resend_at - now, STOP_POLL_S))
            silent = True

    def _wait_for_answerable_images(self, executor) -> None:
        """The 'visible' barrier of each image the tracker can answer now: one stamped at most
        IMAGE_ANSWER_SLACK_NS after the newest /quad/odom_companion published (the tracker, which
        the start script feeds that stream, pairs an image with the odometry at its stamp minus
        its camera offset and extrapolates the newest sample by a few ms). A slower or later
        companion stream defers an image until its odometry is out, instead of waiting the
        dead-node limit for an answer the tracker cannot give yet. A tracker whose offset is
        above zero can answer sooner; the start script makes it hold the answer until this
        moment (its lockstep_answer_slack_s), else the run would not be bit-repeatable."""
        newest, imu = self._newest_companion_stamp_ns, self._newest_imu_stamp_ns
        while self._unanswered_images and newest is not None \
                and self._unanswered_images[0] <= newest + IMAGE_ANSWER_SLACK_NS \
                and (imu is None or self._unanswered_images[0] <= imu + self._imu_answer_slack_ns):
            self._wait(executor, "visible", self._unanswered_images.popleft())

    def _hold(self, executor) -> None:
        """lockstep_pause_at_s: serve (services, parameters) until /sim/resume, then go on."""
        self.paused = True
        self._publish_diagnostics()
        self._publish_events()
        self.get_logger().info(f"lockstep: paused at t = {self.sim.t_s:.4f} s until {itf.SIM_RESUME_SRV}")
        while not self._resumed and rclpy.ok() and not STOP_REQUESTED.is_set():
            executor.spin_once(timeout_sec=STOP_POLL_S)
        self.paused = False
        self._publish_events()

    def _on_resume(self, _request, response):
        response.success = self.paused
        response.message = "resumed" if self.paused else "not paused"
        if self.paused:
            self._resumed = True
        return response

    def wait_for_peers(self, executor) -> bool:
        """Before the first lockstep step: publishers of lockstep_wait_for, and our odom matched."""
        wanted = [b for b in self.node_params.lockstep_wait_for if b in self.node_params.lockstep_barriers]
        deadline = time.monotonic() + self.node_params.lockstep_startup_timeout_s

        def ready() -> bool:
            if not all(self._barriers[b].present() for b in wanted):
                return False
            if self._pub_clock.get_subscription_count() < self.node_params.lockstep_wait_for_clock_readers:
                return False
            return "wrench" not in wanted or self._pub_odom.get_subscription_count() > 0

        while not ready() and time.monotonic() < deadline and not STOP_REQUESTED.is_set():
            executor.spin_once(timeout_sec=0.05)
        if not ready() and not STOP_REQUESTED.is_set():
            self.get_logger().warning(
                f"lockstep: starting without publishers for {wanted} or "
                f"{self.node_params.lockstep_wait_for_clock_readers} /clock readers "
                f"({self._pub_clock.get_subscription_count()} matched) "
                f"after {self.node_params.lockstep_startup_timeout_s} s")
            return False
        # Matching is per endpoint: our writer seeing their reader does not mean their
        # reader has seen our writer yet (a best-effort first odometry would be lost).
        settle_until = time.monotonic() + self.node_params.lockstep_startup_settle_s
        while time.monotonic() < settle_until and not STOP_REQUESTED.is_set():
            executor.spin_once(timeout_sec=0.05)
        return True

    def lockstep_step(self, executor) -> None:
        if self._wall_start is None:
            self._wall_start = time.monotonic()
        if self._clock_sent_k != self.sim.k:
            self._publish_clock(self.sim.t_ns)
            self._clock_sent_k = self.sim.k
        m = self.sim.sense()
        self._unanswered_images.extend(self._publish_camera(m.camera))
        self._wait_for_answerable_images(executor)
        # The planner's timer first fires one period after t = 0 (rclpy timers start counting
        # when created): no setpoint is stamped 0, so step 0 has no setpoint barrier. Nor is one
        # published before the planner has a vehicle state: none before the first
        # /quad/odom_companion of an earlier step (it arrives late with a latency).
        if self.sim.k % self._every_setpoint == 0 and self.sim.k > 0 \
                and self._newest_companion_stamp_ns is not None:
            self._wait(executor, "setpoint", m.stamp_ns, self._resend_setpoint_inputs)
        odom_stamp = self._publish_state(m)
        self._publish_slow(m)
        self._wait_for_answerable_images(executor)  # those the companion estimate just published covers
        if odom_stamp is not None:  # the controller answers each odometry with its stamp
            self._wait(executor, "wrench", odom_stamp, self._resend_odom)
        # /clock t_{k+1} goes out before integrating [t_k, t_{k+1}): nothing of step k+1 is
        # observable yet, and the peers' handling of the clock overlaps our physics and sensing.
        next_ns = self.sim.t_ns + self._dt_ns
        pause_at = self.node_params.lockstep_pause_at_s
        if pause_at >= 0.0 and not self._resumed and next_ns >= round(pause_at * 1e9):
            self._hold(executor)  # the peers' clocks stand (at clock_rate_hz's last tick) till /sim/resume
        if (self.sim.k + 1) % self._every_clock == 0:  # clock_rate_hz: the peers' clocks in its steps
            self._publish_clock(next_ns)
        self._clock_sent_k = self.sim.k + 1
        self._advance()
        self._publish_events(force=False)

    def linger(self, executor) -> None:
        """After the run: serve until a /sim/events subscriber has been matched for
        LINGER_GRACE_S (it then has the transient-local outcome), at most linger_s."""
        start = time.monotonic()
        matched_since = None
        while rclpy.ok() and time.monotonic() - start < self.node_params.linger_s:
            if self._pub_events.get_subscription_count() > 0:
                matched_since = matched_since or time.monotonic()
                if time.monotonic() - matched_since >= LINGER_GRACE_S:
                    return
            else:
                matched_since = None
            executor.spin_once(timeout_sec=0.05)

    # -- real time -----------------------------------------------------------------------
    def _on_realtime_tick(self) -> None:
        due = int((time.monotonic() - self._wall0) * 1e9) // self._dt_ns
        n = min(due - self.sim.k, self.node_params.realtime_max_catchup_steps)
        for _ in range(max(0, n)):
            if self.finished:
                return
            m = self.sim.sense()
            self._publish_camera(m.camera)
            self._publish_state(m)
            self._publish_slow(m)
            self._advance()
        self._publish_events(force=False)


def main(args=None) -> int:
    return run_node(RoverSimNode, "rover_sim", args, spin=_run)


def _run(node: RoverSimNode) -> int:
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if node.node_params.mode == "lockstep":
            node.wait_for_peers(executor)
            while rclpy.ok() and not node.finished and not STOP_REQUESTED.is_set():
                node.lockstep_step(executor)
                if node.sim.k % SERVICE_EVERY_STEPS == 0:  # parameter services, graph events
                    executor.spin_once(timeout_sec=0.0)
        else:
            while rclpy.ok() and not node.finished and not STOP_REQUESTED.is_set():
                executor.spin_once(timeout_sec=0.1)
        node.get_logger().info(f"{'stopped' if STOP_REQUESTED.is_set() else 'finished'} at "
                               f"t = {node.sim.t_s:.3f} s: {json.dumps(node._summary())}")
        if not STOP_REQUESTED.is_set():
            node.linger(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
