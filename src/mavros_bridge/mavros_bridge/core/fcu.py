"""What the bridge knows about the flight controller: heartbeat, link state, modes, commands.

* :class:`FcuMonitor` locks on to the autopilot's heartbeat (type, autopilot,
  armed flag, mode name) and declares the link lost when no heartbeat from it
  arrived for ``link_timeout_s``; time is passed in, never read. Only the
  configured component (``target_component_id``) of the configured system
  (``target_system_id``, or with 0 the system of the first autopilot
  heartbeat, kept for good) is the FCU: a heartbeat from another component of
  the same system (a second autopilot, a companion, a spoofer) is ignored and
  counted, so it can neither take over nor blind the bridge.
* :func:`mode_command` gives the MAV_CMD_DO_SET_MODE parameters of a mode name
  for PX4 (main/sub mode) or ArduCopter (custom mode number).
* :class:`CommandTracker` pairs COMMAND_LONG requests with their COMMAND_ACK
  (or a timeout), so a service can report what the FCU answered.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

AUTOPILOT_NAMES = {
    mavlink.MAV_AUTOPILOT_PX4: "px4",
    mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ardupilot",
}
# Heartbeats from these are not the autopilot (GCS, our peers, gimbals...).
_NOT_AUTOPILOT_TYPES = {mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                        mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_ADSB, mavlink.MAV_TYPE_CAMERA}

# PX4 AUTO.PRECLAND (sub mode 9) is missing from pymavlink's px4_map.
_PX4_PRECLAND_SUB_MODE = 9
_PX4_AUTO_FLAGS = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_AUTO_ENABLED
                   | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED)

DEFAULT_MODES = {  # role -> {autopilot: mode name}
    "offboard": {"px4": "OFFBOARD", "ardupilot": "GUIDED_NOGPS"},
    "land": {"px4": "PRECLAND", "ardupilot": "LAND"},
    "hold": {"px4": "LOITER", "ardupilot": "BRAKE"},
}
# Modes in which the FCU flies SET_ATTITUDE_TARGET (elsewhere it ignores them).
SETPOINT_MODES = {"px4": {"OFFBOARD"}, "ardupilot": {"GUIDED", "GUIDED_NOGPS"}}


@dataclass(frozen=True)
class FcuState:
    connected: bool = False
    system_id: int = 0
    component_id: int = 0
    autopilot: str = "unknown"  # 'px4', 'ardupilot' or 'unknown'
    mav_type: int = 0
    armed: bool = False
    mode: str = ""
    system_status: int = 0
    last_heartbeat_s: float | None = None
    heartbeats: int = 0
    link_losses: int = 0


def mode_name(msg) -> str:
    """Mode name of an autopilot HEARTBEAT (PX4 or ArduPilot), e.g. 'OFFBOARD', 'GUIDED'."""
    if msg.autopilot == mavlink.MAV_AUTOPILOT_PX4:
        sub = (msg.custom_mode >> 24) & 0xFF
        main = (msg.custom_mode >> 16) & 0xFF
        if main == mavutil.PX4_CUSTOM_MAIN_MODE_AUTO and sub == _PX4_PRECLAND_SUB_MODE:
            return "PRECLAND"
    return mavutil.mode_string_v10(msg)


class FcuMonitor:
    def __init__(self, link_timeout_s: float, target_system_id: int = 0, target_component_id: int = 1):
        self._timeout_s = link_timeout_s
        self._target = target_system_id
        self._component = target_component_id
        self.state = FcuState()
        self.ignored_heartbeats = 0  # autopilot-looking heartbeats from another system or component

    def is_autopilot_heartbeat(self, msg) -> bool:
        """An autopilot's heartbeat from the FCU's (configured or locked) system and component."""
        if msg.type in _NOT_AUTOPILOT_TYPES or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            return False
        locked = self.state.system_id or self._target
        if msg.get_srcComponent() != self._component or (locked and msg.get_srcSystem() != locked):
            self.ignored_heartbeats += 1
            return False
        return True

    def on_heartbeat(self, msg, now_s: float) -> bool:
        """Track one HEARTBEAT; returns True if it changed connected/armed/mode."""
        if not self.is_autopilot_heartbeat(msg):
            return False
        old = self.state
        self.state = replace(
            old, connected=True, system_id=msg.get_srcSystem(), component_id=msg.get_srcComponent(),
            autopilot=AUTOPILOT_NAMES.get(msg.autopilot, "unknown"), mav_type=msg.type,
            armed=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED), mode=mode_name(msg),
            system_status=msg.system_status, last_heartbeat_s=now_s, heartbeats=old.heartbeats + 1)
        return (old.connected, old.armed, old.mode) != (True, self.state.armed, self.state.mode)

    def update(self, now_s: float) -> bool:
        """Check the heartbeat timeout; returns True when the link was just lost."""
        s = self.state
        if s.connected and s.last_heartbeat_s is not None and now_s - s.last_heartbeat_s > self._timeout_s:
            self.state = replace(s, connected=False, link_losses=s.link_losses + 1)
            return True
        return False


def mode_command(autopilot: str, mav_type: int, name: str) -> tuple[float, float, float]:
    """(param1 base_mode, param2, param3) of MAV_CMD_DO_SET_MODE for ``name``.

    PX4: param2 = main mode, param3 = sub mode. ArduPilot: param2 = custom
    mode number of this vehicle type (param3 unused). Raises KeyError for a
    name the autopilot does not have.
    """
    name = name.upper()
    if autopilot == "px4":
        if name == "PRECLAND":
            main = mavutil.PX4_CUSTOM_MAIN_MODE_AUTO
            return float(_PX4_AUTO_FLAGS), float(main), float(_PX4_PRECLAND_SUB_MODE)
        base, main, sub = mavutil.px4_map[name]
        return float(base), float(main), float(sub)
    if autopilot == "ardupilot":
        by_name = mavutil.mode_mapping_byname(mav_type) or {}
        return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(by_name[name]), 0.0
    raise KeyError(f"no mode table for autopilot '{autopilot}'")


def resolve_mode(role: str, override: str, autopilot: str) -> str:
    """The mode name for a service role: the parameter if set, else the autopilot's default."""
    if override:
        return override.upper()
    return DEFAULT_MODES[role].get(autopilot, "")


