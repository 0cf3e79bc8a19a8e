"""Parameters of the bridge: one frozen dataclass, validated on construction."""

from __future__ import annotations

from dataclasses import dataclass

from dob_controller.core.model import VehicleParams
from dob_controller.core.validation import (
    ParameterError,
    require_in_range,
    require_non_negative,
    require_positive,
)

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
    # Rates asked of the FCU (MAV_CMD_SET_MESSAGE_INTERVAL) on connection; 0 leaves its own.
    stream_rate_attitude_hz: float = 100.0  # ATTITUDE_QUATERNION
    stream_rate_position_hz: float = 50.0  # LOCAL_POSITION_NED
    stream_rate_imu_hz: float = 100.0  # HIGHRES_IMU
    stream_rate_range_hz: float = 20.0  # DISTANCE_SENSOR
    # Setpoints.
    setpoint_rate_hz: float = 50.0
    setpoint_timeout_s: float = 0.2  # input older than this stops the stream
    thrust_mode: str = "auto"
    hover_thrust_n: float = VehicleParams().hover_thrust_n
    hover_throttle: float = 0.5  # FCU normalised thrust that hovers (MPC_THR_HOVER / MOT_THST_HOVER)
    climb_rate_gain_per_s: float = 1.0
    max_climb_rate_mps: float = 2.5  # = ArduCopter WPNAV_SPEED_UP (cm/s) / 100
    max_descent_rate_mps: float = 1.5  # = ArduCopter WPNAV_SPEED_DN (cm/s) / 100
    # Landing target.
    landing_target_frame: str = "auto"
    landing_target_max_age_s: float = 0.5  # older /landing_target/odom (header stamp) is dropped
    # Commands.
    command_ack_timeout_s: float = 2.0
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
                     "max_descent_rate_mps", "command_ack_timeout_s", "landing_target_max_age_s"):
            require_positive(name, getattr(self, name))
        for name in ("stream_rate_attitude_hz", "stream_rate_position_hz", "stream_rate_imu_hz",
                     "stream_rate_range_hz"):
            require_non_negative(name, getattr(self, name))
        require_in_range("hover_throttle", self.hover_throttle, 0.05, 0.95)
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
