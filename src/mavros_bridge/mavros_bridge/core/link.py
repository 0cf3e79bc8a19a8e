"""The MAVLink 2 link (pymavlink): open, read robustly, sign, send our messages.

Transport comes from ``mavutil.mavlink_connection`` (udpin/udpout/tcp/tcpin/
serial); the protocol object is always the MAVLink 2 ``ardupilotmega``
dialect (a superset of ``common``, fine for PX4 too), whatever the
MAVLINK20 environment variable says. Incoming bytes go through
:meth:`MavlinkLink.feed`, which never raises: garbage, truncated frames, bad
CRCs and bad or missing signatures become counted BAD_DATA, and an exception
from the parser resets it.

Clocks: nothing here reads one. Signing needs a starting timestamp (10 us
units since 2015-01-01); the caller passes the UNIX time in.
"""

from __future__ import annotations

import hashlib
import struct
from collections import Counter
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavros_bridge.core.commands import AttitudeTarget, LandingTarget

SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01T00:00:00Z
MAX_READS_PER_POLL = 500
READS_SKIPPED_AFTER_ERROR = 25  # ~0.5 s at the default 50 Hz poll


def load_signing_key(path: str | Path) -> bytes:
    """32-byte secret key from a file: 64 hex digits, 32 raw bytes, or a passphrase.

    A passphrase (any other content, stripped of surrounding whitespace) is
    hashed with SHA-256, the convention of MAVProxy's ``signing setup`` and
    QGroundControl. An empty file is refused.
    """
    raw = Path(path).read_bytes()
    text = raw.strip()
    if not text:
        raise ValueError(f"signing key file {path} is empty")
    try:
        decoded = text.decode("ascii")
        if len(decoded) == 64:
            return bytes.fromhex(decoded)
    except ValueError:
        pass
    if len(raw) == 32:
        return raw
    return hashlib.sha256(text).digest()


def _timestamp_only_if_signed(check_signature, mav):
    """pymavlink's check_signature with the replay timestamp kept only for a frame that passes.

    pymavlink (2.4.50) records a stream's timestamp before it verifies the signature, so one
    forged frame with the FCU's link id and a timestamp far ahead would make every genuine
    frame after it "old" and blind the bridge until the FCU's clock caught up. Here a refused
    frame leaves the stream's timestamp as it was."""

    def checked(msgbuf, src_system: int, src_component: int) -> bool:
        stamps = mav.signing.stream_timestamps
        key = (msgbuf[-13], src_system, src_component)  # (link id, system, component)
        before = stamps.get(key)
        if check_signature(msgbuf, src_system, src_component):
            return True
        if before is None:
            stamps.pop(key, None)
        else:
            stamps[key] = before
        return False

    return checked


def device_and_baud(connection_url: str, default_baud: int) -> tuple[str, int]:
    """'serial:/dev/ttyACM0:921600' -> ('/dev/ttyACM0', 921600); others pass through."""
    if connection_url.startswith("serial:"):
        rest = connection_url[len("serial:"):]
        device, sep, baud = rest.rpartition(":")
        if sep and baud.isdigit():
            return device, int(baud)
        return rest, default_baud
    return connection_url, default_baud


