"""A pretend flight controller on a MAVLink link, for tests, benchmarks and dry runs.

Built with pymavlink only (no ROS). It runs in its own thread, records every message it
receives with its arrival time, and answers COMMAND_LONG with COMMAND_ACK:

    peer = FcuPeer("udpout:127.0.0.1:14540", autopilot="px4")
    peer.start(); ...; peer.stop()

or from a shell, as a stand-in FCU for a dry run of the bridge:

    python -m mavros_bridge.fcu_peer udpout:127.0.0.1:14540 --autopilot ardupilot \
        --profile realistic --ekf-origin-delay 36

Profiles (constructor ``profile=``)
-----------------------------------
``"ideal"`` (default, the behaviour the bridge tests were written against): HEARTBEAT,
ATTITUDE_QUATERNION, LOCAL_POSITION_NED, HIGHRES_IMU and DISTANCE_SENSOR stream at ``rates_hz``
from the start, every known command is ACCEPTED (SET_MESSAGE_INTERVAL changes nothing), every
known mode is entered unless it is in ``deny_modes``.

``"realistic"``: ArduCopter-like (``autopilot="ardupilot"``) or PX4-like (``"px4"``):

1. *Streams on request.* Only HEARTBEAT (``rates_hz["HEARTBEAT"]``, default 1 Hz) until
   COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL (param1 message id, param2 interval in us: -1
   stop, 0 the default rate = ``rates_hz`` entry, > 0 that interval). It can send HEARTBEAT,
   ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, SCALED_IMU, HIGHRES_IMU, DISTANCE_SENSOR
   (ACCEPTED). Any other id, or one in ``refuse_message_ids``: ArduPilot MAV_RESULT_DENIED
   (GCS_Common.cpp ``set_message_interval``: no ap_message for the id; SITL also sends
   "No ap_message for mavlink id (%u)", not modelled), PX4 MAV_RESULT_FAILED
   (mavlink_receiver.cpp: ``set_message_interval`` returns PX4_ERROR for an unknown stream
   and for HEARTBEAT). ArduPilot also DENIES param3 != 0 and intervals below -1.
2. *Reboot.* :meth:`reboot` or MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN param1 = 1 (ArduPilot: or 3; ACK ACCEPTED
   first, GCS_Common.cpp ``handle_preflight_reboot`` / Commander.cpp): silent (sends nothing,
   drops what arrives) for ``reboot_duration_s``, then boot time restarts at 0 (time_boot_ms
   jumps back), sequence numbers restart, every requested interval is forgotten, the vehicle
   is disarmed in its boot mode and the EKF origin delay starts again. Refused while armed
   (ArduPilot FAILED, PX4 DENIED); other param1 values: ArduPilot UNSUPPORTED, PX4 0 =
   ACCEPTED and nothing happens, else DENIED.
3. *EKF origin.* No LOCAL_POSITION_NED until ``ekf_origin_delay_s`` after boot (default 36 s
   for ArduPilot, ArduCopter SITL; 10 s for PX4, assumed), even if requested; attitude and IMU
   stream meanwhile. Arming before it (MAV_CMD_COMPONENT_ARM_DISARM param1 = 1):
   ArduCopter STATUSTEXT CRITICAL "Arm: Need Position Estimate" then ACK FAILED
   (AP_Arming_Copter.cpp ``mandatory_gps_checks``, AP_Arming.cpp ``check_failed``,
   GCS_Common.cpp ``handle_command_component_arm_disarm``; the prefix is "Arm: " for the checks
   an arm command runs, as ArduCopter SITL answers, "PreArm: " only for the periodic report
   every 30 s). The firmware asks for
   it in modes that need position or with ARMING_NEED_LOC = 1 (firmware default 0); the peer's
   ``arming_need_loc`` defaults to True so arming is refused in any mode. PX4 (in a mode that
   needs local position, e.g. its boot mode POSCTL, or in OFFBOARD without an offboard signal):
   STATUSTEXT CRITICAL "Arming denied: Resolve system health failures first" then ACK
   MAV_RESULT_TEMPORARILY_REJECTED (Commander.cpp ``arm`` / ``handle_command``); on success PX4
   says "Armed by external command" (INFO) and on disarm "Disarmed by external command".
   Magic force values (param2 2989 or 21196 ArduPilot, 21196 PX4) skip the checks.
4. *Modes.* ArduCopter boots in STABILIZE; every mode of pymavlink's table is known; modes
   that need position (GUIDED, LOITER, BRAKE, POSHOLD, AUTO, RTL, ...) are refused before the
   EKF origin with STATUSTEXT WARNING "Mode change to GUIDED failed: requires position" and
   ACK FAILED (mode.cpp ``Copter::set_mode`` / ``mode_change_failed``, GCS_Common.cpp
   ``_set_mode_common``). SET_ATTITUDE_TARGET is flown only in GUIDED / GUIDED_NOGPS (and a
   quaternion more than 1e-3 from unit length is ignored); when none arrived for
   ``guid_timeout_s`` (GUID_TIMEOUT, default 3 s) the vehicle levels (keeps yaw) and holds
   altitude (mode_guided.cpp ``angle_control_run``), recorded as "level_hold".
   PX4 boots in POSCTL (UserModeIntention.hpp, assumed). The offboard signal is valid when
   SET_ATTITUDE_TARGET has come at >= 2 Hz (gaps <= 0.5 s) for the last 1 s: the PX4 docs'
   rule (offboard.md); the code (offboardCheck.cpp) only needs one within COM_OF_LOSS_T.
   While armed, OFFBOARD without it (or a position mode before the EKF origin) is refused
   with ACK MAV_RESULT_TEMPORARILY_REJECTED (Commander.cpp ``handle_command``); PX4 says
   "Switching to Offboard is currently not available" (CRITICAL, ``printRejectMode``) only for
   commands from component 190 (Mission Planner), so the bridge gets no text. While disarmed
   PX4 >= 1.14 accepts any mode (UserModeIntention.cpp "Always allow mode change while
   disarmed"); set ``px4_accepts_any_mode_disarmed=False`` for the PX4 <= 1.13 rule (refused
   disarmed too). Armed in OFFBOARD, when setpoints stop for ``com_of_loss_t_s`` (COM_OF_LOSS_T,
   default 1.0 s) it switches to ``offboard_loss_mode`` (COM_OBL_RC_ACT default 0 = Position
   mode, "POSCTL"; without RC real PX4 falls further, POSCTL -> ALTCTL -> STAB -> RTL,
   failsafe.cpp ``checkModeFallback``: pass "RTL" to model that) and sends STATUSTEXT CRITICAL
   "Failsafe activated" (framework.cpp ``notifyUser``). PX4 ends texts that also exist as
   events with a tab; the peer leaves the tab out. Both accept BRAKE / LOITER / LAND
   (ArduCopter) and LOITER / LAND / PRECLAND = AUTO.* (PX4) through MAV_CMD_DO_SET_MODE with
   the encodings of ``mavros_bridge.core.fcu.mode_command``.
5. *What the vehicle flies.* ``flight_log``: a list of :class:`FlightLogEntry` (monotonic
   time s, mode name, ``flies`` = "setpoint" | "level_hold" | "mode:<NAME>", the setpoint
   quaternion [w, x, y, z] and thrust when it flies one), appended whenever mode or ``flies``
   changes (in both profiles). :meth:`attitude_target` gives the last SET_ATTITUDE_TARGET and
   its age; :meth:`flies` what it flies now. In the realistic profile the attitude telemetry
   follows: the setpoint quaternion while flying it, level with the same yaw in level_hold.
6. *STATUSTEXT.* :meth:`statustext` sends a text; longer than 50 bytes it is split into
   MAVLink 2 chunks with the same ``id`` != 0 and ``chunk_seq`` 0, 1, ..., the last chunk
   shorter than 50 (an empty one if the text is a multiple of 50 long), as the MAVLink spec
   says. The peer's own texts go the same way; all are recorded in ``texts_sent``.
7. *LANDING_TARGET* (counted in ``landing_targets["accepted"/"refused"]``, reasons in
   ``landing_target_refusals``). ArduPilot (AC_PrecLand_MAVLink.cpp ``handle_msg``): only with
   ``precland_enabled`` (PLND_ENABLED, PLND_TYPE = MAVLink), frames MAV_FRAME_BODY_FRD (12) and
   MAV_FRAME_LOCAL_FRD (20); any other frame is refused with STATUSTEXT INFO "Plnd: Frame not
   supported" once; ``position_valid`` = 1 needs ``distance`` > 0 (x, y, z / distance is the
   line of sight), ``position_valid`` = 0 uses the angles. The first accepted target (after
   none) sends INFO "PrecLand: Target Found"; 2 s without one (LANDING_TARGET_TIMEOUT_MS) after
   that, CRITICAL "PrecLand: Target Lost" (AC_PrecLand.cpp ``run_estimator`` /
   ``target_acquired``). PX4 (mavlink_receiver.cpp ``handle_message_landing_target``):
   ``position_valid`` and MAV_FRAME_LOCAL_NED (1) is accepted (absolute local position);
   ``position_valid`` in any other frame is refused with STATUSTEXT CRITICAL "landing target:
   coordinate frame <n> unsupported" (PX4 for every message, the peer at most once a second);
   ``position_valid`` = 0 is accepted as an IR-LOCK report (angles).
8. *Link faults* (any profile): ``link_faults=LinkFaults(drop=, duplicate=, reorder=)``
   probabilities applied, seeded by ``seed``, to everything the peer sends in its own name
   (telemetry, heartbeats, ACKs, texts; not :meth:`inject` / :meth:`send_raw`). A reordered
   frame is held back and written after the next one (or after 50 ms); a duplicate is the same
   bytes twice (same sequence number). Counts in ``link_fault_counts``.
9. *Signing.* :meth:`inject` takes ``signing_key``: None = as the peer's link (signed if
   ``peer.link.enable_signing`` was called), :data:`UNSIGNED` = unsigned, or a 32-byte key to
   sign with (a wrong key for a test that such frames are dropped; sent on the link id after
   the link's, as pymavlink records a stream's timestamp before checking its signature and a
   wrongly signed frame on the link's own stream would block the good frames).

Test knobs (any profile): ``silent`` (send nothing: link loss), ``deny_modes`` (DO_SET_MODE
to these names is DENIED), ``drop_commands`` (the next n COMMAND_LONGs are lost: no effect, no
ACK; counted in ``commands_dropped``), ``refuse_message_ids`` (SET_MESSAGE_INTERVAL refused as
for an unknown id).
"""

