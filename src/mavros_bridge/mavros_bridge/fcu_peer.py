"""A pretend flight controller on a MAVLink link, for tests, benchmarks and dry runs.

Built with pymavlink only (no ROS). It streams HEARTBEAT, ATTITUDE_QUATERNION,
LOCAL_POSITION_NED, HIGHRES_IMU and DISTANCE_SENSOR at PX4-like rates from a
settable vehicle state, answers COMMAND_LONG with COMMAND_ACK the way PX4 /
ArduCopter do (arm, set mode, message interval), and records every message it
receives with its arrival time. It runs in its own thread:

    peer = FcuPeer("udpout:127.0.0.1:14540", autopilot="px4")
    peer.start(); ...; peer.stop()

or from a shell, as a stand-in FCU for a dry run of the bridge:

    python -m mavros_bridge.fcu_peer udpout:127.0.0.1:14540 --autopilot ardupilot
"""

from __future__ import annotations

import threading
import time
from collections import Counter, defaultdict, deque
from dataclasses import dataclass, field

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from mavros_bridge.core.fcu import mode_command, mode_name
from mavros_bridge.core.link import MavlinkLink

AUTOPILOT_IDS = {"px4": mavlink.MAV_AUTOPILOT_PX4, "ardupilot": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA}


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


class FcuPeer:
    def __init__(self, url: str, autopilot: str = "px4", system_id: int = 1,
                 rates_hz: dict | None = None, boot_time_s: float = 100.0):
        self.link = MavlinkLink(url, system_id, 1)
        self.autopilot = autopilot
        self.mav_type = mavlink.MAV_TYPE_QUADROTOR
        self.state = PeerState()
        self.rates_hz = {"HEARTBEAT": 1.0, "ATTITUDE_QUATERNION": 100.0, "LOCAL_POSITION_NED": 50.0,
                         "HIGHRES_IMU": 100.0, "DISTANCE_SENSOR": 20.0}
        self.rates_hz.update(rates_hz or {})
        self.silent = False  # True: send nothing (link loss)
        self.deny_modes: set[str] = set()
        self.received: dict[str, list] = defaultdict(list)  # type -> [(arrival monotonic s, msg)]
        self.sent: Counter[str] = Counter()  # streamed (good) messages by type
        self.injected = 0  # messages sent through inject()
        self.lock = threading.Lock()
        self._outbox: deque = deque()  # (message, system, component), sent by the peer's thread
        self._boot_s = boot_time_s
        self._t0 = time.monotonic()
        self._next: dict[str, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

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

    def messages(self, mtype: str) -> list:
        with self.lock:
            return list(self.received[mtype])

    def clear(self, mtype: str) -> None:
        with self.lock:
            self.received[mtype].clear()

    def send_timesync_request(self) -> int:
        """TIMESYNC request as PX4 sends it (tc1 = 0, ts1 = our time in ns); returns ts1."""
        ts1 = int(self.boot_time_s() * 1e9)
        self.link.send(self.link.mav.timesync_encode(0, ts1))
        return ts1

    def send_raw(self, data: bytes) -> None:
        """Write bytes as they are (fuzzing)."""
        self.link.mav.file.write(data)

    def inject(self, msg, component_id: int | None = None, system_id: int | None = None) -> None:
        """Queue a message (from ``self.link.mav.*_encode``) for the peer's thread to send, as
        ours or as ``component_id`` / ``system_id`` (a gimbal, a second autopilot, a spoofer).

        Float fields must fit a float32 (pymavlink cannot pack 1e39; on the wire it is inf)."""
        self._outbox.append((msg, system_id, component_id))

    def pending(self) -> int:
        return len(self._outbox)

    # --- loop
    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            for m in self.link.read():
                self._on_message(m, now)
            self._send_injected()
            if not self.silent:
                for mtype, rate in self.rates_hz.items():
                    if rate <= 0.0:
                        continue
                    if now >= self._next.get(mtype, 0.0):
                        self._next[mtype] = max(self._next.get(mtype, now) + 1.0 / rate, now)
                        self.link.send(self._encode(mtype))
                        self.sent[mtype] += 1
            time.sleep(0.001)

    def _send_injected(self) -> None:
        for _ in range(200):  # at most this many per loop, so the good stream keeps its rate
            try:
                msg, system, component = self._outbox.popleft()
            except IndexError:
                return
            if system is None and component is None:
                self.link.send(msg)
            else:
                mav = self.link.mav
                other = mavlink.MAVLink(mav.file, srcSystem=mav.srcSystem if system is None else system,
                                        srcComponent=mav.srcComponent if component is None else component)
                try:
                    other.send(msg)
                except (OSError, OverflowError, ValueError):
                    pass
            self.injected += 1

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
        if mtype == "LOCAL_POSITION_NED":
            return mav.local_position_ned_encode(t_ms, *s.p_ned_m, *s.v_ned_mps)
        if mtype == "HIGHRES_IMU":
            return mav.highres_imu_encode(int(self.boot_time_s() * 1e6), *s.accel_frd_mps2, *s.gyro_frd_radps,
                                          0.0, 0.0, 0.0, 1013.0, 0.0, 0.0, 25.0, 0x3F)
        if mtype == "DISTANCE_SENSOR":
            return mav.distance_sensor_encode(t_ms, 10, 1200, s.distance_cm,
                                              mavlink.MAV_DISTANCE_SENSOR_LASER, 0, 25, 0)
        raise KeyError(mtype)

    def _on_message(self, m, now: float) -> None:
        with self.lock:
            self.received[m.get_type()].append((now, m))
        if m.get_type() == "COMMAND_LONG":
            self.link.send(self.link.mav.command_ack_encode(m.command, self._command_result(m), 0, 0,
                                                            m.get_srcSystem(), m.get_srcComponent()))

    def _command_result(self, m) -> int:
        if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.state.armed = m.param1 > 0.5
            return mavlink.MAV_RESULT_ACCEPTED
        if m.command == mavlink.MAV_CMD_DO_SET_MODE:
            for name in self._mode_names():
                if mode_command(self.autopilot, self.mav_type, name)[1:] == (m.param2, m.param3):
                    if name in self.deny_modes:
                        return mavlink.MAV_RESULT_DENIED
                    self.state.custom_mode = self._custom_mode(m)
                    return mavlink.MAV_RESULT_ACCEPTED
            return mavlink.MAV_RESULT_UNSUPPORTED
        if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return mavlink.MAV_RESULT_ACCEPTED
        return mavlink.MAV_RESULT_UNSUPPORTED

    def _mode_names(self) -> list[str]:
        if self.autopilot == "px4":
            return [*mavutil.px4_map, "PRECLAND"]
        return list(mavutil.mode_mapping_byname(self.mav_type))

    def _custom_mode(self, m) -> int:
        if self.autopilot == "px4":
            return (int(m.param2) << 16) | (int(m.param3) << 24)
        return int(m.param2)

    def mode(self) -> str:
        hb = self.link.mav.heartbeat_encode(
            self.mav_type, AUTOPILOT_IDS[self.autopilot], mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            self.state.custom_mode, 0)
        return mode_name(hb)


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Pretend flight controller on a MAVLink link.")
    ap.add_argument("url", nargs="?", default="udpout:127.0.0.1:14540")
    ap.add_argument("--autopilot", choices=sorted(AUTOPILOT_IDS), default="px4")
    args = ap.parse_args(argv)
    peer = FcuPeer(args.url, autopilot=args.autopilot).start()
    print(f"pretend {args.autopilot} FCU on {args.url}; Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(1.0)
            counts = {k: len(v) for k, v in sorted(peer.received.items())}
            print(f"mode {peer.mode()}, armed {peer.state.armed}, received {counts}", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        peer.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