class MavlinkLink:
    def __init__(self, connection_url: str, system_id: int, component_id: int, baud: int = 921600):
        device, baud = device_and_baud(connection_url, baud)
        # autoreconnect: serial and TCP links reopen after an FCU reboot or cable glitch.
        self._conn = mavutil.mavlink_connection(device, baud=baud, source_system=system_id,
                                                source_component=component_id, autoreconnect=True)
        if hasattr(self._conn, "retries"):
            # pymavlink retries a TCP reconnect 6 times with 1 s sleeps inside
            # recv(): that would freeze the node. One quick attempt per read
            # instead; a failure is a counted transport error.
            self._conn.retries = 0
        self._src = (system_id, component_id)
        self.mav = self._new_protocol()
        self.stats: Counter[str] = Counter()
        self._badsig_seen = 0
        self._skip_reads = 0

    def _new_protocol(self, signing=None, seq: int = 0):
        mav = mavlink.MAVLink(self._conn, srcSystem=self._src[0], srcComponent=self._src[1])
        mav.robust_parsing = True
        mav.check_signature = _timestamp_only_if_signed(mav.check_signature, mav)
        if signing is not None:
            mav.signing = signing
        mav.seq = seq
        # Stop mavutil from switching protocol objects on the first byte it reads.
        self._conn.mav = mav
        self._conn.first_byte = False
        self._conn.WIRE_PROTOCOL_VERSION = "2.0"
        return mav

    # --- signing
    def enable_signing(self, key: bytes, link_id: int, accept_unsigned: bool, now_unix_s: float) -> None:
        if len(key) != 32:
            raise ValueError("MAVLink 2 signing key must be 32 bytes")
        s = self.mav.signing
        s.secret_key = key
        s.sign_outgoing = True
        s.link_id = link_id
        s.timestamp = int(max(0.0, now_unix_s - SIGNING_EPOCH_UNIX_S) * 1e5)
        s.allow_unsigned_callback = self._accept_unsigned if accept_unsigned else None

    def _accept_unsigned(self, mav, msg_id: int) -> bool:
        # pymavlink calls this for unsigned *and* wrongly signed frames; a
        # wrong signature has just bumped badsig_count: refuse those.
        bad = mav.signing.badsig_count
        wrongly_signed = bad != self._badsig_seen
        self._badsig_seen = bad
        return not wrongly_signed

    # --- receive
    def feed(self, data: bytes) -> list:
        """Parse raw bytes; returns the valid messages, counts everything else."""
        self.stats["bytes"] += len(data)
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink raises many types on hostile input
            self.stats["parser_exceptions"] += 1
            self.mav = self._new_protocol(self.mav.signing, self.mav.seq)
            return []
        good = []
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                reason = str(getattr(m, "reason", ""))
                self.stats["bad_signature" if "signature" in reason else "bad_data"] += 1
            elif m.get_msgId() < 0 or m.get_type().startswith("UNKNOWN"):
                self.stats["unknown_message"] += 1
            else:
                self.stats["messages"] += 1
                good.append(m)
        return good

    def read(self) -> list:
        """Drain what the transport has now (non-blocking) and parse it.

        After a transport error (a TCP peer gone, a serial port unplugged) the
        next ``READS_SKIPPED_AFTER_ERROR`` calls do nothing, so reconnect
        attempts are spaced out instead of made on every poll.
        """
        if self._skip_reads > 0:
            self._skip_reads -= 1
            return []
        out = []
        for _ in range(MAX_READS_PER_POLL):
            try:
                data = self._conn.recv(4096)
            except OSError:
                self.stats["transport_errors"] += 1
                self._skip_reads = READS_SKIPPED_AFTER_ERROR
                break
            if not data:
                break
            out.extend(self.feed(bytes(data)))
        return out

    # --- send
    def send(self, msg) -> bool:
        """Send one message; False (counted, never raised) if it cannot be packed or written.

        pymavlink raises OverflowError for a float beyond float32 and struct.error for an
        integer out of its field's range: the caller's checks should have caught both, this is
        the last line so that no value can take the node down."""
        try:
            self.mav.send(msg)
        except OSError:
            self.stats["transport_errors"] += 1
            return False
        except (OverflowError, struct.error, ValueError, TypeError):
            self.stats["encode_errors"] += 1
            return False
        self.stats["sent"] += 1
        return True

    def send_heartbeat(self) -> bool:
        return self.send(self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
            mavlink.MAV_STATE_ACTIVE))

    def send_attitude_target(self, target: AttitudeTarget, time_boot_ms: int, system: int,
                             component: int) -> bool:
        return self.send(self.mav.set_attitude_target_encode(
            int(time_boot_ms) & 0xFFFFFFFF, system, component, target.type_mask, target.q_wxyz,
            0.0, 0.0, 0.0, target.thrust))

    def send_landing_target(self, target: LandingTarget, time_usec: int) -> bool:
        return self.send(self.mav.landing_target_encode(
            max(0, int(time_usec)), 0, target.frame, target.angle_x_rad, target.angle_y_rad,
            target.distance_m, 0.0, 0.0, target.x_m, target.y_m, target.z_m, [1.0, 0.0, 0.0, 0.0],
            target.target_type, target.position_valid))

    def send_timesync_reply(self, our_time_ns: int, request_ts1: int) -> bool:
        return self.send(self.mav.timesync_encode(max(1, int(our_time_ns)), int(request_ts1)))

    def send_command_long(self, system: int, component: int, command: int, *params: float) -> bool:
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        return self.send(self.mav.command_long_encode(system, component, command, 0, *p))

    def fileno(self) -> int | None:
        """The transport's file descriptor, for select() (None if it has none right now)."""
        port = getattr(self._conn, "port", None)  # the socket / serial port, replaced on reconnect
        try:
            fd = port.fileno() if hasattr(port, "fileno") else getattr(self._conn, "fd", None)
        except (OSError, ValueError):
            return None
        return fd if isinstance(fd, int) and fd >= 0 else None

    def close(self) -> None:
        try:
            self._conn.close()
        except OSError:
            pass