@dataclass
class PendingCommand:
    command: int
    deadline_s: float
    result: int | None = None  # MAV_RESULT once acknowledged
    done: bool = False
    callbacks: list = field(default_factory=list)


ACK_TIMEOUT = -1  # result reported when no COMMAND_ACK arrived in time


def result_name(result: int) -> str:
    if result == ACK_TIMEOUT:
        return "TIMEOUT (no COMMAND_ACK)"
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT({result})"


class CommandTracker:
    """One outstanding COMMAND_LONG per command id: the FCU's COMMAND_ACK names only the command,
    so a second request of the same command before the first is acknowledged is refused
    (:meth:`busy`), not sent: each caller gets the FCU's answer to its own request.

    An ACK counts only if it is addressed to us: MAVLink 2 ``target_system`` /
    ``target_component`` equal to ours, or 0 (a MAVLink 1 ACK has neither field, and some
    firmware leaves them 0). An ACK to a ground station's command of the same id is not ours
    (``foreign_acks``)."""

    def __init__(self, own_system_id: int = 0, own_component_id: int = 0):
        self._pending: dict[int, PendingCommand] = {}
        self._own = (own_system_id, own_component_id)
        self.foreign_acks = 0

    def busy(self, command: int) -> bool:
        return command in self._pending

    def start(self, command: int, now_s: float, timeout_s: float, on_done) -> PendingCommand:
        if command in self._pending:
            raise RuntimeError(f"command {command} is still waiting for its COMMAND_ACK")
        pending = PendingCommand(command, now_s + timeout_s, callbacks=[on_done])
        self._pending[command] = pending
        return pending

    def on_ack(self, msg) -> bool:
        """Match a COMMAND_ACK; IN_PROGRESS acks keep waiting. Returns True if it matched."""
        pending = self._pending.get(msg.command)
        if pending is None:
            return False
        target = (int(getattr(msg, "target_system", 0) or 0), int(getattr(msg, "target_component", 0) or 0))
        if any(t not in (0, own) for t, own in zip(target, self._own) if own):
            self.foreign_acks += 1
            return False
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return True
        del self._pending[msg.command]
        self._finish(pending, msg.result)
        return True

    def expire(self, now_s: float) -> None:
        for command, pending in list(self._pending.items()):
            if now_s >= pending.deadline_s:
                del self._pending[command]
                self._finish(pending, ACK_TIMEOUT)

    @staticmethod
    def _finish(pending: PendingCommand, result: int) -> None:
        pending.result, pending.done = result, True
        for cb in pending.callbacks:
            cb(result)
