"""dob_controller_node: altitude/attitude control at the state rate.

One control step per accepted /quad/odom message (400 Hz from the simulator
or the bridge), output stamped with that state's stamp, so a lockstep
simulator gets exactly one command per step. Steps closer together than
1 / rate_hz are skipped. No algorithm lives here: see dob_controller.core.

Safety behaviour (README, "dob_controller: bad input"):
* before the first valid setpoint: zero wrench (motors idle);
* setpoint older than setpoint_timeout_s: hold level attitude, the last
  yaw and the last altitude setpoint (hover), warn;
* state rejected (NaN/inf, wrong frame, non-unit quaternion, older than
  state_timeout_s): no output for it, counted;
* no state for state_timeout_s (steady clock): stop commanding (nothing is
  published until a valid state returns; the simulator or the flight
  controller's own failsafe takes over), say so.
"""

from __future__ import annotations

import json
import math
import sys

import rclpy
import rclpy.exceptions
from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.time import Time
from std_msgs.msg import String

from dob_controller import conversions, interfaces
from dob_controller.core.dob import DobGains
from dob_controller.core.model import VehicleParams
from dob_controller.core.pid import PidGains
from dob_controller.core.reference_filter import ReferenceFilterParams
from dob_controller.core.supervisor import HOLD, IDLE, TRACK
from dob_controller.core.validation import ParameterError
from dob_controller.node_main import spin_until_shutdown
from dob_controller.ros_params import declare_dataclass
from dob_controller.settings import TOP_LEVEL_DEFAULTS, build_supervisor

DOCS_VEHICLE = {
    "mass_kg": "vehicle mass m (kg), Table 2",
    "inertia_x_kgm2": "J_x (kg m^2), Table 2", "inertia_y_kgm2": "J_y (kg m^2), Table 2",
    "inertia_z_kgm2": "J_z (kg m^2), Table 2", "arm_length_m": "arm length L of eq. (1) (m)",
    "force_to_torque_m": "c_d of eq. (1): yaw torque per rotor force (m)",
    "motor_force_min_n": "lowest rotor force (N)", "motor_force_max_n": "highest rotor force (N)",
}
DOCS_DOB = {
    "lambda_per_s": "Lambda of eq. (13) per channel [z, roll, pitch, yaw] (1/s)",
    "k_per_s": "K of eq. (14) per channel (1/s)",
    "gamma_per_s": "observer gain Gamma of eq. (17)-(18) per channel (1/s); Gamma/rate_hz < 1",
    "normalisation": "per_channel (default) or vector: the e (e^T e + 1)^-1/2 term of eq. (13)",
    "attitude_model": "rigid_body (exact Euler-angle dynamics) or paper (eq. (3))",
    "actuator_lag_s": "rotor lag the observer models (s); 0 = the paper's observer",
}
DOCS_PID = {
    "angle_p_per_s": "outer P gain per channel (1/s)", "rate_p_per_s": "rate P gain per channel (1/s)",
    "rate_i_per_s2": "rate I gain per channel (1/s^2)", "rate_d": "rate D gain per channel (-)",
    "integrator_limit": "clamp of each I term (m/s^2 or rad/s^2)",
}
DOCS_REF = {"bandwidth_radps": "reference filter bandwidth w per channel (rad/s); lag 3/w"}
DOCS_TOP = {
    "controller": "dob (eq. (13)-(18)) or pid (cascaded baseline)",
    "rate_hz": "control rate (Hz); also the observer's integration step",
    "state_timeout_s": "state older than this (s) is stale: stop commanding",
    "setpoint_timeout_s": "setpoint older than this (s): hold level attitude and last altitude",
    "setpoint_max_tilt_deg": "setpoints tilted more than this are rejected (deg)",
}


class ConfigError(RuntimeError):
    pass