from __future__ import annotations

import math
import random
import struct
import threading
import time
from collections import Counter, defaultdict, deque
from dataclasses import dataclass, field
from typing import NamedTuple

from precland_common.core.vehicle import GRAVITY_MPS2
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavros_bridge.core.fcu import mode_command, mode_name
from mavros_bridge.core.link import SIGNING_EPOCH_UNIX_S, MavlinkLink

AUTOPILOT_IDS = {"px4": mavlink.MAV_AUTOPILOT_PX4, "ardupilot": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA}
PROFILES = ("ideal", "realistic")
STREAM_IDS = {  # what the peer can stream: name -> MAVLink message id
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "ATTITUDE_QUATERNION": mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "SCALED_IMU": mavlink.MAVLINK_MSG_ID_SCALED_IMU,
    "HIGHRES_IMU": mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
    "DISTANCE_SENSOR": mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR,
}
STREAM_NAMES = {msg_id: name for name, msg_id in STREAM_IDS.items()}

EKF_ORIGIN_DELAY_DEFAULT_S = {"ardupilot": 36.0, "px4": 10.0}  # ArduCopter SITL; PX4 assumed
BOOT_MODE = {"ardupilot": "STABILIZE", "px4": "POSCTL"}
POSITION_MODES = {  # need the EKF origin (ArduCopter mode.h requires_GPS(); PX4 local position)
    "ardupilot": {"GUIDED", "LOITER", "BRAKE", "POSHOLD", "AUTO", "RTL", "CIRCLE", "DRIFT", "SMART_RTL",
                  "THROW", "FOLLOW", "ZIGZAG", "AVOID_ADSB", "AUTO_RTL"},
    "px4": {"POSCTL", "LOITER", "MISSION", "RTL", "TAKEOFF", "PRECLAND", "FOLLOWME"},
}
SETPOINT_MODES = {"ardupilot": {"GUIDED", "GUIDED_NOGPS"}, "px4": {"OFFBOARD"}}
PX4_MODE_TEXT = {"OFFBOARD": "Offboard", "POSCTL": "Position", "LOITER": "Hold", "LAND": "Land",  # assumed
                 "PRECLAND": "Precision Landing", "MISSION": "Mission", "RTL": "Return", "TAKEOFF": "Takeoff"}
