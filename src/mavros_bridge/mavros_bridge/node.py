"""mavros_bridge_node: thin ROS 2 wrapper around the bridge core.

Timers run on the steady clock: the link, the FCU's failsafes and the
setpoint stream live in real time, and a paused /clock must not keep a stale
stream alive. Output stamps are ROS time (the node clock, so use_sim_time is
honoured): FCU timestamps mapped through :class:`FcuClock`.

No message or call can take the node down: every subscription, timer and
service handler is guarded (an exception is counted as ``<name>_error``,
logged, and a service still answers), and every rejection goes through one
:class:`RejectionLog` (first occurrence of each reason logged at once, then a
summary), whose counts are in the status JSON.
"""

from __future__ import annotations

import select
import sys
import threading
import time
from collections import Counter

from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.frames import FrameNames
from precland_common.core.validation import ParameterError
from precland_common.ros.conversions import stamp_from_s
from precland_common.ros.diagnostics import Diagnostics
from precland_common.ros.guard import RejectionLog, guarded, guarded_async_service, log_at
from precland_common.ros.interfaces import (
    COMMAND_QOS,
    LANDING_TARGET_ODOM,
    QUAD_IMU,
    QUAD_ODOM,
    QUAD_RANGE,
    SENSOR_QOS,
    SETPOINT_ATT_ALT,
    STATE_QOS,
    WRENCH_CMD,
)
from precland_common.ros.node_main import run_node
from precland_common.ros.params import NodeParameters
from precland_common.ros.tf import TfBroadcaster, odometry_transforms
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from rcl_interfaces.msg import Log
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from sensor_msgs.msg import Imu, Range
from std_msgs.msg import Bool, String
from std_srvs.srv import SetBool, Trigger

from mavros_bridge import conversions as conv
from mavros_bridge.core import commands
from mavros_bridge.core.fcu import (
    SETPOINT_MODES,
    CommandTracker,
    FcuMonitor,
    mode_command,
    resolve_mode,
    result_name,
)
from mavros_bridge.core.health import bridge_health
from mavros_bridge.core.link import MavlinkLink, load_signing_key
from mavros_bridge.core.params import BridgeParams, build, parameter_specs
from mavros_bridge.core.statustext import FcuText, StatusTextAssembler
from mavros_bridge.core.streams import OK as STREAM_OK
from mavros_bridge.core.streams import StreamManager
from mavros_bridge.core.telemetry import (
    ImuSample,
    OdomSample,
    RangeSample,
    TelemetryAssembler,
    message_time_s,
)
from mavros_bridge.core.timesync import FcuClock

STREAM_MESSAGES = {  # MAVLink message -> (id, parameter of its requested rate)
    "ATTITUDE_QUATERNION": (mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, "stream_rate_attitude_hz"),
    "LOCAL_POSITION_NED": (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, "stream_rate_position_hz"),
    "HIGHRES_IMU": (mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, "stream_rate_imu_hz"),
    "DISTANCE_SENSOR": (mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR, "stream_rate_range_hz"),
}
REBOOT_OFFSET_JUMP_S = 1.0  # the FCU-to-ROS offset rising this much at once: its boot time restarted
# FCU texts are events: reliable, a burst at boot must not be cut to the last one.
STATUSTEXT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Requests wait in the service's queue while the executor is busy: rclpy's default depth of 10
# lost 39 of 60 concurrent calls (never answered). A request beyond what the FCU can take is
# answered "busy" (one outstanding COMMAND_LONG per command).
SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=256, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


