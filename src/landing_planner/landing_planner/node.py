"""landing_planner_node: the planner core behind a lifecycle node (I/O, timers, QoS, logging only).

configure: build the planner from the parameters (a bad value fails the transition; the
           reason is logged and published on /landing_planner/state), create the
           subscriptions, the setpoint publisher and the (stopped) timers
activate:  start the 100 Hz setpoint timer and the 1 Hz state timer
deactivate: stop them; the mission is reset to IDLE (the controller then holds)
cleanup:   release everything
The start/abort services and /landing_planner/state exist from construction so
that a request before configure/activate is answered with a clear refusal and
the lifecycle state (with a failed configure's reason) is visible.

Parameters (precland_common.ros.params): every change is validated through
PlannerParams (and the shared Envelope for ``envelope.*``) and refused with the
reason. While configured, gains, limits, thresholds and the envelope apply at
the next step (the mission state is kept), except what a phase fixes when it
is entered (the fallback spot, the abort altitude) and the prediction horizon
of a target estimate already received; rate_hz and schedule_mode change only
while unconfigured; autostart and frame_prefix (the vehicle's frame ids, every input's frame
check) are read-only.

No message or call may take the node down: every callback, timer and service
handler is guarded (an exception is counted as ``<name>_error``, logged, and a
service still answers), an invalid lifecycle transition is refused and answered
(success false), every input is checked for plausibility against the envelope
and for its stamp against the node clock, and no setpoint leaves the node
unless it is finite, level within tilt_max_deg and inside the envelope's
altitudes. Rejections are counted by reason (RejectionLog: the first of each
kind is logged at once, then a summary at most every 5 s) and published in the
"rejected" object of /landing_planner/state, on change (at most every
STATE_MIN_INTERVAL_S) and at 1 Hz while active.
"""

from __future__ import annotations

import sys
from collections import deque

import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry
from precland_common.core.envelope import ENVELOPE_DOCS, Envelope
from precland_common.core.frames import FrameNames
from precland_common.core.health import CountDelta, StatusSchedule
from precland_common.core.params import Doc, ParamSpec, build_dataclass, specs
from precland_common.core.validation import ParameterError
from precland_common.ros import interfaces as itf
from precland_common.ros.diagnostics import Diagnostics
from precland_common.ros.guard import RejectionLog, guarded, guarded_service
from precland_common.ros.node_main import run_node, spin_until_shutdown
from precland_common.ros.params import NodeParameters
from rclpy.clock import ClockType
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import String
from std_srvs.srv import Trigger

from landing_planner import conversions as conv
from landing_planner.core.health import planner_health
from landing_planner.core.params import PlannerParams, make_params, parameter_specs
from landing_planner.core.planner import LandingPlanner
from landing_planner.core.types import InputRejected
from precland_interfaces.msg import TargetVisibility

NODE_NAME = "landing_planner"
AUTOSTART = ParamSpec("autostart", False,
                      Doc("configure and activate at start-up (exit 1 if configure fails)", read_only=True))
FRAME_PREFIX = ParamSpec("frame_prefix", "", Doc(
    "prefix of this vehicle's frame ids ('uav1/': /quad/odom's child_frame_id must be uav1/base_link, "
    "/landing_target/odom's frame_id uav1/quad_enu; map is shared); empty = the plain names",
    read_only=True))
# Read once at start-up (autostart, frame_prefix): declared read-only, and a bad value stops the
# node (it cannot be fixed later), unlike the planner's own parameters, whose errors are reported
# by configure.
PLANNER_FIELDS = frozenset(PlannerParams.__dataclass_fields__)
# Plausibility bounds of the inputs and the setpoint: the node's, not the core's (the in-process
# campaign runs the core on the simulator's own values).
ENVELOPE_SPECS = specs(Envelope(), ENVELOPE_DOCS, "envelope.")
# The default service queue (10) dropped 40 of 60 concurrent start/abort calls unanswered.
SERVICE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
STATE_MIN_INTERVAL_S = 0.2  # /landing_planner/state on a change of the counts, at most this often
STATE_PERIOD_S = 1.0  # ... and at least this often while active
MAX_DEFERRED_INPUTS = 200  # answers kept for the next step; beyond (no steps) taken at once
# Valid messages with nothing usable (REP 117 ranges) and the planner's own idle steps: counted in
# "rejected", not warned (no_setpoint: first occurrence and summaries only, no state publication).
QUIET_REASONS = frozenset({"range_no_return", "range_too_close"})