MAV_COMP_ID_MISSIONPLANNER = 190

ARDUPILOT_FORCE_ARM = (2989.0, 21196.0)  # GCS.h magic_force_arm_value, magic_force_arm_disarm_value
PX4_FORCE_ARM = 21196.0
QUAT_UNIT_TOLERANCE = 1e-3  # ArduCopter ignores a SET_ATTITUDE_TARGET quaternion further from unit
OFFBOARD_MIN_GAP_S = 0.5  # >= 2 Hz ...
OFFBOARD_PROOF_S = 1.0  # ... for the last 1 s (PX4 offboard docs)
PRECLAND_TARGET_TIMEOUT_S = 2.0  # AC_PrecLand.cpp LANDING_TARGET_TIMEOUT_MS
PX4_FRAME_TEXT_PERIOD_S = 1.0
STATUSTEXT_LEN = 50
REORDER_HOLD_S = 0.05
UNSIGNED = b""  # inject(..., signing_key=UNSIGNED): send unsigned whatever the link does

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
CRITICAL = mavlink.MAV_SEVERITY_CRITICAL
WARNING = mavlink.MAV_SEVERITY_WARNING
INFO = mavlink.MAV_SEVERITY_INFO


@dataclass
class PeerState:
    """Vehicle state in MAVLink conventions (NED / FRD, SI)."""

    q_NF_wxyz: list = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])
    rates_frd_radps: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    p_ned_m: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    v_ned_mps: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    accel_frd_mps2: list = field(default_factory=lambda: [0.0, 0.0, -9.81])
    gyro_frd_radps: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    distance_cm: int = 150
    armed: bool = False
    custom_mode: int = 0


@dataclass(frozen=True)
class LinkFaults:
    """Probabilities per frame the peer sends: lost, sent twice, sent after the next one."""

    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0


class AttitudeSetpoint(NamedTuple):
    q_wxyz: tuple
    thrust: float
    t_s: float  # arrival, monotonic


class FlightLogEntry(NamedTuple):
    t_s: float  # monotonic
    mode: str
    flies: str  # "setpoint" | "level_hold" | "mode:<NAME>"
    q_wxyz: tuple | None = None  # the setpoint flown ("setpoint" only)
    thrust: float | None = None


def statustext_chunks(text: str) -> list[bytes]:
    """The STATUSTEXT ``text`` fields of one message: one if it fits, else 50-byte chunks and a
    last one shorter than 50 (empty if the text is a multiple of 50 long)."""
    raw = text.encode("utf-8")
    if len(raw) <= STATUSTEXT_LEN:
        return [raw]
    chunks = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN:
        chunks.append(b"")
    return chunks


def euler_from_quat_wxyz(q) -> tuple[float, float, float]:
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def level_quat_wxyz(q) -> list[float]:
    """The level attitude with the yaw of ``q``."""
    yaw = euler_from_quat_wxyz(q)[2]
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


class FaultyWire:
    """Writes packed frames through seeded drop / duplicate / reorder faults."""

    def __init__(self, faults: LinkFaults, seed: int):
        self._faults = faults
        self._file = None
        self._rng = random.Random(seed)
        self._held: bytes | None = None
        self._held_at_s = 0.0
        self.counts: Counter[str] = Counter()

    def send(self, mav, msg, now_s: float) -> None:
        """Pack ``msg`` with the protocol object ``mav`` (sequence number, signing) and write it."""
        self._file = mav.file
        try:
            buf = msg.pack(mav)
        except (OverflowError, struct.error, ValueError, TypeError):
            self.counts["encode_errors"] += 1
            return
        mav.seq = (mav.seq + 1) % 256
        self.counts["frames"] += 1
        f, rng = self._faults, self._rng
        if rng.random() < f.drop:
            self.counts["dropped"] += 1
            return
        if rng.random() < f.duplicate:
            self.counts["duplicated"] += 1
            buf += buf
        if self._held is None and rng.random() < f.reorder:
            self.counts["reordered"] += 1
            self._held, self._held_at_s = buf, now_s
            return
        self._write(buf)
        self.flush()

    def flush(self, now_s: float | None = None) -> None:
        """Write the held frame (now, or when it has waited REORDER_HOLD_S)."""
        if self._held is not None and (now_s is None or now_s - self._held_at_s >= REORDER_HOLD_S):
            held, self._held = self._held, None
            self._write(held)

    def _write(self, buf: bytes) -> None:
        try:
            self._file.write(buf)
        except OSError:
            self.counts["transport_errors"] += 1


