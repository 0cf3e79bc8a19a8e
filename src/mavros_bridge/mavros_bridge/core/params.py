"""Parameters of the bridge: one frozen dataclass, validated on construction, and its documentation.

Link, identity, signing, stream rates, the thrust mode and the time-sync bounds
are read-only after start-up; the setpoint-stream tuning (hover throttle,
climb-rate limits, timeouts), the landing-target settings, the mode names and
the plausibility bounds (``envelope.*``, ``max_thrust_n``, ``telemetry_max_*``)
may change while connected (no reconnect, the stream keeps its inputs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from precland_common.core.envelope import ENVELOPE_DOCS, Envelope
from precland_common.core.frames import normalized_prefix
from precland_common.core.params import Doc, ParamSpec, build_dataclass, specs
from precland_common.core.validation import (
    ParameterError,
    require_in_range,
    require_non_negative,
    require_positive,
)
from precland_common.core.vehicle import VehicleParams

from mavros_bridge.core.commands import FAILSAFE_ACTIONS

THRUST_MODES = ("auto", "normalized", "climb_rate")
LANDING_TARGET_FRAMES = ("auto", "body_frd", "local_ned")
CONNECTION_PREFIXES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:", "serial:", "/dev/")


@dataclass(frozen=True)
class BridgeParams:
    """Every tunable of the bridge; see the README parameter table for meanings."""

    # Link.
    connection_url: str = "udpin:0.0.0.0:14540"
    serial_baud: int = 921600
    system_id: int = 1  # ours; same system as the FCU, component below
    component_id: int = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
    target_system_id: int = 0  # 0: lock on to the first autopilot heartbeat
    target_component_id: int = 1  # MAV_COMP_ID_AUTOPILOT1
    heartbeat_rate_hz: float = 1.0
    link_timeout_s: float = 3.0  # no FCU heartbeat for this long -> link lost
    poll_rate_hz: float = 50.0  # fallback drain + watchdog; bytes are handled on arrival
    # Signing (MAVLink 2).
    signing_key_file: str = ""  # empty: signing off
    signing_link_id: int = 0
    signing_accept_unsigned: bool = False
    # Telemetry.
    telemetry_timeout_s: float = 0.5  # position older than this (FCU time) -> no odom
    range_field_of_view_rad: float = 0.05  # used when DISTANCE_SENSOR has no horizontal_fov
    range_noise_std_m: float = 0.02  # the rangefinder's 1-sigma noise: /quad/range variance = its square
    # This vehicle's frame ids ('<prefix>base_link', ...; precland_common.core.frames), outputs and checks.
    frame_prefix: str = ""
    # Plausibility of telemetry and inputs (beyond: a broken sensor, a unit error or an attack).
    envelope: Envelope = field(default_factory=Envelope)  # position, speed, rates, altitude, target
    telemetry_max_accel_mps2: float = 160.0  # each IMU axis; ~16 g, an accelerometer's range
    telemetry_max_range_m: float = 200.0  # a downward range reading beyond this is rejected
    # FCU time -> ROS time: one sample may move the offset by at most time_outlier_s; a step is
    # taken once consistent samples have shown it for time_step_confirm_s.
    time_outlier_s: float = 0.05
    time_step_confirm_s: float = 1.0
    # Rates asked of the FCU (MAV_CMD_SET_MESSAGE_INTERVAL) on connection; 0 leaves its own.
    stream_rate_attitude_hz: float = 100.0  # ATTITUDE_QUATERNION
    stream_rate_position_hz: float = 50.0  # LOCAL_POSITION_NED
    stream_rate_imu_hz: float = 100.0  # HIGHRES_IMU
    stream_rate_range_hz: float = 20.0  # DISTANCE_SENSOR
    # Stream management: a refused or unanswered request is repeated after a back-off doubling
    # from stream_retry_initial_s to stream_retry_max_s; a stream silent for
    # stream_silence_periods periods (at least stream_silence_min_s) is requested again.
    stream_retry_initial_s: float = 1.0
    stream_retry_max_s: float = 10.0
    stream_silence_periods: float = 5.0
    stream_silence_min_s: float = 1.0
    # Setpoints.
    setpoint_rate_hz: float = 50.0
    setpoint_timeout_s: float = 0.2  # input older than this stops the stream
    thrust_mode: str = "auto"
    hover_thrust_n: float = VehicleParams().hover_thrust_n
    hover_throttle: float = 0.5  # FCU normalised thrust that hovers (MPC_THR_HOVER / MOT_THST_HOVER)
    climb_rate_gain_per_s: float = 1.0
    max_climb_rate_mps: float = 2.5  # = ArduCopter WPNAV_SPEED_UP (cm/s) / 100
    max_descent_rate_mps: float = 1.5  # = ArduCopter WPNAV_SPEED_DN (cm/s) / 100
    max_thrust_n: float = 4.0 * VehicleParams().motor_force_max_n  # u1 beyond the motors: rejected
    # Stale input while the FCU flies our setpoints: level + zero climb for failsafe_level_s and
    # the failsafe_action's mode (hold: BRAKE / AUTO.LOITER, land, level: no mode, none: just stop).
    failsafe_action: str = "hold"
    failsafe_level_s: float = 1.0
    # Landing target.
    landing_target_frame: str = "auto"
    landing_target_max_age_s: float = 0.5  # older /landing_target/odom (header stamp) is dropped
    # Commands.
    command_ack_timeout_s: float = 2.0
    command_reason_wait_s: float = 0.5  # after a refusal, wait this long for the FCU's STATUSTEXT
    offboard_mode: str = ""  # empty: OFFBOARD (PX4) / GUIDED_NOGPS (ArduCopter)
    land_mode: str = ""  # empty: PRECLAND (PX4) / LAND (ArduCopter)
    hold_mode: str = ""  # empty: LOITER (PX4) / BRAKE (ArduCopter)

    def __post_init__(self):
        url = self.connection_url
        if not isinstance(url, str) or not url.startswith(CONNECTION_PREFIXES):
            raise ParameterError(
                "connection_url",
                f"must start with one of {CONNECTION_PREFIXES}, got {self.connection_url!r}")
        if self.connection_url.startswith(("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")):
            _, _, port = self.connection_url.rpartition(":")
            if not port.isdigit() or not 0 < int(port) < 65536:
                raise ParameterError("connection_url", f"needs host:port, got {self.connection_url!r}")
        require_positive("serial_baud", self.serial_baud)
        for name in ("system_id", "component_id", "target_component_id"):
            require_in_range(name, getattr(self, name), 1, 255)
        require_in_range("target_system_id", self.target_system_id, 0, 255)
        require_in_range("signing_link_id", self.signing_link_id, 0, 255)
        for name in ("heartbeat_rate_hz", "link_timeout_s", "poll_rate_hz", "telemetry_timeout_s",
                     "range_field_of_view_rad", "setpoint_rate_hz", "setpoint_timeout_s",
                     "hover_thrust_n", "climb_rate_gain_per_s", "max_climb_rate_mps",
                     "max_descent_rate_mps", "command_ack_timeout_s", "landing_target_max_age_s",
                     "telemetry_max_accel_mps2", "telemetry_max_range_m", "time_outlier_s",
                     "time_step_confirm_s", "stream_retry_initial_s", "stream_retry_max_s",
                     "stream_silence_periods", "stream_silence_min_s"):
            require_positive(name, getattr(self, name))
        if not self.max_thrust_n > self.hover_thrust_n:  # also refuses NaN
            raise ParameterError("max_thrust_n", f"must be above hover_thrust_n ({self.hover_thrust_n:g} N), "
                                                 f"got {self.max_thrust_n!r}")
        for name in ("stream_rate_attitude_hz", "stream_rate_position_hz", "stream_rate_imu_hz",
                     "stream_rate_range_hz"):
            require_non_negative(name, getattr(self, name))
        require_in_range("hover_throttle", self.hover_throttle, 0.05, 0.95)
        if not self.stream_retry_max_s >= self.stream_retry_initial_s:
            raise ParameterError("stream_retry_max_s", f"must be >= stream_retry_initial_s "
                                 f"({self.stream_retry_initial_s:g} s), got {self.stream_retry_max_s!r}")
        require_non_negative("failsafe_level_s", self.failsafe_level_s)
        require_non_negative("range_noise_std_m", self.range_noise_std_m)
        normalized_prefix(self.frame_prefix)  # ParameterError naming frame_prefix
        require_non_negative("command_reason_wait_s", self.command_reason_wait_s)
        if self.failsafe_action not in FAILSAFE_ACTIONS:
            raise ParameterError("failsafe_action",
                                 f"must be one of {FAILSAFE_ACTIONS}, got {self.failsafe_action!r}")
        if self.thrust_mode not in THRUST_MODES:
            raise ParameterError("thrust_mode", f"must be one of {THRUST_MODES}, got {self.thrust_mode!r}")
        if self.landing_target_frame not in LANDING_TARGET_FRAMES:
            raise ParameterError(
                "landing_target_frame",
                f"must be one of {LANDING_TARGET_FRAMES}, got {self.landing_target_frame!r}")
        if self.link_timeout_s * self.heartbeat_rate_hz < 1.0:
            raise ParameterError("link_timeout_s", "must cover at least one heartbeat period")
        if self.setpoint_timeout_s * self.setpoint_rate_hz < 1.0:
            raise ParameterError("setpoint_timeout_s", "must cover at least one setpoint period")


DOCS = {
    "connection_url": Doc("udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or "
                          "serial:DEVICE[:BAUD]"),
    "serial_baud": Doc("serial baud rate when connection_url has none", low=1, unit="bit/s"),
    "system_id": Doc("our MAVLink system id", low=1, high=255, unit="-"),
    "component_id": Doc("our MAVLink component id (191 = onboard computer)", low=1, high=255, unit="-"),
    "target_system_id": Doc("FCU system id; 0 = lock on to the first autopilot heartbeat",
                            low=0, high=255, unit="-"),
    "target_component_id": Doc("FCU component id commands are sent to", low=1, high=255, unit="-"),
    "heartbeat_rate_hz": Doc("rate of our HEARTBEAT", low=0.0),
    "link_timeout_s": Doc("no FCU heartbeat for this long = link lost", low=0.0),
    "poll_rate_hz": Doc("fallback link drain and watchdog rate; bytes are handled on arrival", low=0.0),
    "signing_key_file": Doc("MAVLink 2 signing key file (64 hex digits, 32 bytes or passphrase); "
                            "empty = off"),
    "signing_link_id": Doc("our signing link id", low=0, high=255, unit="-"),
    "signing_accept_unsigned": Doc("with signing on, still accept unsigned incoming messages"),
    "telemetry_timeout_s": Doc("max FCU-time gap between attitude and position for odometry", low=0.0),
    "range_field_of_view_rad": Doc("Range.field_of_view when DISTANCE_SENSOR gives none (or one "
                                   "outside (0, pi])", low=0.0),
    "range_noise_std_m": Doc("the rangefinder's 1-sigma range noise: /quad/range variance = its square "
                             "(0 = unknown, sensor_msgs/Range's convention)", low=0.0),
    "frame_prefix": Doc("prefix of this vehicle's frame ids ('uav1/': /quad/odom and /tf map -> "
                        "uav1/base_link, /tf map -> uav1/quad_enu, /quad/range in uav1/lidar_link, "
                        "/quad/wrench_cmd expected in uav1/base_link, /landing_target/odom in uav1/quad_enu; "
                        "map is shared); empty = the plain names"),
    **{f"envelope.{name}": doc for name, doc in ENVELOPE_DOCS.items()},
    "telemetry_max_accel_mps2": Doc("IMU specific force beyond this on any axis is rejected", low=0.0,
                                    runtime=True),
    "telemetry_max_range_m": Doc("DISTANCE_SENSOR readings beyond this are rejected", low=0.0, runtime=True),
    "time_outlier_s": Doc("one FCU timestamp may move the FCU-to-ROS offset by at most this; further "
                          "ahead is refused", low=0.0),
    "time_step_confirm_s": Doc("an FCU clock step is taken after consistent samples for this long",
                               low=0.0),
    "stream_rate_attitude_hz": Doc("ATTITUDE_QUATERNION rate requested from the FCU, 0 = leave", low=0.0),
    "stream_rate_position_hz": Doc("LOCAL_POSITION_NED rate requested from the FCU, 0 = leave", low=0.0),
    "stream_rate_imu_hz": Doc("HIGHRES_IMU rate requested from the FCU, 0 = leave", low=0.0),
    "stream_rate_range_hz": Doc("DISTANCE_SENSOR rate requested from the FCU, 0 = leave", low=0.0),
    "stream_retry_initial_s": Doc("first back-off before a refused or unanswered stream request is "
                                  "repeated (doubles each time)", low=0.0),
    "stream_retry_max_s": Doc("longest back-off between stream requests", low=0.0),
    "stream_silence_periods": Doc("a stream silent for this many periods is requested again", low=0.0,
                                  unit="-"),
    "stream_silence_min_s": Doc("a stream is never called silent sooner than this", low=0.0),
    "setpoint_rate_hz": Doc("SET_ATTITUDE_TARGET stream rate", low=0.0),
    "setpoint_timeout_s": Doc("an input older than this stops the setpoint stream", low=0.0, runtime=True),
    "thrust_mode": Doc("auto | normalized | climb_rate: meaning of SET_ATTITUDE_TARGET.thrust",
                       choices=THRUST_MODES),
    "hover_thrust_n": Doc("controller thrust u1 that hovers", low=0.0, runtime=True),
    "hover_throttle": Doc("FCU normalised thrust that hovers (MPC_THR_HOVER / MOT_THST_HOVER)",
                          low=0.05, high=0.95, unit="-", runtime=True),
    "climb_rate_gain_per_s": Doc("climb_rate mode: climb rate per metre of altitude error",
                                 low=0.0, runtime=True),
    "max_climb_rate_mps": Doc("climb_rate mode: ArduCopter WPNAV_SPEED_UP / 100", low=0.0, runtime=True),
    "max_descent_rate_mps": Doc("climb_rate mode: ArduCopter WPNAV_SPEED_DN / 100", low=0.0, runtime=True),
    "max_thrust_n": Doc("/quad/wrench_cmd force.z beyond this (the motors' maximum) is rejected",
                        low=0.0, runtime=True),
    "failsafe_action": Doc("stale input while the FCU flies our setpoints: hold (BRAKE / AUTO.LOITER), "
                           "land (land_mode), level (level setpoint only) or none (stop the stream)",
                           choices=FAILSAFE_ACTIONS, runtime=True),
    "failsafe_level_s": Doc("stream a level attitude with zero climb for up to this long on stale input "
                            "(ends early when the FCU leaves the setpoint mode)", low=0.0, runtime=True),
    "landing_target_frame": Doc("auto | body_frd (ArduPilot) | local_ned (PX4) for LANDING_TARGET",
                                choices=LANDING_TARGET_FRAMES, runtime=True),
    "landing_target_max_age_s": Doc("/landing_target/odom older than this is dropped", low=0.0, runtime=True),
    "command_ack_timeout_s": Doc("wait this long for COMMAND_ACK", low=0.0, runtime=True),
    "command_reason_wait_s": Doc("after a refused command, wait up to this long for the FCU's STATUSTEXT "
                                 "giving the reason", low=0.0, runtime=True),
    "offboard_mode": Doc("mode of ~/set_mode/offboard; empty = OFFBOARD (PX4) / GUIDED_NOGPS (ArduCopter)",
                         runtime=True),
    "land_mode": Doc("mode of ~/set_mode/land; empty = PRECLAND (PX4) / LAND (ArduCopter)", runtime=True),
    "hold_mode": Doc("mode of ~/set_mode/hold; empty = LOITER (PX4) / BRAKE (ArduCopter)", runtime=True),
}


def parameter_specs() -> list[ParamSpec]:
    """Every BridgeParams field as a ROS parameter of mavros_bridge_node."""
    return specs(BridgeParams(), DOCS)


def build(values: dict) -> BridgeParams:
    """BridgeParams from flat ROS values; ParameterError names the parameter."""
    return build_dataclass(BridgeParams, values, "")