def build_params(values: dict) -> tuple[PlannerParams, Envelope]:
    return (make_params({k: v for k, v in values.items() if k in PLANNER_FIELDS}),
            build_dataclass(Envelope, values, "envelope."))


class LandingPlannerNode(LifecycleNode):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._specs = {s.name: s for s in [*parameter_specs(), *ENVELOPE_SPECS]}
        self.log = RejectionLog(self.get_logger())  # counts for the node's life (not reset by configure)
        self._state_schedule = StatusSchedule(STATE_PERIOD_S, STATE_MIN_INTERVAL_S)  # node clock
        self._state_dirty = False
        # Start-up errors are deferred (the node comes up unconfigured and configure reports them),
        # except autostart's and frame_prefix's, which raise ParameterError (run_node: exit 2).
        self.parameters = NodeParameters(self, [*self._specs.values(), AUTOSTART, FRAME_PREFIX], build_params,
                                         apply=self._apply, refuse=self._refuse_change,
                                         defer_errors=True, static_read_only=False)
        # The frame ids every input is checked against and the setpoint is stamped in.
        self.frames = FrameNames.from_parameter(self.get_parameter(FRAME_PREFIX.name).value)
        self.params: PlannerParams | None = None
        objects = self.parameters.objects
        self.envelope: Envelope = objects[1] if objects is not None else Envelope()
        self.planner: LandingPlanner | None = None
        self._visible_stamp_s: float | None = None  # of the last visibility taken
        self._active = False
        self._lifecycle = "unconfigured"
        self._configure_error = ""
        self._sim_time = False  # use_sim_time, read at configure
        self._deferred: deque = deque()  # the tracker's answers for the next step (_on_target)
        self._clock_ns: int | None = None  # the newest /clock (sim time)
        self._subs = []
        self._topics: dict[str, str] = {}  # input name -> resolved topic, while configured
        # Not "_timers": that is rclpy Node's own list of the node's timers (the executor's view);
        # replacing it in on_configure dropped the state and diagnostics timers from the executor.
        self._active_timers = []  # the step and state timers, running while active
        self._setpoint_pub = None
        # A plain publisher (not a lifecycle one): the state, and why configure failed, must be
        # visible while unconfigured too.
        self._state_pub = self.create_publisher(String, itf.PLANNER_STATE, itf.STATE_QOS)
        for srv, handler, name in ((itf.START_LANDING_SRV, self._on_start, "start_landing"),
                                   (itf.ABORT_SRV, self._on_abort, "abort")):
            self.create_service(Trigger, srv, guarded_service(handler, self.log, name),
                                qos_profile=SERVICE_QOS)
        # rclpy's ChangeState handler raises RCLError ("Transition is not registered") on a
        # transition the current state does not have, which kills the node: check it first.
        change_state = self._service_change_state
        self._lifecycle_change_state = change_state.callback
        change_state.callback = guarded_service(self._on_change_state, self.log, "change_state")
        self.create_timer(STATE_MIN_INTERVAL_S, guarded(self._on_state_timer, self.log, "state_timer"))
        # In every lifecycle state (a plain timer, not gated by activate): why it is not working
        # is what diagnostics are for.
        self._rejected_delta = CountDelta()
        Diagnostics(self).every_second(self._health, self.log)
        if self.parameters.startup_error is not None:  # say it now, not only at the first configure
            self.get_logger().error(f"{self._startup_error_text()}")
        # After an accepted change the last configure's error is out of date: the state shows
        # what is wrong now (a remaining start-up error, or nothing) at once.
        self.add_post_set_parameters_callback(self._after_parameter_change)
        self._publish_state()
        if self.parameters.startup_error is None and not self.get_parameter("autostart").value:
            self.get_logger().info("unconfigured: configure and activate through the lifecycle "
                                   f"services ({itf.PLANNER_CHANGE_STATE_SRV}) or start with autostart:=true")

    # ------------------------------------------------------------- parameters
    def _refuse_change(self, names: set) -> str | None:
        if self.planner is None:
            return None  # unconfigured: anything valid, used at the next configure
        static = sorted(n for n in names if n in self._specs and not self._specs[n].doc.runtime)
        if static:
            return (f"{', '.join(static)}: changes only while unconfigured "
                    "(deactivate and clean up the lifecycle node first)")
        return None

    def _apply(self, objects: tuple[PlannerParams, Envelope], changed: set) -> None:
        """While configured: the next planner step uses the new values; the mission is kept."""
        params, self.envelope = objects
        if self.planner is not None:
            self.planner.set_params(params)
            self.params = params

    # -------------------------------------------------------------- lifecycle
    def _on_change_state(self, request, response):
        """lifecycle_msgs/ChangeState: a transition the current state does not have is refused
        (success false, counted, logged) instead of raising inside rclpy."""
        current = self._state_machine.current_state[1]
        available = {tid: label for tid, label, *_ in self._state_machine.available_transitions}
        wanted = request.transition.label
        ok = wanted in available.values() if wanted else request.transition.id in available
        if not ok:
            self._reject("lifecycle_transition_refused",
                         f"transition {wanted or request.transition.id} is not possible from '{current}' "
                         f"(possible: {', '.join(f'{label} ({tid})' for tid, label in available.items())})")
            response.success = False
            return response
        return self._lifecycle_change_state(request, response)

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.params, self.envelope = self.parameters.build_current()
        except ParameterError as err:
            self._configure_error = f"configure failed: {err}"
            self.get_logger().error(self._configure_error)
            self._publish_state()
            return TransitionCallbackReturn.FAILURE
        self._configure_error = ""
        self.planner = LandingPlanner(self.params)
        self._visible_stamp_s = None
        for msg_type, topic, callback, name, qos, raw in (
                (Odometry, itf.QUAD_ODOM, self._on_odom, "odom", itf.SENSOR_QOS, True),
                (Range, itf.QUAD_RANGE, self._on_range, "range", itf.SENSOR_QOS, False),
                (PointStamped, itf.ROVER_GPS, self._on_gps, "gps", itf.SENSOR_QOS, False),
                (Odometry, itf.LANDING_TARGET_ODOM, self._on_target, "target", itf.COMMAND_QUEUE_QOS, False),
                (TargetVisibility, itf.LANDING_TARGET_VISIBLE, self._on_visible, "visible",
                 itf.COMMAND_QUEUE_QOS, False)):
            # raw: the 400 Hz odometry as its bytes, read without a message object (ros/cdr.py)
            sub = self.create_subscription(msg_type, topic, guarded(callback, self.log, name), qos, raw=raw)
            self._subs.append(sub)
            self._topics[name] = sub.topic_name
        self._setpoint_pub = self.create_lifecycle_publisher(PoseStamped, itf.SETPOINT_ATT_ALT,
                                                             itf.COMMAND_QOS)
        # Wall clock: a timer at rate_hz. Sim time: the step runs in a /clock callback of our own,
        # on the first update at or after each multiple of dt (see _on_clock). Not a timer: its
        # event is queued only once the time source has taken the update, after whatever the
        # simulator published since, so what a step had seen depended on the processes' speed;
        # the /clock callback comes in order, before the messages of the step it opens.
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._dt_ns = round(1e9 * self.params.dt_s)
        self._last_tick = None
        self._last_step_clock_ns: int | None = None  # the clock that opened the last step
        self._last_setpoint = None  # that step's setpoint (None: it had none)
        self._step_was_empty = False  # that step had no vehicle state: nothing changed, none published
        if self._sim_time:
            on_clock = guarded(self._on_clock, self.log, "step")
            self._subs.append(self.create_subscription(Clock, itf.CLOCK, on_clock, itf.SENSOR_QOS))
            self._active_timers = []
        else:
            on_timer = guarded(self._on_timer, self.log, "step")
            self._active_timers = [self.create_timer(self.params.dt_s, on_timer, autostart=False)]
        self._lifecycle = "inactive"
        self.get_logger().info(f"configured: mode {self.params.schedule_mode}, {self.params.rate_hz:g} Hz")
        self._publish_state()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self._active = True
        self._lifecycle = "active"
        for timer in self._active_timers:
            timer.reset()
        self._publish_state()
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        for timer in self._active_timers:
            timer.cancel()
        self._deferred.clear()
        self.planner.reset()
        self.planner.reason = "deactivated"
        # A copy of the last step's clock must not send a setpoint from before the reset.
        self._last_step_clock_ns, self._last_setpoint, self._step_was_empty = None, None, False
        self._active = False
        self._lifecycle = "inactive"
        self._publish_state()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        self._publish_state()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _release(self) -> None:
        for timer in self._active_timers:
            self.destroy_timer(timer)
        for sub in self._subs:
            self.destroy_subscription(sub)
        if self._setpoint_pub is not None:
            self.destroy_lifecycle_publisher(self._setpoint_pub)
        self._active_timers, self._subs, self._setpoint_pub, self._topics = [], [], None, {}
        self.planner = None
        self._lifecycle = "unconfigured"

    # ----------------------------------------------------------------- inputs
    def _now_ns(self) -> int:
        """The node clock; on sim time the newest /clock of our own subscription (the time source
        may take the same update after our callback ran)."""
        if self._sim_time and self._clock_ns is not None:
            return max(self._clock_ns, self.get_clock().now().nanoseconds)
        return self.get_clock().now().nanoseconds

    def _now_s(self) -> float:
        return self._now_ns() * 1e-9

    def _reject(self, reason: str, detail: str = "", error: bool = False, publish: bool = True) -> None:
        if reason in QUIET_REASONS:
            if self.log.counts[reason] == 0:
                self.get_logger().info(f"{detail}: counted in {itf.PLANNER_STATE}, not warned")
            self.log.counts[reason] += 1
            return
        self.log.reject(reason, detail, error)
        if publish:
            self._state_changed()

    def _feed(self, update: str, convert, msg, kind: str) -> None:
        """convert(msg) -> the stamp against the node clock (every stamped input: stale or in the
        future) -> the planner; a rejection at any stage is counted by its reason."""
        if self.planner is None:
            return
        try:
            item = convert(msg)
            self.planner.check_age(kind, item.t_s, self._now_s())
            getattr(self.planner, update)(item)
        except InputRejected as err:
            self._reject(err.reason, str(err))

    def _on_odom(self, msg: Odometry | bytes) -> None:
        self._feed("update_vehicle", lambda m: conv.vehicle_from_odom(m, self.envelope, self.frames), msg,
                   "odom")

    def _on_range(self, msg: Range) -> None:
        self._feed("update_range", conv.range_from_msg, msg, "range")

    def _on_gps(self, msg: PointStamped) -> None:
        self._feed("update_gps", lambda m: conv.gps_from_msg(m, self.envelope, self.frames), msg, "gps")

    # The tracker's answers are taken at the start of the next step, in the order they came: the
    # planner places a target estimate with the odometry at its stamp, and times a visibility with the
    # newest odometry, so taken on arrival they depended on whether the simulator's odometry or
    # the tracker's answer to it came first; at the step, every odometry published before it is in.
    def _on_target(self, msg: Odometry) -> None:
        self._defer("target", lambda: self._feed(
            "update_target", lambda m: conv.target_from_odom(m, self.envelope, self.frames), msg, "target"))

    def _on_visible(self, msg: TargetVisibility) -> None:
        self._defer("visible", lambda: self._take_visible(msg))

    def _defer(self, name: str, take) -> None:
        take = guarded(take, self.log, name)  # one that fails is counted, the step still runs
        if self._active and len(self._deferred) < MAX_DEFERRED_INPUTS:
            self._deferred.append((name, take))
            return
        self._take_deferred()  # no step for a long while: the older ones first, then this one
        take()

    def _take_deferred(self) -> None:
        # The tracker publishes a frame's estimate before its visibility (the simulator's barrier,
        # so it goes last); the planner takes the visibility first, as the tracker means it:
        # an estimate of a frame that saw the beacon again must not be judged blind.
        queue = self._deferred
        while queue:
            name, take = queue.popleft()
            if name == "target" and queue and queue[0][0] == "visible":
                queue.popleft()[1]()
            take()

    def _take_visible(self, msg: TargetVisibility) -> None:
        # The stamp (the image it answers) is checked as every input's is; the flag is timed with
        # the newest vehicle state, when the answer is taken, as the in-process loop times it
        # (not the node clock, which would put it where the scheduler happened to run us).
        if self.planner is None:
            return
        try:
            stamp_s = conv.stamp_s(msg, "visible")
            self.planner.check_age("visible", stamp_s, self._now_s())
        except InputRejected as err:
            self._reject(err.reason, str(err))
            return
        if self._visible_stamp_s is not None and stamp_s < self._visible_stamp_s:
            self._reject("visible_out_of_order", f"visibility of an image stamped {stamp_s:.3f} s "
                                                 f"after one of {self._visible_stamp_s:.3f} s")
            return
        self._visible_stamp_s = stamp_s
        t_s = self.planner.inputs.newest_vehicle_t_s
        self.planner.update_visibility(self._now_s() if t_s is None else t_s, bool(msg.visible))

    # ------------------------------------------------------------------- step
    def _on_timer(self) -> None:
        if self._active and self.planner is not None:
            self._tick(self.get_clock().now())

    def _on_clock(self, msg: Clock) -> None:
        now = Time.from_msg(msg.clock, clock_type=ClockType.ROS_TIME)
        self._clock_ns = now.nanoseconds
        if not self._active or self.planner is None:
            return
        tick = now.nanoseconds // self._dt_ns
        if self._last_tick is None and (now.nanoseconds == 0 or now.nanoseconds % self._dt_ns):
            # The first step waits for the next multiple of dt: stepping at whatever clock
            # update came first after activation would publish a setpoint off the grid the
            # lockstep simulator waits on, and the controller might see it or not.
            self._last_tick = tick
            return
        if now.nanoseconds == self._last_step_clock_ns:
            # The clock of the last step again: the lockstep simulator resends it (and the newest
            # odometry) when it has no setpoint for that step. Its setpoint again if it had one
            # (that may be what was lost), else the step again (it had no vehicle state yet).
            if self._last_setpoint is not None:
                self._setpoint_pub.publish(self._last_setpoint)
            elif self._step_was_empty:  # the core returned before changing anything
                self._tick(now)
            return
        if self._last_tick is not None and tick <= self._last_tick:
            return
        self._last_tick = tick
        self._last_step_clock_ns = now.nanoseconds
        self._tick(now)

    def _tick(self, now: Time) -> None:
        self._take_deferred()
        self._last_setpoint, self._step_was_empty = None, False
        self._step(now)
        # The periodic state from the step, not a timer of its own: two timers due at one sim
        # instant run in either order, so the state would say the phase before or after the step.
        if self._state_schedule.due(now.nanoseconds, self._state_dirty):
            self._publish_state()

    def _step(self, now) -> None:
        result = self.planner.step(now.nanoseconds * 1e-9)
        if result.fault:
            self._reject(result.fault, result.reason, error=True)
        if result.changed:
            self.get_logger().info(f"{result.phase.value} (attempt {result.attempt}): {result.reason}")
            self._publish_state()
        if result.setpoint is None:
            # Expected while odometry is missing: counted and summarised, not a state change.
            # (A fault's hold that came out non-finite is none too, but the step changed things.)
            self._step_was_empty = not result.changed and not result.fault
            self._reject("no_setpoint", result.no_output_reason, publish=False)
            return
        msg = conv.setpoint_to_pose(result.setpoint, now.to_msg(), self.frames)
        why = conv.setpoint_violation(msg, self.envelope, self.params.tilt_max_deg)
        if why is not None:  # the last line of defence: the controller then holds
            self._reject("setpoint_implausible", f"{why}: not published", error=True)
            return
        self._setpoint_pub.publish(msg)
        self._last_setpoint = msg

    def _after_parameter_change(self, params) -> None:
        self._configure_error = ""
        self._publish_state()

    def _startup_error_text(self) -> str:
        err = self.parameters.startup_error
        return "" if err is None else f"start-up parameters invalid, configure will fail: {err}"

    def _state_changed(self) -> None:
        """The counts changed: publish the state now, or at the next state tick if one just went."""
        if self._state_schedule.due(self._now_ns(), changed=True):
            self._publish_state()
        else:
            self._state_dirty = True

    def _on_state_timer(self) -> None:
        if self._state_dirty and not self._active:  # while active, the step publishes it
            self._publish_state()

    def _health(self):
        pl, rejected = self.planner, self.log.as_dict()
        recent = self._rejected_delta.update(rejected)
        if pl is None:
            error = self._configure_error or self._startup_error_text()
            return planner_health(self._lifecycle, error, None, 0, "", None, self._now_s(), {}, {}, {},
                                  self._service_change_state.service_name, rejected, recent)
        p = pl.params
        limits = {"odom": p.odom_timeout_s, "range": p.range_timeout_s, "gps": p.gps_timeout_s,
                  "target": p.target_stale_s}
        return planner_health(self._lifecycle, "", pl.phase, pl.attempt, pl.reason, p.rate_hz, self._now_s(),
                              pl.inputs.newest_stamps(), limits, self._topics,
                              self._service_change_state.service_name, rejected, recent)

    def _publish_state(self) -> None:
        pl = self.planner
        rejected = self.log.as_dict()
        if pl is None:  # unconfigured: the lifecycle state, and why configure failed (or will)
            error = self._configure_error or self._startup_error_text()
            data = conv.state_json(None, 0, error or "unconfigured", self._now_s(), None, self._lifecycle,
                                   error, rejected)
        else:
            data = conv.state_json(pl.phase, pl.attempt, pl.reason, self._now_s(), self.params.schedule_mode,
                                   self._lifecycle, rejected=rejected, reacquired=pl.reacquired)
        self._state_pub.publish(String(data=data))
        self._state_schedule.sent(self._now_ns())
        self._state_dirty = False

    # --------------------------------------------------------------- services
    def _refusal(self) -> str | None:
        if not self._active:
            state = "unconfigured" if self.planner is None else "inactive"
            return (f"refused: landing_planner is {state}; configure and activate it first "
                    "(lifecycle service /landing_planner/change_state)")
        return None

    def _on_start(self, request, response):
        return self._request(response, lambda pl: pl.request_start(self._now_s()))

    def _on_abort(self, request, response):
        return self._request(response, lambda pl: pl.request_abort(self._now_s()))

    def _request(self, response, call):
        refusal = self._refusal()
        if refusal is not None:
            response.success, response.message = False, refusal
        else:
            response.success, response.message = call(self.planner)
            if response.success:
                self._publish_state()
        if response.success:
            self.get_logger().info(response.message)
        else:
            self.get_logger().warning(response.message)
        return response


def _spin(node: LandingPlannerNode) -> int:
    if node.get_parameter("autostart").value:
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:  # the reason is logged
            node.destroy_node()
            rclpy.try_shutdown()
            return 1
        node.trigger_activate()
    return spin_until_shutdown(node)


def main(args=None) -> int:
    return run_node(LandingPlannerNode, NODE_NAME, args, spin=_spin)


if __name__ == "__main__":
    sys.exit(main())
