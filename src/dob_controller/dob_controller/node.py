"""dob_controller_node: altitude/attitude control at the state rate.

One control step per accepted /quad/odom message (400 Hz from the simulator
or the bridge), output stamped with that state's stamp, so a lockstep
simulator gets exactly one command per step. States closer together than
0.5 / rate_hz are skipped (counted). No algorithm lives here: see
dob_controller.core. Parameters: gains, bandwidths and timeouts change at run
time without resetting the observer (settings.py); the rest is read-only.

Safety behaviour (README, "dob_controller: bad input"):
* before the first valid setpoint: zero wrench (motors idle);
* setpoint older than setpoint_timeout_s: hold level attitude, the last
  yaw and the last altitude setpoint (hover), warn;
* state rejected (NaN/inf, wrong frame, non-unit quaternion, outside the
  envelope, older than state_timeout_s, stamped in the future, older than the
  last step): no output for it, counted by reason (status "rejections");
* setpoint rejected (the same, altitude outside the envelope, too tilted,
  stamped in the future): the last good one stays, counted;
* a non-finite value inside the controller: observer and reference reset to
  the measured state, counted ("nonfinite_resets"), logged as an error; it
  never reaches /quad/wrench_cmd;
* no state for state_timeout_s (node clock: sim time under use_sim_time, so a
  slow process in a lockstep simulation is not a lost state): stop commanding (nothing is
  published until a valid state returns; the simulator or the flight
  controller's own failsafe takes over), say so.
"""

from __future__ import annotations

import json
import math
import sys

from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.frames import FrameNames
from precland_common.core.health import CountDelta, RateMeter
from precland_common.core.stamps import age_violation
from precland_common.ros import interfaces
from precland_common.ros.conversions import message_stamp_ns, stamp_from_ns
from precland_common.ros.diagnostics import Diagnostics
from precland_common.ros.guard import RejectionLog, guarded
from precland_common.ros.node_main import run_node
from precland_common.ros.params import NodeParameters
from rclpy.node import Node
from std_msgs.msg import String

from dob_controller import conversions
from dob_controller.core.health import controller_health
from dob_controller.core.supervisor import HOLD, IDLE, TRACK
from dob_controller.settings import (
    ControllerSettings,
    build_settings,
    build_supervisor,
    controller_gains,
    parameter_specs,
)

STATUS_PERIOD_S = 1.0  # /dob_controller/status: once per second of state stamps, and on every change


class DobControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("dob_controller", **kwargs)
        self.counts = {"steps": 0, "rejected_state": 0, "rejected_setpoint": 0, "stale_state": 0,
                       "stale_setpoint_steps": 0, "skipped_rate": 0, "repeated_state": 0,
                       "saturated_steps": 0, "nonfinite_resets": 0}
        self.rejections = RejectionLog(self.get_logger())
        # Raises ParameterError naming the parameter: run_node reports it and exits non-zero.
        self.parameters = NodeParameters(self, parameter_specs(), build_settings, apply=self._apply)
        self.settings: ControllerSettings = self.parameters.objects
        self.supervisor, self.vehicle = build_supervisor(self.settings)
        # Read-only: the frame ids of every output and every input check, fixed at start-up.
        self.frames = FrameNames.from_parameter(self.settings.top.frame_prefix)
        self._max_tilt_rad = math.radians(self.settings.top.setpoint_max_tilt_deg)

        self._pub_wrench = self.create_publisher(WrenchStamped, interfaces.WRENCH_CMD,
                                                 interfaces.COMMAND_QOS)
        self._pub_dist = self.create_publisher(AccelStamped, interfaces.DISTURBANCE_ESTIMATE,
                                               interfaces.COMMAND_QOS)
        self._pub_status = self.create_publisher(String, interfaces.CONTROLLER_STATUS, interfaces.STATE_QOS)
        on_state = guarded(self._on_state, self.rejections, "state")  # no message may kill the node
        on_setpoint = guarded(self._on_setpoint, self.rejections, "setpoint")
        # Setpoint first: when a setpoint and a state are both waiting, rclpy's executor takes
        # them in creation order, so the state is answered with the newest setpoint (in lockstep
        # the planner's setpoint for t_k is always published before the state of t_k).
        sub_sp = self.create_subscription(PoseStamped, interfaces.SETPOINT_ATT_ALT, on_setpoint,
                                          interfaces.COMMAND_QOS)
        # Raw: the state as its bytes, read without building an Odometry object (400 Hz).
        sub_state = self.create_subscription(Odometry, interfaces.QUAD_ODOM, on_state, interfaces.SENSOR_QOS,
                                             raw=True)
        self._wrench_bytes = conversions.WrenchWriter(self.frames)
        self._last_wrench: bytes | None = None  # the newest command as published (see _on_state)
        self._rate_state, self._rate_setpoint = RateMeter(sub_state.topic_name), RateMeter(sub_sp.topic_name)
        self._rejected_delta = CountDelta()
        # Watchdog, status and diagnostics on the node's clock: sim time when use_sim_time (1 Hz
        # of sim time in a bag), the system clock on a vehicle.
        self.create_timer(0.05, self._watchdog)
        # The status on every change and once per second of state stamps from the step; this
        # timer only when no step published it for 1.5 periods (no states: then every 2 s). A
        # timer due at the sim instant of a step runs before or after it, so in lockstep its
        # counts would differ from run to run.
        self.create_timer(STATUS_PERIOD_S, self._on_status_timer)
        self._status_t_ns: int | None = None  # node clock at the last status
        self._status_second: int | None = None  # whole second of the state stamp of the step's last
        Diagnostics(self).every_second(self._health, self.rejections)

        self._setpoint = None  # (xi_sp, stamp ns)
        self._last_step_ns: int | None = None  # stamp of the state of the last step
        self._last_state_ns: int | None = None  # node clock at the last valid state
        self._state_stale = False
        self._mode = IDLE
        self._setpoint_age_s = float("inf")
        top = self.settings.top
        self.get_logger().info(
            f"{top.controller} controller at {top.rate_hz:.0f} Hz, state timeout {top.state_timeout_s} s, "
            f"setpoint timeout {top.setpoint_timeout_s} s, body frame {self.frames.body}")

    # -- parameters ---------------------------------------------------------------
    def _apply(self, settings: ControllerSettings, changed: set) -> None:
        """A run-time change (gains, bandwidths, timeouts): swapped in, no state reset."""
        self.supervisor.apply(controller_gains(settings), settings.reference, settings.top.setpoint_timeout_s)
        self.settings = settings
        self._max_tilt_rad = math.radians(settings.top.setpoint_max_tilt_deg)

    # -- inputs -------------------------------------------------------------------
    def _reject(self, counter: str, reason: str, why: str) -> None:
        self.counts[counter] += 1
        self.rejections.reject(reason, why)

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_setpoint(self, msg: PoseStamped) -> None:
        self._rate_setpoint.tick(self._now_s())
        try:
            xi_sp = conversions.setpoint_from_pose(msg, self._max_tilt_rad, self.settings.envelope,
                                                   self.frames)
            t_ns = message_stamp_ns(msg, "setpoint")
        except conversions.InvalidMessage as exc:
            self._reject("rejected_setpoint", exc.reason, str(exc))
            return
        if t_ns < 0:  # no time (rclpy's Time refused it with an exception before)
            self._reject("rejected_setpoint", "setpoint_stamp_negative",
                         f"setpoint stamped {t_ns * 1e-9:.3f} s")
            return
        # A setpoint from the future would never go stale (the hold would never engage).
        if age_violation(t_ns * 1e-9, self._now_s(), math.inf) == "future":
            self._reject("rejected_setpoint", "setpoint_future",
                         f"setpoint stamped {t_ns * 1e-9 - self._now_s():.3f} s ahead")
            return
        self._setpoint = (xi_sp, t_ns)

    def _on_state(self, msg: Odometry | bytes) -> None:
        """One state (serialized: the subscription is raw, see precland_common/ros/cdr.py; a
        message object from a test) -> one control step."""
        now_ns = self.get_clock().now().nanoseconds
        now_s = now_ns * 1e-9
        self._rate_state.tick(now_s)
        try:  # the conversion first: bytes that are no Odometry are 'odom_malformed', whatever their length
            state = conversions.state_from_odometry(msg, self.settings.envelope, self.frames)
            t_ns = message_stamp_ns(msg, "odom")
        except conversions.InvalidMessage as exc:
            self._reject("rejected_state", exc.reason, str(exc))
            return
        if t_ns < 0:  # no time (rclpy's Time refuses it)
            self._reject("rejected_state", "state_stamp_negative", f"state stamped {t_ns * 1e-9:.3f} s")
            return
        t_s = t_ns * 1e-9  # stamps as integer ns here: rclpy Time objects cost more than the checks
        age = age_violation(t_s, now_s, self.settings.top.state_timeout_s)
        if age == "stale":
            self._reject("stale_state", "state_stale", f"state is {now_s - t_s:.3f} s old")
            return
        if age == "future":  # would also block every later state as "too close to the last step"
            self._reject("rejected_state", "state_future", f"state stamped {t_s - now_s:.3f} s ahead")
            return
        if self._last_step_ns is not None and t_ns < self._last_step_ns:
            self._reject("rejected_state", "state_out_of_order", "state older than the last step")
            return
        self._last_state_ns = now_ns
        if self._state_stale:
            self._state_stale = False
            self.get_logger().info("state is back: commanding again")
            self._publish_status()
        if t_ns == self._last_step_ns:
            # The state just stepped, again (the lockstep simulator resends an odometry it has no
            # answer to yet; a duplicate delivery): no second step; its command again, the same
            # bytes (the first may be what was lost: a writer that matched the reader late).
            self.counts["repeated_state"] += 1
            if self._last_wrench is not None:
                self._pub_wrench.publish(self._last_wrench)
            return
        if self._last_step_ns is not None:
            dt_s = (t_ns - self._last_step_ns) * 1e-9
            if dt_s < 0.5 / self.settings.top.rate_hz:
                self.counts["skipped_rate"] += 1
                return
        self._last_step_ns = t_ns
        self._last_wrench = None  # until this step's command is out (a step that raised has none)
        self._step(state, t_ns)

    # -- control step -------------------------------------------------------------
    def _step(self, state, t_ns: int) -> None:
        sp_xi, sp_t = (None, None) if self._setpoint is None else (
            self._setpoint[0], self._setpoint[1] * 1e-9)
        step = self.supervisor.step(state, t_ns * 1e-9, sp_xi, sp_t)
        self._setpoint_age_s = step.setpoint_age_s
        if step.reset:
            self.counts["nonfinite_resets"] += 1
            self.rejections.reject("internal_nonfinite", "a non-finite command or disturbance estimate: "
                                   "observer and reference reset to the measured state", error=True)
            self._publish_status()
        if step.mode == IDLE:
            self._set_mode(IDLE, "no setpoint yet: motors idle")
        elif step.mode == HOLD:
            self.counts["stale_setpoint_steps"] += 1
            self._set_mode(HOLD, f"setpoint {step.setpoint_age_s:.2f} s old: holding level attitude "
                                 f"at z = {sp_xi[0]:.2f} m")
        else:
            self._set_mode(TRACK, "tracking setpoints")
        if step.output is not None:
            self.counts["steps"] += 1
            if step.output.allocation.saturated:
                self.counts["saturated_steps"] += 1
        self._last_wrench = self._wrench_bytes(t_ns, step.u)
        self._pub_wrench.publish(self._last_wrench)
        # Built only for a reader (the recorder, a plot): building and publishing it was about a
        # fifth of this callback's time under cProfile, 400 times a second, with nobody taking it.
        if step.output is not None and self._pub_dist.get_subscription_count() > 0:
            self._pub_dist.publish(conversions.disturbance_message(
                stamp_from_ns(t_ns), step.disturbance_estimate, self.frames))
        second = t_ns // 1_000_000_000
        if second != self._status_second:
            self._status_second = second
            self._publish_status()

    def _set_mode(self, mode: str, why: str) -> None:
        if mode != self._mode:
            # One call site per severity: rclpy refuses to change it between calls.
            if mode == HOLD:
                self.get_logger().warning(why)
            else:
                self.get_logger().info(why)
            self._mode = mode
            self._publish_status()

    def _watchdog(self) -> None:
        if self._last_state_ns is None or self._state_stale:
            return
        silent_s = (self.get_clock().now().nanoseconds - self._last_state_ns) * 1e-9
        if silent_s > self.settings.top.state_timeout_s:
            self._state_stale = True
            self.counts["stale_state"] += 1
            self.get_logger().error(
                f"no valid state for {silent_s:.2f} s: stopped commanding until it returns")
            self._publish_status()

    def _health(self):
        top, now_s = self.settings.top, self._now_s()
        rejected = self.rejections.as_dict()
        return controller_health(self._mode, self._last_state_ns is not None, self._state_stale,
                                 self._setpoint_age_s, top.rate_hz, top.state_timeout_s,
                                 top.setpoint_timeout_s, dict(self.counts), self._rate_state.read(now_s),
                                 self._rate_setpoint.read(now_s), rejected,
                                 self._rejected_delta.update(rejected))

    def _on_status_timer(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self._status_t_ns is None or not 0 <= now_ns - self._status_t_ns < 1.5 * STATUS_PERIOD_S * 1e9:
            self._publish_status()

    def _publish_status(self) -> None:
        status = dict(self.counts, mode=self._mode, state_stale=self._state_stale,
                      controller=self.settings.top.controller, rejections=self.rejections.as_dict())
        self._pub_status.publish(String(data=json.dumps(status)))
        self._status_t_ns = self.get_clock().now().nanoseconds


def main(args=None) -> int:
    return run_node(DobControllerNode, "dob_controller", args)


if __name__ == "__main__":
    sys.exit(main())