class MavrosBridge(Node):
    def __init__(self, **kwargs):
        super().__init__("mavros_bridge", **kwargs)
        # Raises ParameterError naming the parameter: run_node reports it and exits non-zero.
        self.parameters = NodeParameters(self, parameter_specs(), build, apply=self._apply)
        self.p: BridgeParams = self.parameters.objects
        # Read-only: the frame ids of every output and of every input's frame check.
        self.frames = FrameNames.from_parameter(self.p.frame_prefix)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._t0 = self._now()
        self.counters: Counter[str] = Counter()  # events (sent, stream stops, other systems' traffic)
        self.rejections = RejectionLog(self.get_logger())  # rejected input, by '<source>.<reason>'
        key = None
        if self.p.signing_key_file:
            try:
                key = load_signing_key(self.p.signing_key_file)
            except (OSError, ValueError) as exc:
                raise ParameterError("signing_key_file", str(exc)) from exc
        self._link = MavlinkLink(self.p.connection_url, self.p.system_id, self.p.component_id,
                                 self.p.serial_baud)
        if key is not None:
            self._link.enable_signing(key, self.p.signing_link_id, self.p.signing_accept_unsigned,
                                      time.time())
        p = self.p
        self._fcu = FcuMonitor(p.link_timeout_s, p.target_system_id, p.target_component_id)
        self._heartbeats_ignored_seen = 0
        self._tracker = CommandTracker(p.system_id, p.component_id)
        self._streams = StreamManager({name: (msg_id, getattr(p, rate)) for name, (msg_id, rate)
                                       in STREAM_MESSAGES.items()},
                                      p.stream_retry_initial_s, p.stream_retry_max_s,
                                      p.stream_silence_periods, p.stream_silence_min_s)
        self._fcu_reboots = 0
        self._offset_seen_s: float | None = None
        self._statustext = StatusTextAssembler()
        self._reason_waiters: list[tuple[float, Future]] = []  # (deadline, resolved on STATUSTEXT)
        self._failsafe = commands.Failsafe(p.failsafe_action, p.failsafe_level_s)
        self._failsafe_mode_due: str | None = None  # mode role to ask for once the command is free
        self._stream_reason = "no_setpoint"
        self._telemetry = TelemetryAssembler(p.telemetry_timeout_s, p.range_field_of_view_rad, p.envelope,
                                             p.telemetry_max_accel_mps2, p.telemetry_max_range_m)
        self._clock_sync = FcuClock(outlier_s=p.time_outlier_s, confirm_s=p.time_step_confirm_s)
        self._stream = commands.SetpointStream(p.setpoint_timeout_s, p.hover_thrust_n, p.hover_throttle,
                                               p.climb_rate_gain_per_s, p.max_climb_rate_mps,
                                               p.max_descent_rate_mps)
        self._streaming = False
        self._link_stats_seen: Counter[str] = Counter()

        self._pub_odom = self.create_publisher(Odometry, QUAD_ODOM, SENSOR_QOS)
        self._pub_imu = self.create_publisher(Imu, QUAD_IMU, SENSOR_QOS)
        self._pub_range = self.create_publisher(Range, QUAD_RANGE, SENSOR_QOS)
        # On a vehicle the bridge is the state source: /tf of every /quad/odom, as rover_sim's.
        self._tf = TfBroadcaster(self)
        self._pub_connected = self.create_publisher(Bool, "~/connected", STATE_QOS)
        self._pub_status = self.create_publisher(String, "~/status", STATE_QOS)
        self._pub_statustext = self.create_publisher(Log, "~/statustext", STATUSTEXT_QOS)
        self._diagnostics = Diagnostics(self, lambda: f"fcu system {self._fcu.state.system_id}")
        log = self.rejections
        self.create_subscription(PoseStamped, SETPOINT_ATT_ALT, guarded(self._on_setpoint, log, "setpoint"),
                                 COMMAND_QOS)
        self.create_subscription(WrenchStamped, WRENCH_CMD, guarded(self._on_wrench, log, "wrench"),
                                 COMMAND_QOS)
        self.create_subscription(Odometry, LANDING_TARGET_ODOM,
                                 guarded(self._on_landing_target, log, "landing_target"), COMMAND_QOS)
        # Services await the FCU's COMMAND_ACK, which the poll timer receives:
        # they must not share its (mutually exclusive) callback group.
        services = ReentrantCallbackGroup()
        self.create_service(SetBool, "~/arm", self._guarded_service(self._on_arm, "arm"),
                            qos_profile=SERVICE_QOS, callback_group=services)
        for role in ("offboard", "land", "hold"):
            self.create_service(Trigger, f"~/set_mode/{role}",
                                self._guarded_service(self._mode_service(role), f"set_mode_{role}"),
                                qos_profile=SERVICE_QOS, callback_group=services)

        clk = self._steady
        # Bytes are handled as they arrive: a reader thread only waits on the
        # transport (select) and wakes the executor, which does all the work, so
        # every callback stays on one thread. The poll timer is the fallback
        # (and the link-loss watchdog).
        poll = guarded(self._poll, log, "poll")
        self._wake = self.create_guard_condition(poll)
        self._drained = threading.Event()
        self._stop_reader = threading.Event()
        self._reader = threading.Thread(target=self._wait_for_bytes, name="mavlink_reader", daemon=True)
        self._reader.start()
        self.create_timer(1.0 / self.p.poll_rate_hz, poll, clock=clk)
        self.create_timer(1.0 / self.p.heartbeat_rate_hz,
                          guarded(self._link.send_heartbeat, log, "heartbeat"), clock=clk)
        self.create_timer(1.0 / self.p.setpoint_rate_hz, guarded(self._stream_tick, log, "stream"), clock=clk)
        self.create_timer(1.0, guarded(self._publish_status, log, "status"), clock=clk)
        self._diagnostics.every_second(self._health, log, clock=clk)
        self._link.send_heartbeat()
        self._publish_status()
        signing = "on" if self.p.signing_key_file else "off"
        self.get_logger().info(f"MAVLink link on {self.p.connection_url} (signing {signing}); "
                               "waiting for the FCU heartbeat")

    def _apply(self, p: BridgeParams, changed: set) -> None:
        """A run-time change (stream tuning, landing target, timeouts, mode names): no reconnect."""
        self.p = p
        self._stream.configure(p.setpoint_timeout_s, p.hover_thrust_n, p.hover_throttle,
                               p.climb_rate_gain_per_s, p.max_climb_rate_mps, p.max_descent_rate_mps)
        self._telemetry.configure(p.envelope, p.telemetry_max_accel_mps2, p.telemetry_max_range_m)
        self._failsafe.configure(p.failsafe_action, p.failsafe_level_s)

    # --- helpers
    def _now(self) -> float:
        return self._steady.now().nanoseconds * 1e-9

    def _ros_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _reject(self, source: str, exc: conv.BadInput) -> None:
        self.rejections.reject(f"{source}.{exc.reason}", f"{source}: {exc}")

    def _guarded_service(self, handler, name: str):
        """An async service handler that always answers, its calls and answers counted."""
        answering = guarded_async_service(handler, self.rejections, name)

        async def wrapper(request, response):
            self.counters[f"services.{name}.calls"] += 1
            response = await answering(request, response)
            self.counters[f"services.{name}.answered"] += 1
            return response
        return wrapper

    # --- FCU -> ROS
    def _wait_for_bytes(self) -> None:
        while not self._stop_reader.is_set():
            fd = self._link.fileno()
            try:
                readable = fd is not None and select.select([fd], [], [], 0.1)[0]
            except (OSError, ValueError, TypeError):  # closed or replaced by a reconnect
                readable = False
            if not readable:
                if fd is None:
                    self._stop_reader.wait(0.05)
                continue
            self._drained.clear()
            self._wake.trigger()
            self._drained.wait(0.05)  # let the executor drain before selecting again

    def _poll(self) -> None:
        msgs = self._link.read()
        self._drained.set()
        # Arrival times taken after the read are >= the true arrival, which is
        # what the lower-envelope offset estimator needs.
        now, ros_now = self._now(), self._ros_now()
        for msg in msgs:
            try:
                self._handle(msg, now, ros_now)
            except Exception as exc:  # noqa: BLE001 - one odd message must not stop the link
                self.rejections.reject("link.handler_exceptions", f"dropped {msg.get_type()}: {exc!r}",
                                       error=True)
        if self._fcu.update(now):
            self.get_logger().error(f"FCU link lost: no heartbeat for {self.p.link_timeout_s} s")
            self._publish_status()
        self._tracker.expire(now)
        for text in self._statustext.expire(now):
            self._on_fcu_text(text, ros_now)
        self._expire_reason_waiters(now)
        if self._fcu.state.connected:
            self._manage_streams(now)
        self._warn_link_errors()

    def _warn_link_errors(self) -> None:
        for key in ("bad_data", "bad_signature", "parser_exceptions", "transport_errors"):
            new = self._link.stats[key] - self._link_stats_seen[key]
            if new > 0:
                self._link_stats_seen[key] = self._link.stats[key]
                self.get_logger().warning(f"MAVLink link: {self._link.stats[key]} {key} so far (dropped)",
                                          throttle_duration_sec=2.0)

    def _handle(self, msg, now: float, ros_now: float) -> None:
        mtype = msg.get_type()
        if mtype == "HEARTBEAT":
            was_connected = self._fcu.state.connected
            changed = self._fcu.on_heartbeat(msg, now)
            if self._fcu.ignored_heartbeats != self._heartbeats_ignored_seen:
                self._heartbeats_ignored_seen = self._fcu.ignored_heartbeats
                self.rejections.reject("heartbeat.not_fcu", f"autopilot heartbeat from system "
                                       f"{msg.get_srcSystem()} component {msg.get_srcComponent()}: "
                                       f"not the FCU (target component {self.p.target_component_id})")
            if changed:
                if not was_connected:
                    self._on_connected()
                self._publish_status()
            return
        s = self._fcu.state
        if not s.connected or (msg.get_srcSystem(), msg.get_srcComponent()) != (s.system_id, s.component_id):
            # Another system or component (GCS, gimbal, camera): its ATTITUDE is not the vehicle's.
            self.counters["telemetry.not_from_fcu"] += 1
            return
        if mtype == "COMMAND_ACK":
            if not self._tracker.on_ack(msg):
                self.counters["commands.ack_not_ours"] += 1
            return
        if mtype == "TIMESYNC":
            self._answer_timesync(msg, ros_now)
            return
        if mtype == "STATUSTEXT":
            for text in self._statustext.feed(msg, now):
                self._on_fcu_text(text, ros_now)
            return
        self._streams.on_message(msg.get_msgId(), now)
        t_fcu = message_time_s(msg)
        if t_fcu is not None and not self._clock_sync.observe(t_fcu, ros_now):
            if not self._clock_sync.confirmed(t_fcu):
                self.counters["telemetry.waiting_for_clock"] += 1  # the first ~time_step_confirm_s
                return
            # Its time disagrees with the FCU clock (one sample must not shift the offset, and a
            # wrongly stamped message is worse than none): dropped before it touches any state.
            self.rejections.reject("telemetry.time_outlier", f"{mtype} at FCU time {t_fcu:.3f} s does not "
                                   f"match the offset {self._clock_sync.boot_offset_s}")
            return
        before = self._telemetry.rejections
        sample = self._telemetry.handle(msg)
        if self._telemetry.rejections != before:
            reason, detail = self._telemetry.last_rejection
            self.rejections.reject(f"telemetry.{reason}", f"{mtype}: {detail}")
        if sample is None:
            return
        t_ros = self._clock_sync.to_ros(sample.t_fcu_s)
        if t_ros is None:  # a sample whose time was not observed (cannot happen for the types above)
            return
        stamp = stamp_from_s(t_ros)
        if isinstance(sample, OdomSample):
            self._stream.set_altitude(float(sample.p_W_m[2]), now)
            odom = conv.odom_msg(sample, stamp, self.frames)
            self._pub_odom.publish(odom)
            # map -> <prefix>base_link (its pose) and map -> <prefix>quad_enu (/landing_target/odom's
            # frame: at the vehicle, map axes), the same stamp.
            self._tf.send(odometry_transforms(odom, self.frames.target_relative))
        elif isinstance(sample, ImuSample):
            self._pub_imu.publish(conv.imu_msg(sample, stamp, self.frames))
        elif isinstance(sample, RangeSample):
            self._pub_range.publish(conv.range_msg(sample, stamp, self.frames, self.p.range_noise_std_m))

    def _answer_timesync(self, msg, ros_now: float) -> None:
        """Answer the FCU's TIMESYNC request with our clock expressed in FCU boot time.

        PX4 then estimates an offset of ~0 to us, so its sync_stamp() of our
        LANDING_TARGET.time_usec (FCU boot time already) is the tracker's
        measurement time rather than the arrival time.
        """
        if msg.tc1 != 0:
            return  # a reply to someone else's request
        t_boot = self._clock_sync.boot_time_of(ros_now)
        if t_boot is not None and t_boot > 0.0:
            self._link.send_timesync_reply(int(t_boot * 1e9), msg.ts1)

    def _on_connected(self) -> None:
        s = self._fcu.state
        self.get_logger().info(f"FCU connected: system {s.system_id}, autopilot {s.autopilot}, "
                               f"mode {s.mode}, {'armed' if s.armed else 'disarmed'}")
        self._streams.request_all(self._now())

    # --- streams: requested one at a time (COMMAND_ACK names only the command), retried
    def _manage_streams(self, now: float) -> None:
        offset = self._clock_sync.boot_offset_s
        if offset is not None and self._offset_seen_s is not None and \
                offset - self._offset_seen_s > REBOOT_OFFSET_JUMP_S:
            self._fcu_reboots += 1
            jump_s = offset - self._offset_seen_s
            self.get_logger().warning(f"FCU rebooted (its boot time restarted {jump_s:.1f} s back): "
                                      "requesting every stream again")
            self._streams.request_all(now)
        if offset is not None:
            self._offset_seen_s = offset
        for stream in self._streams.check(now):
            self.counters[f"streams.silent.{stream.name}"] += 1
            silence_s = self._streams.silence_s(stream)
            self.get_logger().warning(f"{stream.name} stopped arriving for {silence_s:g} s "
                                      "(FCU reboot, lost request?): requesting it again")
        if self._tracker.busy(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL):
            return
        stream = self._streams.next_request(now)
        if stream is None:
            return

        def done(result: int, name=stream.name) -> None:
            accepted = result == mavlink.MAV_RESULT_ACCEPTED
            self._streams.on_result(name, accepted, result_name(result), self._now())
            if not accepted:
                rate_hz = self._streams.streams[name].rate_hz
                self.get_logger().warning(f"FCU did not grant {name} at {rate_hz:g} Hz: "
                                          f"{result_name(result)}; retrying", throttle_duration_sec=10.0)
        self._send_command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, done, float(stream.msg_id),
                           stream.interval_us)

    # --- the FCU's words
    def _on_fcu_text(self, text: FcuText, ros_now: float) -> None:
        self.counters[f"statustext.{text.severity_name.lower()}"] += 1
        name = f"fcu.{self._fcu.state.autopilot}"
        self._pub_statustext.publish(conv.log_msg(text, stamp_from_s(ros_now), name))
        line = f"FCU {text.severity_name}: {text.text}"
        log_at(self.get_logger(), text.log_level, line)  # one line of two severities raised in rclpy
        for _, waiter in self._reason_waiters:
            if not waiter.done():
                waiter.set_result(True)
        self._reason_waiters = []

    def _expire_reason_waiters(self, now: float) -> None:
        keep = []
        for deadline, waiter in self._reason_waiters:
            if now >= deadline:
                if not waiter.done():
                    waiter.set_result(False)
            else:
                keep.append((deadline, waiter))
        self._reason_waiters = keep

    async def _fcu_reason(self, since_s: float) -> str:
        """The FCU's STATUSTEXT since a refused command was sent, waiting briefly for one."""
        texts = self._statustext.since(since_s)
        if not texts and self.p.command_reason_wait_s > 0.0:
            waiter = Future()
            self._reason_waiters.append((self._now() + self.p.command_reason_wait_s, waiter))
            await waiter
            texts = self._statustext.since(since_s)
        return "; ".join(t.text for t in texts[-3:])

    def _health(self):
        s = self._fcu.state
        streams = self._streams.streams
        att, pos = streams.get("ATTITUDE_QUATERNION"), streams.get("LOCAL_POSITION_NED")
        attitude_ok = att.state == STREAM_OK if att else self._telemetry.q_WB_xyzw is not None
        position_ok = pos.state == STREAM_OK if pos else self._telemetry.latest_position is not None
        return bridge_health(s, dict(self._link.stats), self.p.link_timeout_s,
                             self._streams.report(self._now()), self._fcu_reboots, attitude_ok,
                             position_ok, self._clock_sync.boot_offset_s,
                             self._clock_sync.stats, self._streaming, self._stream_reason,
                             self._failsafe.engaged_s is not None, self._failsafe.engagements)

    def _publish_status(self) -> None:
        s = self._fcu.state
        self._pub_connected.publish(Bool(data=s.connected))
        extra = {
            "streaming": self._streaming,
            "thrust_mode": commands.resolve_thrust_mode(self.p.thrust_mode, s.autopilot),
            "link": {k: int(v) for k, v in sorted(self._link.stats.items())},
            "rejected": self.rejections.as_dict(),
            "telemetry_rejected": {k: int(v) for k, v in sorted(self._telemetry.rejected.items())},
            "fcu_time_offset_s": self._clock_sync.boot_offset_s,
            "time_sync": self._clock_sync.stats,
            "streams": self._streams.report(self._now()),
            "streams_unavailable": self._streams.unavailable(),
            "fcu_reboots": self._fcu_reboots,
            "health": {item.name: {"level": item.level, "message": item.message} for item in self._health()},
            "failsafe": {"action": self.p.failsafe_action, "engaged": self._failsafe.engaged_s is not None,
                         "engagements": self._failsafe.engagements},
        }
        # 'counters': events and rejections in one flat dict (as before); 'rejected': only the latter.
        counters = self.counters + self.rejections.counts
        self._pub_status.publish(String(data=conv.status_json(s, counters, extra)))

    # --- ROS -> FCU
    def _on_setpoint(self, msg: PoseStamped) -> None:
        try:
            q, z = conv.setpoint_from_pose(msg, self.p.envelope, self.frames)
            conv.require_recent(msg.header.stamp, self._ros_now(), self.p.setpoint_timeout_s)
        except conv.BadInput as exc:
            return self._reject("setpoint", exc)
        self._stream.set_setpoint(q, z, self._now())

    def _on_wrench(self, msg: WrenchStamped) -> None:
        try:
            u1 = conv.thrust_from_wrench(msg, self.p.max_thrust_n, self.frames)
            conv.require_recent(msg.header.stamp, self._ros_now(), self.p.setpoint_timeout_s)
        except conv.BadInput as exc:
            return self._reject("wrench", exc)
        self._stream.set_thrust(u1, self._now())

    def _flying_our_setpoints(self) -> bool:
        """The FCU is armed in a mode that flies SET_ATTITUDE_TARGET."""
        s = self._fcu.state
        modes = SETPOINT_MODES.get(s.autopilot, set()) | {resolve_mode("offboard", self.p.offboard_mode,
                                                                        s.autopilot)}
        return s.connected and s.armed and s.mode in modes

    def _stream_tick(self) -> None:
        self._send_stream_setpoint()
        # After this tick's setpoint: the first level attitude of a failsafe reaches the FCU before
        # the hold / land mode request does (before, a fast FCU switched mode on a tilted setpoint).
        self._request_failsafe_mode()

    def _send_stream_setpoint(self) -> None:
        s = self._fcu.state
        now = self._now()
        if not s.connected:
            decision = commands.StreamDecision(None, "link_down")
        else:
            mode = commands.resolve_thrust_mode(self.p.thrust_mode, s.autopilot)
            decision = self._stream.decide(mode, now)
            level_thrust = 0.5 if mode == "climb_rate" else self.p.hover_throttle
            was_engaged = self._failsafe.engaged_s is not None
            flying = self._flying_our_setpoints() and (self._streaming or was_engaged)
            last_q = self._stream.setpoint.value[0] if self._stream.setpoint is not None else None
            decision, mode_role = self._failsafe.step(decision, flying, last_q, level_thrust, now)
            if mode_role is not None:
                self._failsafe_mode_due = mode_role
            if self._failsafe.engaged_s is not None and not was_engaged:
                self.get_logger().error(f"setpoint input stale ({decision.reason}) while the FCU flies "
                                        f"our setpoints: failsafe '{self.p.failsafe_action}' (level "
                                        f"attitude, zero climb for up to {self.p.failsafe_level_s:g} s)")
        self._stream_reason = decision.reason
        if decision.target is None:
            self.counters[f"stream.stopped.{decision.reason}"] += 1
            if self._streaming:
                self._streaming = False
                self.get_logger().warning(f"setpoint stream stopped ({decision.reason}): "
                                          "the FCU's offboard-loss failsafe will engage")
                self._publish_status()
            return
        if not self._streaming:
            self._streaming = True
            self.get_logger().info("setpoint stream started")
            self._publish_status()
        self.counters["stream.sent"] += 1
        time_boot_ms = int((self._now() - self._t0) * 1e3)
        self._link.send_attitude_target(decision.target, time_boot_ms, s.system_id,
                                        self.p.target_component_id)

    def _on_landing_target(self, msg: Odometry) -> None:
        try:
            r_W = conv.target_from_odom(msg, self.p.envelope, self.frames)
            stamp_s = conv.require_recent(msg.header.stamp, self._ros_now(), self.p.landing_target_max_age_s)
            q_WB = self._telemetry.q_WB_xyzw
            position = self._telemetry.latest_position
            if not self._fcu.state.connected or q_WB is None or position is None:
                raise conv.BadInput("no_vehicle_state", "no FCU attitude/position yet")
            frame = commands.resolve_landing_target_frame(self.p.landing_target_frame,
                                                          self._fcu.state.autopilot)
            try:
                target = commands.landing_target(frame, r_W, q_WB, position[1])
            except commands.NotEncodable as exc:  # behind the envelope check: should never happen
                raise conv.BadInput("not_encodable", str(exc)) from exc
        except conv.BadInput as exc:
            return self._reject("landing_target", exc)
        t_boot = self._clock_sync.boot_time_of(stamp_s)
        if self._link.send_landing_target(target, int(max(0.0, t_boot or 0.0) * 1e6)):
            self.counters["landing_target.sent"] += 1
        else:
            self.counters["landing_target.not_sent"] += 1

    def _request_failsafe_mode(self) -> None:
        """Ask the FCU for the failsafe's mode (hold / land) as soon as DO_SET_MODE is free."""
        role = self._failsafe_mode_due
        s = self._fcu.state
        if role is None or not s.connected or self._tracker.busy(mavlink.MAV_CMD_DO_SET_MODE):
            return
        self._failsafe_mode_due = None
        name = resolve_mode(role, getattr(self.p, f"{role}_mode"), s.autopilot)
        try:
            params = mode_command(s.autopilot, s.mav_type, name)
        except KeyError:
            self.get_logger().error(f"failsafe: mode '{name}' unknown for autopilot '{s.autopilot}'")
            return

        def done(result: int) -> None:
            self.counters[f"failsafe.mode.{result_name(result)}"] += 1
            log_at(self.get_logger(), 20 if result == mavlink.MAV_RESULT_ACCEPTED else 40,
                   f"failsafe: mode {name} -> {result_name(result)}")
        self._send_command(mavlink.MAV_CMD_DO_SET_MODE, done, *params)

    # --- commands and services
    def _send_command(self, command: int, on_done, *params: float) -> float:
        """COMMAND_LONG to the FCU, ``on_done(MAV_RESULT or ACK_TIMEOUT)`` later; returns the
        steady time it was sent (the caller checked the link and that the command is free)."""
        s = self._fcu.state
        now = self._now()
        self._tracker.start(command, now, self.p.command_ack_timeout_s, on_done)
        self._link.send_command_long(s.system_id, self.p.target_component_id, command, *params)
        return now

    async def _command(self, command: int, *params: float) -> tuple[bool, str]:
        """Send and await the COMMAND_ACK; a refusal carries the FCU's STATUSTEXT reason, if any."""
        if not self._fcu.state.connected:
            return False, "FCU not connected"
        if self._tracker.busy(command):
            self.counters["commands.busy"] += 1
            return False, "busy: the same command is still waiting for the FCU's COMMAND_ACK; try again"
        future = Future()
        sent_s = self._send_command(command, future.set_result, *params)
        result = await future
        if result == mavlink.MAV_RESULT_ACCEPTED:
            return True, result_name(result)
        reason = await self._fcu_reason(sent_s)
        return False, f"{result_name(result)}: {reason}" if reason else result_name(result)

    async def _on_arm(self, request, response):
        ok, text = await self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if request.data else 0.0)
        response.success, response.message = ok, f"{'arm' if request.data else 'disarm'}: {text}"
        self.get_logger().info(f"~/arm -> {response.message}")
        return response

    def _mode_service(self, role: str):
        async def handler(request, response):
            s = self._fcu.state
            if role == "offboard" and not self._streaming:
                # PX4 refuses OFFBOARD without a setpoint stream; ArduCopter would just level off.
                response.success = False
                response.message = "setpoint stream not running: publish setpoints first"
                return response
            name = resolve_mode(role, getattr(self.p, f"{role}_mode"), s.autopilot)
            try:
                params = mode_command(s.autopilot, s.mav_type, name)
            except KeyError:
                response.success = False
                response.message = f"mode '{name}' unknown for autopilot '{s.autopilot}'"
                return response
            ok, text = await self._command(mavlink.MAV_CMD_DO_SET_MODE, *params)
            response.success, response.message = ok, f"{name}: {text}"
            self.get_logger().info(f"~/set_mode/{role} -> {response.message}")
            return response
        return handler

    def destroy_node(self):
        self._stop_reader.set()
        self._drained.set()
        self._reader.join(timeout=1.0)
        self._link.close()
        return super().destroy_node()


def main(args=None) -> int:
    # ImportError: a serial link needs pyserial (rosdep key python3-serial).
    link_errors = (1, "cannot open the MAVLink link")
    return run_node(MavrosBridge, "mavros_bridge", args,
                    startup_errors={OSError: link_errors, ValueError: link_errors, ImportError: link_errors})


if __name__ == "__main__":
    sys.exit(main())