class DobControllerNode(Node):
    def __init__(self, **kwargs):
        super().__init__("dob_controller", **kwargs)
        self.counts = {"steps": 0, "rejected_state": 0, "rejected_setpoint": 0, "stale_state": 0,
                       "stale_setpoint_steps": 0, "skipped_rate": 0, "saturated_steps": 0}
        self._declare()
        try:
            self._configure(self._values())
        except ParameterError as exc:
            self.get_logger().error(f"refusing to start: {exc}")
            raise ConfigError(str(exc)) from None
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._pub_wrench = self.create_publisher(WrenchStamped, interfaces.WRENCH_CMD,
                                                 interfaces.COMMAND_QOS)
        self._pub_dist = self.create_publisher(AccelStamped, interfaces.DISTURBANCE_ESTIMATE,
                                               interfaces.COMMAND_QOS)
        self._pub_status = self.create_publisher(String, "/dob_controller/status", interfaces.STATE_QOS)
        self.create_subscription(Odometry, interfaces.QUAD_ODOM, self._on_state, interfaces.SENSOR_QOS)
        self.create_subscription(PoseStamped, interfaces.SETPOINT_ATT_ALT, self._on_setpoint,
                                 interfaces.COMMAND_QOS)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._watchdog, clock=self._steady)
        self.create_timer(1.0, self._publish_status, clock=self._steady)  # and on every change

        self._setpoint = None  # (xi_sp, stamp Time)
        self._last_step_stamp = None
        self._last_state_wall = None
        self._state_stale = False
        self._mode = IDLE
        self.get_logger().info(
            f"{self.params['controller']} controller at {self.params['rate_hz']:.0f} Hz, "
            f"state timeout {self.params['state_timeout_s']} s, "
            f"setpoint timeout {self.params['setpoint_timeout_s']} s")

    # -- parameters ---------------------------------------------------------------
    def _declare(self) -> None:
        for name, default in TOP_LEVEL_DEFAULTS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=DOCS_TOP[name]))
        declare_dataclass(self, "vehicle.", VehicleParams(), DOCS_VEHICLE)
        declare_dataclass(self, "dob.", DobGains(), DOCS_DOB, skip=("rate_hz",))
        declare_dataclass(self, "pid.", PidGains(), DOCS_PID, skip=("rate_hz",))
        declare_dataclass(self, "reference.", ReferenceFilterParams(), DOCS_REF, skip=("rate_hz",))

    def _values(self, overrides=None) -> dict:
        names = self.list_parameters([], 0).names
        values = {p.name: p.value for p in self.get_parameters(names)}
        values.update(overrides or {})
        return values

    def _configure(self, values: dict) -> None:
        """Build every core object from parameter values; raises ParameterError."""
        self.supervisor, self.vehicle = build_supervisor(values)
        self.params = values
        self._max_tilt_rad = math.radians(values["setpoint_max_tilt_deg"])

    def _on_set_parameters(self, params) -> SetParametersResult:
        overrides = {p.name: p.value for p in params}
        try:
            self._configure(self._values(overrides))
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.get_logger().info(f"parameters changed: {sorted(overrides)}; controller state reset")
        return SetParametersResult(successful=True)

    # -- inputs -------------------------------------------------------------------
    def _reject(self, counter: str, why: str) -> None:
        self.counts[counter] += 1
        self.get_logger().warning(f"{counter}: {why} ({self.counts[counter]} so far)",
                                  throttle_duration_sec=2.0)

    def _on_setpoint(self, msg: PoseStamped) -> None:
        try:
            xi_sp = conversions.setpoint_from_pose(msg, self._max_tilt_rad)
        except conversions.InvalidMessage as exc:
            self._reject("rejected_setpoint", str(exc))
            return
        self._setpoint = (xi_sp, Time.from_msg(msg.header.stamp))

    def _on_state(self, msg: Odometry) -> None:
        stamp = Time.from_msg(msg.header.stamp)
        try:
            state = conversions.state_from_odometry(msg)
        except conversions.InvalidMessage as exc:
            self._reject("rejected_state", str(exc))
            return
        age_s = (self.get_clock().now() - stamp).nanoseconds * 1e-9
        if age_s > self.params["state_timeout_s"]:
            self._reject("stale_state", f"state is {age_s:.3f} s old")
            return
        self._last_state_wall = self._steady.now()
        if self._state_stale:
            self._state_stale = False
            self.get_logger().info("state is back: commanding again")
            self._publish_status()
        if self._last_step_stamp is not None:
            dt_s = (stamp - self._last_step_stamp).nanoseconds * 1e-9
            if dt_s < 0.5 / self.params["rate_hz"]:
                self.counts["skipped_rate"] += 1
                return
        self._last_step_stamp = stamp
        self._step(state, stamp, msg.header.stamp)

    # -- control step -------------------------------------------------------------
    def _step(self, state, stamp: Time, stamp_msg) -> None:
        sp_xi, sp_t = (None, None) if self._setpoint is None else (
            self._setpoint[0], self._setpoint[1].nanoseconds * 1e-9)
        step = self.supervisor.step(state, stamp.nanoseconds * 1e-9, sp_xi, sp_t)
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
        self._pub_wrench.publish(conversions.wrench_message(stamp_msg, step.u))
        if step.output is not None:
            self._pub_dist.publish(conversions.disturbance_message(stamp_msg, step.disturbance_estimate))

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
        if self._last_state_wall is None or self._state_stale:
            return
        silent_s = (self._steady.now() - self._last_state_wall).nanoseconds * 1e-9
        if silent_s > self.params["state_timeout_s"]:
            self._state_stale = True
            self.counts["stale_state"] += 1
            self.get_logger().error(
                f"no valid state for {silent_s:.2f} s: stopped commanding until it returns")
            self._publish_status()

    def _publish_status(self) -> None:
        status = dict(self.counts, mode=self._mode, state_stale=self._state_stale,
                      controller=self.params["controller"])
        self._pub_status.publish(String(data=json.dumps(status)))


def main(args=None) -> int:
    rclpy.init(args=args)
    try:
        node = DobControllerNode()
    except ConfigError:  # already logged, naming the parameter
        rclpy.try_shutdown()
        return 2
    except rclpy.exceptions.InvalidParameterTypeException as exc:
        print(f"dob_controller: refusing to start: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    return spin_until_shutdown(node)


if __name__ == "__main__":
    sys.exit(main())