class FcuPeer:
    def __init__(self, url: str, autopilot: str = "px4", system_id: int = 1,
                 rates_hz: dict | None = None, boot_time_s: float = 100.0, *,
                 profile: str = "ideal", ekf_origin_delay_s: float | None = None,
                 link_faults: LinkFaults | None = None, seed: int = 0,
                 reboot_duration_s: float = 2.0, guid_timeout_s: float = 3.0, com_of_loss_t_s: float = 1.0,
                 offboard_loss_mode: str = "POSCTL", precland_enabled: bool = True,
                 arming_need_loc: bool = True, px4_accepts_any_mode_disarmed: bool = True):
        if profile not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}, not {profile!r}")
        self.link = MavlinkLink(url, system_id, 1)
        self.autopilot = autopilot
        self.profile = profile
        self.mav_type = mavlink.MAV_TYPE_QUADROTOR
        self.state = PeerState()
        self.rates_hz = {"HEARTBEAT": 1.0, "ATTITUDE_QUATERNION": 100.0, "LOCAL_POSITION_NED": 50.0,
                         "HIGHRES_IMU": 100.0, "DISTANCE_SENSOR": 20.0}
        self.rates_hz.update(rates_hz or {})
        # vehicle parameters (realistic profile)
        realistic = profile == "realistic"
        default_delay_s = EKF_ORIGIN_DELAY_DEFAULT_S[autopilot] if realistic else 0.0
        self.ekf_origin_delay_s = default_delay_s if ekf_origin_delay_s is None else float(ekf_origin_delay_s)
        self.reboot_duration_s = reboot_duration_s
        self.guid_timeout_s = guid_timeout_s
        self.com_of_loss_t_s = com_of_loss_t_s
        self.offboard_loss_mode = offboard_loss_mode
        self.precland_enabled = precland_enabled
        self.arming_need_loc = arming_need_loc
        self.px4_accepts_any_mode_disarmed = px4_accepts_any_mode_disarmed
        # test knobs
        self.silent = False  # True: send nothing (link loss)
        self.deny_modes: set[str] = set()
        self.drop_commands = 0
        self.refuse_message_ids: set[int] = set()
        # records
        self.received: dict[str, list] = defaultdict(list)  # type -> [(arrival monotonic s, msg)]
        self.sent: Counter[str] = Counter()  # streamed (good) messages by type
        self.injected = 0  # messages sent through inject()
        self.commands_dropped = 0
        self.texts_sent: list[tuple[float, int, str]] = []  # (monotonic s, severity, text)
        self.flight_log: list[FlightLogEntry] = []
        self.failsafes: list[tuple[float, str, str]] = []  # (monotonic s, cause, mode switched to)
        self.landing_targets: Counter[str] = Counter()  # accepted / refused
        self.landing_target_refusals: Counter[str] = Counter()  # by reason
        self.setpoints_ignored = 0  # SET_ATTITUDE_TARGET the vehicle does not fly (mode, quaternion)
        self.reboots = 0
        self.lock = threading.Lock()
        self._outbox: deque = deque()  # (message, system, component, signing key), sent by the peer's thread
        self._texts_out: deque = deque()  # (text, severity) from statustext()
        self._wire = FaultyWire(link_faults, seed) if link_faults is not None else None
        self._boot_s = boot_time_s
        self._t0 = time.monotonic()
        self._next: dict[str, float] = {}
        self._intervals_s: dict[str, float] = {}  # realistic: requested streams
        self._reboot_request_s: float | None = None
        self._rebooting_until: float | None = None
        self._setpoint: AttitudeSetpoint | None = None
        self._setpoint_stream_start_s: float | None = None
        self._mode_entered_s = self._t0
        self._mode_cache: tuple[int, str] = (-1, "")
        self._precland_last_s: float | None = None
        self._precland_found = False
        self._plnd_frame_text_sent = False
        self._px4_frame_text_s = -math.inf
        self._text_id = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        if realistic:
            self.state.custom_mode = self._custom_mode_of(BOOT_MODE[autopilot])

    @property
    def realistic(self) -> bool:
        return self.profile == "realistic"

    # --- lifecycle
    def start(self) -> FcuPeer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.link.close()

    def boot_time_s(self) -> float:
        return self._boot_s + time.monotonic() - self._t0

    def reboot(self, duration_s: float | None = None) -> None:
        """Reboot: silent for ``duration_s`` (default ``reboot_duration_s``), then boot at time 0."""
        with self.lock:
            self._reboot_request_s = self.reboot_duration_s if duration_s is None else float(duration_s)

    def rebooting(self) -> bool:
        return self._rebooting_until is not None or self._reboot_request_s is not None

    def ekf_origin_set(self, now_s: float | None = None) -> bool:
        now_s = time.monotonic() if now_s is None else now_s
        return now_s - self._t0 >= self.ekf_origin_delay_s

    # --- records
    def stream_interval_s(self, mtype: str) -> float | None:
        """The interval the peer schedules ``mtype`` at (realistic profile: as requested), or None."""
        with self.lock:
            return self._intervals_s.get(mtype)

    def messages(self, mtype: str) -> list:
        with self.lock:
            return list(self.received[mtype])

    def clear(self, mtype: str) -> None:
        with self.lock:
            self.received[mtype].clear()

    def texts(self) -> list[str]:
        with self.lock:
            return [text for _, _, text in self.texts_sent]

    def flights(self) -> list[FlightLogEntry]:
        with self.lock:
            return list(self.flight_log)

    def flies(self) -> str:
        """What the vehicle flies now ("setpoint", "level_hold" or "mode:<NAME>")."""
        with self.lock:
            return self.flight_log[-1].flies if self.flight_log else ""

    def attitude_target(self, now_s: float | None = None) -> tuple[tuple, float, float] | None:
        """(quaternion [w, x, y, z], thrust, age s) of the last SET_ATTITUDE_TARGET, or None."""
        now_s = time.monotonic() if now_s is None else now_s
        with self.lock:
            sp = self._setpoint
        return None if sp is None else (sp.q_wxyz, sp.thrust, now_s - sp.t_s)

    @property
    def link_fault_counts(self) -> Counter:
        return self._wire.counts if self._wire is not None else Counter()

    # --- sending on request
    def send_timesync_request(self) -> int:
        """TIMESYNC request as PX4 sends it (tc1 = 0, ts1 = our time in ns); returns ts1."""
        ts1 = int(self.boot_time_s() * 1e9)
        self.link.send(self.link.mav.timesync_encode(0, ts1))
        return ts1

    def send_raw(self, data: bytes) -> None:
        """Write bytes as they are (fuzzing)."""
        self.link.mav.file.write(data)

    def inject(self, msg, component_id: int | None = None, system_id: int | None = None,
               signing_key: bytes | None = None) -> None:
        """Queue a message (from ``self.link.mav.*_encode``) for the peer's thread to send, as
        ours or as ``component_id`` / ``system_id`` (a gimbal, a second autopilot, a spoofer),
        signed as the link is (``signing_key`` None), unsigned (:data:`UNSIGNED`) or with
        ``signing_key`` (32 bytes, e.g. a wrong key).

        Float fields must fit a float32 (pymavlink cannot pack 1e39; on the wire it is inf)."""
        self._outbox.append((msg, system_id, component_id, signing_key))

    def pending(self) -> int:
        return len(self._outbox)

    def statustext(self, text: str, severity: int = INFO) -> None:
        """Send a STATUSTEXT (chunked if longer than 50 bytes) from the peer's thread."""
        self._texts_out.append((text, severity))

    # --- loop
    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            msgs = self.link.read()
            if self._in_reboot(now):
                time.sleep(0.001)
                continue
            for m in msgs:
                self._on_message(m, now)
            self._send_injected()
            self._send_queued_texts(now)
            if not self.silent:
                self._send_streams(now)
            self._update_vehicle(now)
            if self._wire is not None:
                self._wire.flush(now)
            time.sleep(0.001)

    def _send(self, msg, now_s: float) -> None:
        """Send a message in the peer's own name (through the link faults if any)."""
        if self._wire is None:
            self.link.send(msg)
        else:
            self._wire.send(self.link.mav, msg, now_s)

    def _send_streams(self, now: float) -> None:
        for mtype, rate in self._stream_rates_hz().items():
            if rate <= 0.0 or now < self._next.get(mtype, 0.0):
                continue
            self._next[mtype] = max(self._next.get(mtype, now) + 1.0 / rate, now)
            if mtype == "LOCAL_POSITION_NED" and not self.ekf_origin_set(now):
                continue  # no position estimate yet
            self._send(self._encode(mtype), now)
            self.sent[mtype] += 1

    def _stream_rates_hz(self) -> dict[str, float]:
        if not self.realistic:
            return self.rates_hz
        rates = {"HEARTBEAT": self.rates_hz.get("HEARTBEAT", 1.0)}
        rates.update({name: 1.0 / interval_s for name, interval_s in self._intervals_s.items()})
        return rates

    def _send_injected(self) -> None:
        for _ in range(200):  # at most this many per loop, so the good stream keeps its rate
            try:
                msg, system, component, key = self._outbox.popleft()
            except IndexError:
                return
            if system is None and component is None and key is None:
                self.link.send(msg)
            else:
                try:
                    self._injector(system, component, key).send(msg)
                except (OSError, OverflowError, ValueError, struct.error):
                    pass
            self.injected += 1

    def _injector(self, system: int | None, component: int | None, key: bytes | None):
        """A protocol object on the link's transport with another identity and/or signing."""
        mav = self.link.mav
        other = mavlink.MAVLink(mav.file, srcSystem=mav.srcSystem if system is None else system,
                                srcComponent=mav.srcComponent if component is None else component)
        if key is None:
            other.signing = mav.signing
        elif key != UNSIGNED:
            # On the next link id: pymavlink stores a stream's timestamp before it checks the
            # signature, so a wrongly signed frame on the link's own stream would block it.
            s = other.signing
            s.secret_key, s.sign_outgoing, s.link_id = key, True, (mav.signing.link_id + 1) % 256
            s.timestamp = max(mav.signing.timestamp, int((time.time() - SIGNING_EPOCH_UNIX_S) * 1e5))
        return other

    def _encode(self, mtype: str):
        s, mav = self.state, self.link.mav
        t_ms = int(self.boot_time_s() * 1e3)
        if mtype == "HEARTBEAT":
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                mavlink.MAV_MODE_FLAG_SAFETY_ARMED if s.armed else 0)
            return mav.heartbeat_encode(self.mav_type, AUTOPILOT_IDS[self.autopilot], base, s.custom_mode,
                                        mavlink.MAV_STATE_ACTIVE if s.armed else mavlink.MAV_STATE_STANDBY)
        if mtype == "ATTITUDE_QUATERNION":
            return mav.attitude_quaternion_encode(t_ms, *s.q_NF_wxyz, *s.rates_frd_radps)
        if mtype == "ATTITUDE":
            return mav.attitude_encode(t_ms, *euler_from_quat_wxyz(s.q_NF_wxyz), *s.rates_frd_radps)
        if mtype == "LOCAL_POSITION_NED":
            return mav.local_position_ned_encode(t_ms, *s.p_ned_m, *s.v_ned_mps)
        if mtype == "HIGHRES_IMU":
            return mav.highres_imu_encode(int(self.boot_time_s() * 1e6), *s.accel_frd_mps2, *s.gyro_frd_radps,
                                          0.0, 0.0, 0.0, 1013.0, 0.0, 0.0, 25.0, 0x3F)
        if mtype == "SCALED_IMU":
            accel_mg = [round(a / GRAVITY_MPS2 * 1e3) for a in s.accel_frd_mps2]
            gyro_mradps = [round(g * 1e3) for g in s.gyro_frd_radps]
            return mav.scaled_imu_encode(t_ms, *accel_mg, *gyro_mradps, 0, 0, 0)
        if mtype == "DISTANCE_SENSOR":
            return mav.distance_sensor_encode(t_ms, 10, 1200, s.distance_cm,
                                              mavlink.MAV_DISTANCE_SENSOR_LASER, 0, 25, 0)
        raise KeyError(mtype)

    # --- reboot
    def _in_reboot(self, now: float) -> bool:
        """Start a requested reboot, end a finished one; True while the FCU is down."""
        with self.lock:
            request, self._reboot_request_s = self._reboot_request_s, None
        if request is not None:
            self._rebooting_until = now + request
        if self._rebooting_until is None:
            return False
        if now < self._rebooting_until:
            return True
        self._boot(now)
        return False

    def _boot(self, now: float) -> None:
        self._rebooting_until = None
        self._boot_s, self._t0 = 0.0, now
        self.link.mav.seq = 0
        self._next.clear()
        self._outbox.clear()
        self.reboots += 1
        if not self.realistic:
            return
        self._intervals_s.clear()
        self.state.armed = False
        self._enter_mode(BOOT_MODE[self.autopilot], now)
        with self.lock:
            self._setpoint = None
        self._setpoint_stream_start_s = None
        self._precland_last_s, self._precland_found = None, False
        self._plnd_frame_text_sent = False

    # --- receiving
    def _on_message(self, m, now: float) -> None:
        mtype = m.get_type()
        with self.lock:
            self.received[mtype].append((now, m))
        if mtype == "COMMAND_LONG":
            self._on_command(m, now)
        elif mtype == "SET_ATTITUDE_TARGET":
            self._on_attitude_target(m, now)
        elif mtype == "LANDING_TARGET":
            self._on_landing_target(m, now)

    def _on_command(self, m, now: float) -> None:
        if self.drop_commands > 0:
            self.drop_commands -= 1
            self.commands_dropped += 1
            return
        result = self._realistic_result(m, now) if self.realistic else self._command_result(m)
        self._send(self.link.mav.command_ack_encode(m.command, result, 0, 0, m.get_srcSystem(),
                                                    m.get_srcComponent()), now)
        if self.realistic and m.command == mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN and result == ACCEPTED \
                and round(m.param1) in (1, 3):
            self.reboot()

    def _command_result(self, m) -> int:
        """The ideal profile: everything known is accepted."""
        if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.state.armed = m.param1 > 0.5
            return ACCEPTED
        if m.command == mavlink.MAV_CMD_DO_SET_MODE:
            name = self._mode_of_command(m)
            if name is None:
                return UNSUPPORTED
            if name in self.deny_modes:
                return DENIED
            self.state.custom_mode = self._custom_mode_of(name)
            return ACCEPTED
        if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._unknown_stream_result() if round(m.param1) in self.refuse_message_ids else ACCEPTED
        return UNSUPPORTED

    def _realistic_result(self, m, now: float) -> int:
        handler = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            mavlink.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_message_interval,
            mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._cmd_reboot,
        }.get(m.command)
        return UNSUPPORTED if handler is None else handler(m, now)

    # --- commands (realistic)
    def _cmd_arm_disarm(self, m, now: float) -> int:
        px4 = self.autopilot == "px4"
        if m.param1 < 0.5:
            if self.state.armed and px4:
                self._text("Disarmed by external command", INFO, now)
            self.state.armed = False
            return ACCEPTED
        if self.state.armed:
            return ACCEPTED
        forced = m.param2 == PX4_FORCE_ARM if px4 else m.param2 in ARDUPILOT_FORCE_ARM
        refusal = None if forced else self._arming_refusal(now)
        if refusal is not None:
            text, result = refusal
            self._text(text, CRITICAL, now)
            return result
        self.state.armed = True
        if px4:
            self._text("Armed by external command", INFO, now)
        return ACCEPTED

    def _arming_refusal(self, now: float) -> tuple[str, int] | None:
        mode, origin = self.mode(), self.ekf_origin_set(now)
        if self.autopilot == "ardupilot":
            if not origin and (self.arming_need_loc or mode in POSITION_MODES["ardupilot"]):
                return "Arm: Need Position Estimate", FAILED
            return None
        no_signal = mode == "OFFBOARD" and not self._offboard_signal(now)
        if (not origin and mode in POSITION_MODES["px4"]) or no_signal:
            return "Arming denied: Resolve system health failures first", TEMPORARILY_REJECTED
        return None

    def _cmd_set_mode(self, m, now: float) -> int:
        name = self._mode_of_command(m)
        if name is None:
            return UNSUPPORTED
        if name in self.deny_modes:
            return DENIED
        needs_position = name in POSITION_MODES[self.autopilot]
        if self.autopilot == "ardupilot" and needs_position and not self.ekf_origin_set(now):
            self._text(f"Mode change to {name} failed: requires position", WARNING, now)
            return FAILED
        if self.autopilot == "px4" and not self._px4_can_enter(name, now):
            if m.get_srcComponent() == MAV_COMP_ID_MISSIONPLANNER:
                text = f"Switching to {PX4_MODE_TEXT.get(name, name)} is currently not available"
                self._text(text, CRITICAL, now)
            return TEMPORARILY_REJECTED
        self._enter_mode(name, now)
        return ACCEPTED

    def _px4_can_enter(self, name: str, now: float) -> bool:
        if not self.state.armed and self.px4_accepts_any_mode_disarmed:
            return True
        if name == "OFFBOARD":
            return self._offboard_signal(now)
        return name not in POSITION_MODES["px4"] or self.ekf_origin_set(now)

    def _cmd_message_interval(self, m, now: float) -> int:
        msg_id, interval_us = round(m.param1), m.param2
        name = STREAM_NAMES.get(msg_id)
        ardupilot = self.autopilot == "ardupilot"
        if ardupilot and m.param3 != 0.0:
            return DENIED
        if name is None or msg_id in self.refuse_message_ids or (not ardupilot and name == "HEARTBEAT"):
            return self._unknown_stream_result()
        if interval_us < 0.0:
            if ardupilot and interval_us != -1.0:
                return DENIED
            self._intervals_s.pop(name, None)
        elif interval_us == 0.0:
            default_hz = self.rates_hz.get(name, 0.0)
            self._set_interval(name, 1.0 / default_hz if default_hz > 0.0 else None)
        else:
            self._set_interval(name, max(interval_us, 1000.0) * 1e-6)
        return ACCEPTED

    def _set_interval(self, name: str, interval_s: float | None) -> None:
        if interval_s is None:
            self._intervals_s.pop(name, None)
        else:
            self._intervals_s[name] = interval_s

    def _unknown_stream_result(self) -> int:
        return DENIED if self.autopilot == "ardupilot" else FAILED

    def _cmd_reboot(self, m, now: float) -> int:
        action = round(m.param1)
        if self.autopilot == "ardupilot":
            if self.state.armed:
                return FAILED
            return ACCEPTED if action in (1, 3) else UNSUPPORTED
        if action == 0:
            return ACCEPTED
        return ACCEPTED if action == 1 and not self.state.armed else DENIED

    # --- setpoints and what the vehicle flies
    def _on_attitude_target(self, m, now: float) -> None:
        q = tuple(float(v) for v in m.q)
        if self.autopilot == "ardupilot" and self.realistic:
            if self.mode() not in SETPOINT_MODES["ardupilot"] or \
                    abs(math.sqrt(sum(v * v for v in q)) - 1.0) > QUAT_UNIT_TOLERANCE:
                self.setpoints_ignored += 1
                return
        last = self._setpoint
        if last is None or now - last.t_s > OFFBOARD_MIN_GAP_S:
            self._setpoint_stream_start_s = now
        with self.lock:
            self._setpoint = AttitudeSetpoint(q, float(m.thrust), now)

    def _offboard_signal(self, now: float) -> bool:
        """PX4's offboard 'proof of life': setpoints at >= 2 Hz for the last second."""
        sp, start = self._setpoint, self._setpoint_stream_start_s
        return sp is not None and start is not None and now - sp.t_s <= OFFBOARD_MIN_GAP_S \
            and now - start >= OFFBOARD_PROOF_S

    def _update_vehicle(self, now: float) -> None:
        if self.realistic:
            self._check_offboard_loss(now)
            self._check_precland_lost(now)
        mode = self.mode()
        flies = self._what_it_flies(mode, now)
        if self.realistic:
            self._steer_attitude(flies)
        self._log_flight(now, mode, flies)

    def _what_it_flies(self, mode: str, now: float) -> str:
        sp = self._setpoint
        fresh = sp is not None and sp.t_s >= self._mode_entered_s
        if mode not in SETPOINT_MODES.get(self.autopilot, ()):
            return f"mode:{mode}"
        if self.autopilot == "px4":  # flies the last setpoint until the offboard-loss failsafe
            alive = sp is not None and now - sp.t_s <= self.com_of_loss_t_s
            return "setpoint" if alive else f"mode:{mode}"
        if not fresh:
            # GUIDED starts in position hold, GUIDED_NOGPS level
            return "level_hold" if mode == "GUIDED_NOGPS" else f"mode:{mode}"
        return "level_hold" if now - sp.t_s > self.guid_timeout_s else "setpoint"

    def _steer_attitude(self, flies: str) -> None:
        if flies == "setpoint":
            self.state.q_NF_wxyz = list(self._setpoint.q_wxyz)
        elif flies == "level_hold":
            self.state.q_NF_wxyz = level_quat_wxyz(self.state.q_NF_wxyz)

    def _log_flight(self, now: float, mode: str, flies: str) -> None:
        last = self.flight_log[-1] if self.flight_log else None
        if last is not None and (last.mode, last.flies) == (mode, flies):
            return
        sp = self._setpoint if flies == "setpoint" else None
        entry = FlightLogEntry(now, mode, flies, sp.q_wxyz if sp else None, sp.thrust if sp else None)
        with self.lock:
            self.flight_log.append(entry)

    def _check_offboard_loss(self, now: float) -> None:
        if self.autopilot != "px4" or not self.state.armed or self.mode() != "OFFBOARD":
            return
        sp = self._setpoint
        if sp is not None and now - sp.t_s <= self.com_of_loss_t_s:
            return
        self._enter_mode(self.offboard_loss_mode, now)
        self.failsafes.append((now, "offboard_loss", self.offboard_loss_mode))
        self._text("Failsafe activated", CRITICAL, now)

    # --- landing targets
    def _on_landing_target(self, m, now: float) -> None:
        reason = self._landing_target_refusal(m, now)
        if reason is not None:
            self.landing_targets["refused"] += 1
            self.landing_target_refusals[reason] += 1
            return
        self.landing_targets["accepted"] += 1
        if self.autopilot == "ardupilot" and self.realistic:
            if not self._precland_found:
                self._text("PrecLand: Target Found", INFO, now)
            self._precland_found, self._precland_last_s = True, now

    def _landing_target_refusal(self, m, now: float) -> str | None:
        if self.autopilot == "ardupilot":
            return self._ardupilot_target_refusal(m, now)
        if m.position_valid and m.frame != mavlink.MAV_FRAME_LOCAL_NED:
            if self.realistic and now - self._px4_frame_text_s >= PX4_FRAME_TEXT_PERIOD_S:
                self._px4_frame_text_s = now
                self._text(f"landing target: coordinate frame {m.frame} unsupported", CRITICAL, now)
            return f"frame {m.frame}"
        return None

    def _ardupilot_target_refusal(self, m, now: float) -> str | None:
        if not self.precland_enabled:
            return "precland disabled"
        if m.frame not in (mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_FRAME_LOCAL_FRD):
            if self.realistic and not self._plnd_frame_text_sent:
                self._plnd_frame_text_sent = True
                self._text("Plnd: Frame not supported", INFO, now)
            return f"frame {m.frame}"
        if m.position_valid == 1 and not m.distance > 0.0:
            return "distance <= 0"
        return None

    def _check_precland_lost(self, now: float) -> None:
        if self._precland_found and now - self._precland_last_s > PRECLAND_TARGET_TIMEOUT_S:
            self._precland_found = False
            self._text("PrecLand: Target Lost", CRITICAL, now)

    # --- STATUSTEXT
    def _send_queued_texts(self, now: float) -> None:
        while self._texts_out:
            text, severity = self._texts_out.popleft()
            self._text(text, severity, now)

    def _text(self, text: str, severity: int, now: float) -> None:
        chunks = statustext_chunks(text)
        text_id = 0
        if len(chunks) > 1:
            self._text_id = self._text_id % 65535 + 1
            text_id = self._text_id
        for seq, chunk in enumerate(chunks):
            self._send(self.link.mav.statustext_encode(severity, chunk, text_id, seq), now)
        with self.lock:
            self.texts_sent.append((now, severity, text))

    # --- modes
    def _enter_mode(self, name: str, now: float) -> None:
        self.state.custom_mode = self._custom_mode_of(name)
        self._mode_entered_s = now

    def _mode_of_command(self, m) -> str | None:
        for name in self._mode_names():
            if mode_command(self.autopilot, self.mav_type, name)[1:] == (m.param2, m.param3):
                return name
        return None

    def _mode_names(self) -> list[str]:
        if self.autopilot == "px4":
            return [*mavutil.px4_map, "PRECLAND"]
        return list(mavutil.mode_mapping_byname(self.mav_type))

    def _custom_mode_of(self, name: str) -> int:
        _, main, sub = mode_command(self.autopilot, self.mav_type, name)
        if self.autopilot == "px4":
            return (int(main) << 16) | (int(sub) << 24)
        return int(main)

    def mode(self) -> str:
        custom_mode = self.state.custom_mode
        if self._mode_cache[0] != custom_mode:
            hb = self.link.mav.heartbeat_encode(
                self.mav_type, AUTOPILOT_IDS[self.autopilot], mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                custom_mode, 0)
            self._mode_cache = (custom_mode, mode_name(hb))
        return self._mode_cache[1]


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Pretend flight controller on a MAVLink link.")
    ap.add_argument("url", nargs="?", default="udpout:127.0.0.1:14540")
    ap.add_argument("--autopilot", choices=sorted(AUTOPILOT_IDS), default="px4")
    ap.add_argument("--profile", choices=PROFILES, default="ideal")
    ap.add_argument("--ekf-origin-delay", type=float, default=None, metavar="S",
                    help="seconds from boot to the EKF origin (realistic default: 36 ArduPilot, 10 PX4)")
    ap.add_argument("--no-precland", action="store_true", help="ArduPilot: precision landing disabled")
    ap.add_argument("--drop", type=float, default=0.0, help="link fault: drop probability")
    ap.add_argument("--duplicate", type=float, default=0.0, help="link fault: duplicate probability")
    ap.add_argument("--reorder", type=float, default=0.0, help="link fault: reorder probability")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    faults = LinkFaults(args.drop, args.duplicate, args.reorder)
    peer = FcuPeer(args.url, autopilot=args.autopilot, profile=args.profile,
                   ekf_origin_delay_s=args.ekf_origin_delay, precland_enabled=not args.no_precland,
                   link_faults=faults if any(vars(faults).values()) else None, seed=args.seed).start()
    print(f"pretend {args.autopilot} FCU ({args.profile}) on {args.url}; Ctrl-C to stop", flush=True)
    shown = 0
    try:
        while True:
            time.sleep(1.0)
            texts = peer.texts()
            for text in texts[shown:]:
                print(f"STATUSTEXT: {text}", flush=True)
            shown = len(texts)
            counts = {k: len(v) for k, v in sorted(peer.received.items())}
            print(f"mode {peer.mode()}, armed {peer.state.armed}, flies {peer.flies()}, "
                  f"received {counts}", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        peer.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
