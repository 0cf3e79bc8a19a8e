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
PlannerParams and refused with the reason. While configured, gains, limits and
thresholds apply at the next step (the mission state is kept), except what a
phase fixes when it is entered (the fallback spot, the abort altitude) and the
prediction horizon of a target estimate already received; rate_hz and
schedule_mode change only while unconfigured; autostart is read-only.
"""

from __future__ import annotations

import sys
from collections import Counter

import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry
from precland_common.core.params import Doc, ParamSpec
from precland_common.core.validation import ParameterError
from precland_common.ros import interfaces as itf
from precland_common.ros.node_main import run_node, spin_until_shutdown
from precland_common.ros.params import NodeParameters
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import Range
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from landing_planner import conversions as conv
from landing_planner.core.params import PlannerParams, make_params, parameter_specs
from landing_planner.core.planner import LandingPlanner
from landing_planner.core.types import InputRejected

NODE_NAME = "landing_planner"
WARN_THROTTLE_S = 2.0
AUTOSTART = ParamSpec("autostart", False,
                      Doc("configure and activate at start-up (exit 1 if configure fails)", read_only=True))
# Read once at start-up: declared read-only, and a bad value stops the node (it cannot be fixed
# later), unlike the planner's own parameters, whose errors are reported by configure.
PLANNER_FIELDS = frozenset(PlannerParams.__dataclass_fields__)


def build_params(values: dict) -> PlannerParams:
    return make_params({k: v for k, v in values.items() if k in PLANNER_FIELDS})


class LandingPlannerNode(LifecycleNode):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._specs = {s.name: s for s in parameter_specs()}
        # Start-up errors are deferred (the node comes up unconfigured and configure reports them),
        # except autostart's, which raise ParameterError (run_node: exit 2).
        self.parameters = NodeParameters(self, [*self._specs.values(), AUTOSTART], build_params,
                                         apply=self._apply, refuse=self._refuse_change,
                                         defer_errors=True, static_read_only=False)
        self.params: PlannerParams | None = None
        self.planner: LandingPlanner | None = None
        self.rejected: Counter = Counter()
        self._active = False
        self._lifecycle = "unconfigured"
        self._configure_error = ""
        self._subs = []
        self._timers = []
        self._setpoint_pub = None
        # A plain publisher (not a lifecycle one): the state, and why configure failed, must be
        # visible while unconfigured too.
        self._state_pub = self.create_publisher(String, itf.PLANNER_STATE, itf.STATE_QOS)
        self.create_service(Trigger, itf.START_LANDING_SRV, self._on_start)
        self.create_service(Trigger, itf.ABORT_SRV, self._on_abort)
        if self.parameters.startup_error is not None:  # say it now, not only at the first configure
            self.get_logger().error(f"{self._startup_error_text()}")
        # After an accepted change the last configure's error is out of date: the state shows
        # what is wrong now (a remaining start-up error, or nothing) at once.
        self.add_post_set_parameters_callback(self._after_parameter_change)
        self._publish_state()

    # ------------------------------------------------------------- parameters
    def _refuse_change(self, names: set) -> str | None:
        if self.planner is None:
            return None  # unconfigured: anything valid, used at the next configure
        static = sorted(n for n in names if n in self._specs and not self._specs[n].doc.runtime)
        if static:
            return (f"{', '.join(static)}: changes only while unconfigured "
                    "(deactivate and clean up the lifecycle node first)")
        return None

    def _apply(self, params: PlannerParams, changed: set) -> None:
        """While configured: the next planner step uses the new values; the mission is kept."""
        if self.planner is not None:
            self.planner.set_params(params)
            self.params = params

    # -------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.params = self.parameters.build_current()
        except ParameterError as err:
            self._configure_error = f"configure failed: {err}"
            self.get_logger().error(self._configure_error)
            self._publish_state()
            return TransitionCallbackReturn.FAILURE
        self._configure_error = ""
        self.planner = LandingPlanner(self.params)
        self.rejected.clear()
        self._subs = [
            self.create_subscription(Odometry, itf.QUAD_ODOM, self._on_odom, itf.SENSOR_QOS),
            self.create_subscription(Range, itf.QUAD_RANGE, self._on_range, itf.SENSOR_QOS),
            self.create_subscription(PointStamped, itf.ROVER_GPS, self._on_gps, itf.SENSOR_QOS),
            self.create_subscription(Odometry, itf.LANDING_TARGET_ODOM, self._on_target, itf.COMMAND_QOS),
            self.create_subscription(Bool, itf.LANDING_TARGET_VISIBLE, self._on_visible, itf.COMMAND_QOS),
        ]
        self._setpoint_pub = self.create_lifecycle_publisher(PoseStamped, itf.SETPOINT_ATT_ALT,
                                                             itf.COMMAND_QOS)
        # Wall clock: a timer at rate_hz. Sim time: a timer 10x faster that steps on the first
        # /clock update at or after each multiple of dt (see _on_timer): a plain timer's phase
        # is wherever the clock was at activation, and lockstep waits for a setpoint at exactly
        # the multiples of dt.
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._dt_ns = round(1e9 * self.params.dt_s)
        self._last_tick = None
        period_s = self.params.dt_s / 10.0 if self._sim_time else self.params.dt_s
        self._timers = [self.create_timer(period_s, self._on_timer, autostart=False),
                        self.create_timer(1.0, self._publish_state, autostart=False)]
        self._lifecycle = "inactive"
        self.get_logger().info(f"configured: mode {self.params.schedule_mode}, {self.params.rate_hz:g} Hz")
        self._publish_state()
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        result = super().on_activate(state)
        self._active = True
        self._lifecycle = "active"
        for timer in self._timers:
            timer.reset()
        self._publish_state()
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        for timer in self._timers:
            timer.cancel()
        self.planner.reset()
        self.planner.reason = "deactivated"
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
        for timer in self._timers:
            self.destroy_timer(timer)
        for sub in self._subs:
            self.destroy_subscription(sub)
        if self._setpoint_pub is not None:
            self.destroy_lifecycle_publisher(self._setpoint_pub)
        self._timers, self._subs, self._setpoint_pub = [], [], None
        self.planner = None
        self._lifecycle = "unconfigured"

    # ----------------------------------------------------------------- inputs
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _reject(self, err: InputRejected) -> None:
        self.rejected[err.reason] += 1
        self.get_logger().warning(f"rejected input ({err.reason}, {self.rejected[err.reason]} so far): {err}",
                                  throttle_duration_sec=WARN_THROTTLE_S)

    def _feed(self, update: str, convert, msg, kind: str) -> None:
        if self.planner is None:
            return
        try:
            item = convert(msg)
            self.planner.check_age(kind, item.t_s, self._now_s())
            getattr(self.planner, update)(item)
        except InputRejected as err:
            self._reject(err)

    def _on_odom(self, msg: Odometry) -> None:
        self._feed("update_vehicle", conv.vehicle_from_odom, msg, "odom")

    def _on_range(self, msg: Range) -> None:
        self._feed("update_range", conv.range_from_msg, msg, "range")

    def _on_gps(self, msg: PointStamped) -> None:
        self._feed("update_gps", conv.gps_from_msg, msg, "gps")

    def _on_target(self, msg: Odometry) -> None:
        self._feed("update_target", conv.target_from_odom, msg, "target")

    def _on_visible(self, msg: Bool) -> None:
        if self.planner is not None:
            self.planner.update_visibility(self._now_s(), msg.data)

    # ------------------------------------------------------------------- step
    def _on_timer(self) -> None:
        if not self._active or self.planner is None:
            return
        now = self.get_clock().now()
        if self._sim_time:
            tick = now.nanoseconds // self._dt_ns
            if self._last_tick is not None and tick <= self._last_tick:
                return
            self._last_tick = tick
        self._step(now)

    def _step(self, now) -> None:
        result = self.planner.step(now.nanoseconds * 1e-9)
        if result.changed:
            self.get_logger().info(f"{result.phase.value} (attempt {result.attempt}): {result.reason}")
            self._publish_state()
        if result.setpoint is None:
            self.rejected["no_setpoint"] += 1
            self.get_logger().warning(f"no setpoint published: {result.no_output_reason}",
                                      throttle_duration_sec=WARN_THROTTLE_S)
            return
        self._setpoint_pub.publish(conv.setpoint_to_pose(result.setpoint, now.to_msg()))

    def _after_parameter_change(self, params) -> None:
        self._configure_error = ""
        self._publish_state()

    def _startup_error_text(self) -> str:
        err = self.parameters.startup_error
        return "" if err is None else f"start-up parameters invalid, configure will fail: {err}"

    def _publish_state(self) -> None:
        pl = self.planner
        if pl is None:  # unconfigured: the lifecycle state, and why configure failed (or will)
            error = self._configure_error or self._startup_error_text()
            data = conv.state_json(None, 0, error or "unconfigured", self._now_s(), None, self._lifecycle,
                                   error)
        else:
            data = conv.state_json(pl.phase, pl.attempt, pl.reason, self._now_s(), self.params.schedule_mode,
                                   self._lifecycle)
        self._state_pub.publish(String(data=data))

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
