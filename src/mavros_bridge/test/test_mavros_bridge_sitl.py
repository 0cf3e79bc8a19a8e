"""The installed bridge against a real autopilot: ArduCopter SITL on loopback (issue 15, item 7).

Runs when ``ARDUPILOT_SITL`` names an ``arducopter`` SITL binary (its defaults
``copter.parm`` beside it, or ``ARDUPILOT_SITL_DEFAULTS``); skipped otherwise.
One SITL per module (``mavros_bridge.sitl``: fresh scratch directory, own
process group, killed at the end); one bridge per test (``start_node``, the
installed node with the installed params file, own ROS domain), so each test
sees a bridge connecting to an FCU that is already up. The tests run in file
order and the vehicle carries over: link and arm refusal before the EKF
origin, then the streams, a takeoff, attitude setpoints in flight and a
precision landing on our LANDING_TARGET. A test run alone brings the vehicle
where it needs it (EKF origin, airborne). Checks go through ROS only (topics,
the bridge's services); pymavlink talks to SITL's SERIAL0 (the "GCS") only to
speed the EKF wait up and to record what the FCU said for failure messages.

What ArduCopter SITL does (this build: master 2025-05-02, 90700977c5; measured
with pymavlink alone, then with the bridge, on the shared 2-core machine):

* Ports. ``--serialN udpclient:127.0.0.1:PORT``: SITL sends to PORT, so the
  peer listens: the bridge ``connection_url:=udpin:127.0.0.1:PORT`` on
  SERIAL1 (channel 1: the link under test; SERIAL0 accepts unsigned MAVLink
  even with signing), the GCS ``udpin:127.0.0.1:PORT`` on SERIAL0. Both get
  everything (HEARTBEAT, STATUSTEXT, COMMAND_ACK); streams only on request,
  per channel (SET_MESSAGE_INTERVAL, ACKed ACCEPTED). By default SITL listens
  on TCP 0.0.0.0:5762/5763 (SERIAL1/2): the launcher sets the unused ones to
  ``none:``; its RC input (UDP, ``--rc-in-port``) always binds 0.0.0.0.
  A bridge stopping and a new one binding the same port later is fine.
* Timings at speedup 1: first HEARTBEAT 1.0 s after start (system 1,
  component 1, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA, STABILIZE);
  "EKF3 IMU0 origin set" at 20 s, but LOCAL_POSITION_NED (and arming) only
  from "EKF3 IMU0 is using GPS" at 41.6 s of FCU time (the same in every
  run). Requested rates are delivered exactly: ATTITUDE_QUATERNION 100 Hz,
  HIGHRES_IMU 100 Hz, LOCAL_POSITION_NED 50 Hz, DISTANCE_SENSOR 20 Hz.
* Speed-up. ``SIM_SPEEDUP`` can be set at run time (PARAM_SET, answered by
  PARAM_VALUE at once): 10 right after the first heartbeat brings the first
  LOCAL_POSITION_NED 4.0 s of wall time later (5: 8.1 s; 1: 41 s); set back
  to 1, FCU time runs at wall rate again (1.000 measured over 3 s). The
  bridge maps FCU time to ROS time and refuses a clock running at another
  rate, so no bridge runs while the speed-up is on (``ekf_origin`` fixture).
* Parameters (our own defaults file after copter.parm, so boot values, no
  reboot): ``PLND_ENABLED 1``, ``PLND_TYPE 1`` (MAVLink/companion backend;
  created at boot: set at run time it does nothing until a reboot, seen),
  ``RNGFND1_TYPE 100`` (SITL rangefinder; also boot-time), ``RNGFND1_MIN 0.2``,
  ``RNGFND1_MAX 30`` (metres in this version: DISTANCE_SENSOR min 20 cm, max
  3000 cm, orientation 25; it reads 0 cm on the ground, 493 cm at 5 m).
  ``ARMING_CHECK`` stays 1 (all checks: arming after the EKF origin passes),
  ``GUID_OPTIONS`` 0 (thrust = climb rate, the bridge's ``auto``),
  ``WPNAV_SPEED_UP`` 250 / ``_DN`` 150 (the bridge's 2.5 / 1.5 m/s),
  ``GUID_TIMEOUT`` 3 s, ``MOT_THST_HOVER`` 0.39, ``SIM_SPEEDUP`` run time.
* Arming before the EKF origin: COMMAND_ACK MAV_RESULT_FAILED (4) and
  STATUSTEXT CRITICAL (2) texts "Arm: <reason>" (the commanded check says
  "Arm:", the periodic one "PreArm: Need Position Estimate" every 30 s),
  one per failed check: at 1.6 s "Arm: System not initialised" (sent 0.1 ms
  *before* the ACK), at 3-5 s "Arm: Accels inconsistent", "Arm: EKF attitude
  is bad", "Arm: AHRS: not using configured AHRS type" (0.2-0.4 ms after the
  ACK), in GUIDED "Arm: Need Alt Estimate", "Arm: AHRS: waiting for home".
  At 1.05 s (the first heartbeat) FAILED came with no text at all.
* GUIDED (custom mode 4) is accepted before the EKF origin; arming in GUIDED
  after it: ACCEPTED + "Arming motors". MAV_CMD_NAV_TAKEOFF (param7 = 5 m)
  in GUIDED: ACCEPTED, 4.8 m after 7.4 s. Without NAV_TAKEOFF, a positive
  climb rate in SET_ATTITUDE_TARGET takes off too (``angle_control_run``:
  positive climb = takeoff), which is what this test does: the bridge's
  altitude setpoint is the whole takeoff. SET_ATTITUDE_TARGET is used in
  GUIDED and GUIDED_NOGPS (20), ignored elsewhere; type_mask 7, thrust 0.5 =
  hold altitude. At 5 m in GUIDED, 5 deg nose down (FRD pitch -5) for 3.5 s:
  3.6 m forward, 0.14 m sideways, altitude within 3 cm; 5 deg right roll:
  to the right. BRAKE (17) and LAND (9) ACCEPTED in flight.
* LANDING_TARGET (MAV_FRAME_BODY_FRD, position_valid 1, x/y/z = the target
  in FRD, distance = |x y z| > 0): "PrecLand: Target Found" (INFO) within
  20-60 ms of the first message, in any mode and even disarmed on the ground
  before the EKF origin, as long as the line of sight points down (z > 0)
  (PLND_ENABLED 1, PLND_TYPE 1); then "PrecLand: Init Complete" 2 s later,
  "PrecLand: Target Lost" (CRITICAL) 2 s after the last one, "PrecLand:
  Init Failed" if it stops within the first 2 s. LAND then steers to the
  target (PLND_XY_DIST_MAX 2.5 m: farther, it does not descend).
* ArduPilot routes MAVLink between its channels: the GCS's HEARTBEATs on
  SERIAL0 reach the bridge on SERIAL1 (counted ``telemetry.not_from_fcu``).

With the bridge (these tests, the whole module 69 s, load average 2-5):

* (a) connected ~1-2 s after the node starts; status autopilot "ardupilot",
  mode STABILIZE, disarmed; /quad/imu before the EKF origin, /quad/odom only
  after it (it needs LOCAL_POSITION_NED).
* (c) arm at FCU time ~5-8 s: ``success false``, ``"arm: MAV_RESULT_FAILED:
  Arm: Accels inconsistent; Arm: EKF attitude is bad; Arm: AHRS: EKF3 still
  initialising"`` (the texts vary with the time since boot), the same texts
  on /mavros_bridge/statustext at level 40 (MAV_SEVERITY_CRITICAL).
* EKF origin after 3.3-3.7 s at SIM_SPEEDUP 10 (FCU time 42.0 s).
* (b) rates from the stamps: odom 100, imu 100, range 20 Hz (requested 100,
  100, 20); the status' ``observed_hz`` the same (LOCAL_POSITION_NED 50).
* (d) GUIDED (``offboard_mode:=GUIDED``), arm ACCEPTED, the 5 m setpoint in
  climb_rate thrust: peak 6.3 m (the 1/s gain at 2.5 m/s overshoots by
  ~1.3 m), settled at 5.0-5.2 m 9.7 s after the takeoff began; /quad/range
  5.1 m at 5.2 m.
* (e) 5 deg of pitch (FLU, nose down) or roll (right side down) at the
  current yaw and altitude, after BRAKE at rest: 1 m/s gained in 1.6-1.7 s,
  1-2 deg from the expected ENU direction, altitude within 5 cm.
* (f) "PrecLand: Target Found" 10-30 ms after the first /landing_target/odom
  (level 20); LAND lands 0.01-0.02 m from a target placed 1.5 m north,
  disarmed 18-19 s after LAND from ~5 m.

Run: ``./dev exec python -m pytest src/mavros_bridge/test/test_mavros_bridge_sitl.py -q -s``
(``-s`` prints what was measured). About 70 s.
"""

from __future__ import annotations

import json
import math
import re
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from mavros_bridge.sitl import ArduCopterSitl, binary_from_env, defaults_for, unusable_reason
from nav_msgs.msg import Odometry
from precland_common.core.rotations import euler_from_quat, quat_from_euler, rotation_from_quat
from precland_common.ros.interfaces import (
    COMMAND_QOS,
    LANDING_TARGET_ODOM,
    QUAD_IMU,
    QUAD_ODOM,
    QUAD_RANGE,
    SENSOR_QOS,
    SETPOINT_ATT_ALT,
    STATE_QOS,
    WRENCH_CMD,
)
from precland_common.ros.services import call_service
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from rcl_interfaces.msg import Log
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, Range
from std_msgs.msg import Bool, String
from std_srvs.srv import SetBool, Trigger

from mavros_bridge import testing

REPO_ROOT = Path(__file__).resolve().parents[3]
BINARY = binary_from_env(bases=[REPO_ROOT])
SKIP_REASON = unusable_reason(BINARY, bases=[REPO_ROOT])
pytestmark = pytest.mark.skipif(SKIP_REASON is not None, reason=SKIP_REASON or "")

SITL_PARAMS = {"PLND_ENABLED": 1, "PLND_TYPE": 1, "RNGFND1_TYPE": 100, "RNGFND1_MIN": 0.2,
               "RNGFND1_MAX": 30}
EKF_SPEEDUP = 10.0  # SIM_SPEEDUP while waiting for the EKF origin (no bridge runs meanwhile)
HOME_HEADING_DEG = 353.0  # SITL's default home (CMAC), heading: NED yaw -7 deg = ENU yaw 97 deg
TAKEOFF_ALT_M = 5.0
TILT_RAD = math.radians(5.0)
HOVER_N = 2.68 * 9.81
REQUESTED_HZ = {"odom": 100.0, "imu": 100.0, "range": 20.0}  # the installed params file
ARM_REASON = re.compile(r"\b(Pre)?Arm: \S")
# /mavros_bridge/statustext: events, reliable, keep last 100 (the bridge's README).
STATUSTEXT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
LOG_INFO, LOG_ERROR = Log.INFO, Log.ERROR  # 20, 40: MAV_SEVERITY INFO, CRITICAL


# --- the FCU side: SITL and a pymavlink "GCS" on SERIAL0
class Gcs:
    """pymavlink on SITL's SERIAL0: parameters, and a record of what the FCU says (no vehicle control)."""

    def __init__(self, url: str):
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190,
                                               dialect="ardupilotmega")
        self.lock = threading.Lock()
        self.texts: list[tuple[float, int, str]] = []  # (monotonic s, severity, text)
        self.heartbeat = None
        self.position = None  # latest LOCAL_POSITION_NED
        self.first_position_s: float | None = None
        self.params: dict[str, tuple[float, float]] = {}  # name -> (monotonic s, value)
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=f, daemon=True) for f in (self._read, self._beat)]
        for th in self._threads:
            th.start()

    def _send(self, fn, *args):
        with self.lock:
            fn(*args)

    def _beat(self):
        while not self._stop.wait(1.0):
            self._send(self.conn.mav.heartbeat_send, mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                       0, 0, 0)

    def _read(self):
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.1)
            except OSError:  # ICMP "port unreachable" from an earlier send; go on
                continue
            if msg is None or msg.get_srcSystem() != 1 or msg.get_srcComponent() != 1:
                continue
            now, mtype = time.monotonic(), msg.get_type()
            if mtype == "STATUSTEXT":
                self.texts.append((now, msg.severity, msg.text))
            elif mtype == "HEARTBEAT":
                self.heartbeat = msg
            elif mtype == "LOCAL_POSITION_NED":
                self.position = msg
                if self.first_position_s is None:
                    self.first_position_s = now
            elif mtype == "PARAM_VALUE":
                self.params[msg.param_id] = (now, msg.param_value)

    @staticmethod
    def wait(predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.02)
        return bool(predicate())

    def request_interval(self, msg_id: int, rate_hz: float) -> None:
        self._send(self.conn.mav.command_long_send, 1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                   msg_id, 1e6 / rate_hz, 0, 0, 0, 0, 0)

    def set_param(self, name: str, value: float, timeout_s: float = 10.0) -> bool:
        """PARAM_SET until PARAM_VALUE confirms the value."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self._send(self.conn.mav.param_set_send, 1, 1, name.encode(), float(value),
                       mavlink.MAV_PARAM_TYPE_REAL32)
            if self.wait(lambda: abs(self.params.get(name, (0, math.nan))[1] - value) < 1e-6, 1.0):
                return True
        return False

    def recent_texts(self, n: int = 15) -> str:
        return "\n".join(f"  [{s}] {t}" for _, s, t in self.texts[-n:])

    def close(self):
        self._stop.set()
        for th in self._threads:
            th.join(2.0)
        self.conn.close()


class Vehicle:
    def __init__(self, sitl: ArduCopterSitl, gcs: Gcs):
        self.sitl, self.gcs = sitl, gcs
        self.ekf_origin_wall_s: float | None = None  # how long the speeded-up wait took

    @property
    def ekf_origin(self) -> bool:
        return self.gcs.first_position_s is not None

    def describe(self) -> str:
        return f"SITL said lately:\n{self.gcs.recent_texts()}\nSITL console:\n{self.sitl.output(1500)}"


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """ArduCopter SITL on loopback, up (first heartbeat), the EKF origin not awaited."""
    sitl = ArduCopterSitl(BINARY, [defaults_for(BINARY, bases=[REPO_ROOT])], params=SITL_PARAMS,
                          speedup=1.0, workdir=tmp_path_factory.mktemp("arducopter"))
    t0 = time.monotonic()
    sitl.start()
    gcs = Gcs(sitl.gcs_url)
    try:
        assert gcs.wait(lambda: gcs.heartbeat is not None, 30.0), f"no SITL heartbeat:\n{sitl.output()}"
        print(f"\n[sitl] first heartbeat {time.monotonic() - t0:.2f} s after start: "
              f"{' '.join(sitl.command())}")
        gcs.request_interval(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 2.0)
        yield Vehicle(sitl, gcs)
    finally:
        gcs.close()
        sitl.stop()
        assert not sitl.running()


@pytest.fixture(scope="module")
def ekf_origin(vehicle):
    """The vehicle with its EKF origin (LOCAL_POSITION_NED), the wait speeded up and SITL back at 1x."""
    gcs = vehicle.gcs
    if not vehicle.ekf_origin:
        t0 = time.monotonic()
        assert gcs.set_param("SIM_SPEEDUP", EKF_SPEEDUP), vehicle.describe()
        try:
            assert gcs.wait(lambda: vehicle.ekf_origin, 150.0), f"no EKF origin:\n{vehicle.describe()}"
        finally:
            assert gcs.set_param("SIM_SPEEDUP", 1.0), vehicle.describe()
        vehicle.ekf_origin_wall_s = time.monotonic() - t0
        print(f"\n[sitl] EKF origin (first LOCAL_POSITION_NED at FCU "
              f"{gcs.position.time_boot_ms / 1e3:.1f} s) "
              f"after {vehicle.ekf_origin_wall_s:.1f} s at SIM_SPEEDUP {EKF_SPEEDUP:g}")
    return vehicle


# --- the ROS side
class Harness:
    """In-test ROS side: the bridge's outputs recorded, its inputs published at 50 Hz."""

    def __init__(self, context, executor, spin):
        self.node = rclpy.create_node("sitl_test", context=context)
        self.executor, self.spin = executor, spin
        executor.add_node(self.node)
        n = self.node
        self.odom: deque[Odometry] = deque(maxlen=2000)
        self.imu: deque[Imu] = deque(maxlen=2000)
        self.range: deque[Range] = deque(maxlen=500)
        self.connected: list[bool] = []
        self.status: dict = {}
        self.texts: list[Log] = []
        n.create_subscription(Odometry, QUAD_ODOM, lambda m: self.odom.append(m), SENSOR_QOS)
        n.create_subscription(Imu, QUAD_IMU, lambda m: self.imu.append(m), SENSOR_QOS)
        n.create_subscription(Range, QUAD_RANGE, lambda m: self.range.append(m), SENSOR_QOS)
        n.create_subscription(Bool, "/mavros_bridge/connected", lambda m: self.connected.append(m.data),
                              STATE_QOS)
        n.create_subscription(String, "/mavros_bridge/status", self._on_status, STATE_QOS)
        n.create_subscription(Log, "/mavros_bridge/statustext", lambda m: self.texts.append(m),
                              STATUSTEXT_QOS)
        self.pub_sp = n.create_publisher(PoseStamped, SETPOINT_ATT_ALT, COMMAND_QOS)
        self.pub_wrench = n.create_publisher(WrenchStamped, WRENCH_CMD, COMMAND_QOS)
        self.pub_target = n.create_publisher(Odometry, LANDING_TARGET_ODOM, COMMAND_QOS)
        self.setpoint = None  # (q_xyzw, z) or None: nothing published
        self.target_W = None  # target position in map (ENU); published relative to the vehicle
        self._clients = {}
        n.create_timer(0.02, self._publish)

    def _on_status(self, msg):
        self.status = json.loads(msg.data)

    def _publish(self):
        stamp = self.node.get_clock().now().to_msg()
        if self.setpoint is not None:
            q, z = self.setpoint
            sp = PoseStamped()
            sp.header.stamp, sp.header.frame_id = stamp, "map"
            sp.pose.position.z = float(z)
            o = sp.pose.orientation
            o.x, o.y, o.z, o.w = (float(c) for c in q)
            self.pub_sp.publish(sp)
            w = WrenchStamped()
            w.header.stamp, w.header.frame_id = stamp, "base_link"
            w.wrench.force.z = HOVER_N
            self.pub_wrench.publish(w)
        if self.target_W is not None and self.odom:
            r = np.asarray(self.target_W) - position(self.odom[-1])
            t = Odometry()
            t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, "quad_enu", "landing_target"
            p = t.pose.pose.position
            p.x, p.y, p.z = (float(c) for c in r)
            self.pub_target.publish(t)

    def until(self, predicate, timeout_s: float) -> bool:
        return self.spin(self.executor, predicate, timeout_s)

    def call(self, srv_type, name: str, request, timeout_s: float = 15.0):
        if name not in self._clients:
            self._clients[name] = self.node.create_client(srv_type, name)
        return call_service(self._clients[name], request, self.until, ready_timeout_s=15.0,
                            answer_timeout_s=timeout_s, attempts=1)  # commands to the FCU: sent once

    def texts_matching(self, pattern) -> list[Log]:
        return [m for m in self.texts if re.search(pattern, m.msg)]

    def hold_level(self, z: float | None = None):
        """Level setpoint at the current yaw and (default) altitude."""
        odom = self.odom[-1]
        self.setpoint = (quat_from_euler(0.0, 0.0, yaw(odom)), position(odom)[2] if z is None else z)


def position(odom: Odometry) -> np.ndarray:
    p = odom.pose.pose.position
    return np.array([p.x, p.y, p.z])


def quat(odom: Odometry) -> np.ndarray:
    q = odom.pose.pose.orientation
    return np.array([q.x, q.y, q.z, q.w])


def yaw(odom: Odometry) -> float:
    return float(euler_from_quat(quat(odom))[2])


def velocity_W(odom: Odometry) -> np.ndarray:
    """twist.linear is body FLU (as the simulator's): rotated to map (ENU)."""
    v = odom.twist.twist.linear
    return rotation_from_quat(quat(odom)) @ np.array([v.x, v.y, v.z])


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def rate_hz(msgs) -> float:
    """Rate from the stamps (the FCU's sample times): independent of this process's scheduling."""
    stamps = sorted(stamp_s(m) for m in msgs)
    return (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 and stamps[-1] > stamps[0] else 0.0


def start_bridge(start_node, vehicle, *params: str):
    """The node as a user runs it on the SITL link; a generous input timeout, so that a stalled test
    process cannot trip the bridge's failsafe."""
    return testing.start_bridge(start_node, vehicle.sitl.link_url, "setpoint_timeout_s:=1.0",
                                "offboard_mode:=GUIDED", *params)


@pytest.fixture
def bridge(vehicle, start_node, rclpy_context, executor, spin):
    """This test's bridge on SITL's SERIAL1 and the harness, once the bridge reports the FCU."""
    proc = start_bridge(start_node, vehicle)
    h = Harness(rclpy_context, executor, spin)
    h.proc, h.vehicle = proc, vehicle
    ok = h.until(lambda: h.status.get("connected") and h.status.get("autopilot") == "ardupilot", 30.0)
    assert ok, f"bridge never connected: {h.status}\n{proc.output()}\n{vehicle.describe()}"
    yield h
    h.setpoint = h.target_W = None
    assert proc.poll() is None, f"the bridge died:\n{proc.output()}"


def fly_guided(h: Harness, altitude_m: float = TAKEOFF_ALT_M):
    """Airborne in GUIDED at about ``altitude_m``, flying our setpoints (takes off if needed)."""
    assert h.until(lambda: len(h.odom) > 0, 20.0), f"no /quad/odom: {h.status}"
    h.hold_level(altitude_m)
    assert h.until(lambda: h.status.get("streaming"), 10.0), f"setpoint stream not started: {h.status}"
    res = h.call(Trigger, "/mavros_bridge/set_mode/offboard", Trigger.Request())
    assert res.success and res.message.startswith("GUIDED"), res.message
    assert h.until(lambda: h.status.get("mode") == "GUIDED", 10.0), h.status
    if not h.status.get("armed"):
        res = h.call(SetBool, "/mavros_bridge/arm", SetBool.Request(data=True))
        assert res.success and "ACCEPTED" in res.message, f"{res.message}\n{h.vehicle.describe()}"
    # The bridge's climb_rate thrust closes the altitude on /quad/odom (climb = 1/s x error, at most
    # 2.5 m/s): it overshoots a 5 m step by ~1.3 m (seen), then settles.
    def settled():
        odom = h.odom[-1]
        return abs(position(odom)[2] - altitude_m) < 0.5 and abs(velocity_W(odom)[2]) < 0.3

    assert h.until(settled, 60.0), \
        f"not at {altitude_m} m: z = {position(h.odom[-1])[2]:.2f}, {h.status}\n{h.vehicle.describe()}"


def brake(h: Harness):
    """The bridge's hold service (BRAKE) until the vehicle is at rest, then GUIDED again, level."""
    res = h.call(Trigger, "/mavros_bridge/set_mode/hold", Trigger.Request())
    assert res.success and res.message.startswith("BRAKE"), res.message
    assert h.until(lambda: h.status.get("mode") == "BRAKE", 10.0), h.status
    assert h.until(lambda: np.linalg.norm(velocity_W(h.odom[-1])[:2]) < 0.3, 20.0)
    h.hold_level()
    res = h.call(Trigger, "/mavros_bridge/set_mode/offboard", Trigger.Request())
    assert res.success, res.message
    assert h.until(lambda: h.status.get("mode") == "GUIDED", 10.0), h.status


# --- the tests, in flight order
def test_link_to_arducopter(vehicle, bridge):
    """(a) HEARTBEAT from SITL on SERIAL1: connected, autopilot ardupilot, its mode and state."""
    h = bridge
    assert h.until(lambda: h.connected and h.connected[-1] is True, 10.0), h.connected
    s = h.status
    assert (s["connected"], s["autopilot"]) == (True, "ardupilot"), s
    # Mode and arming state as the FCU's HEARTBEAT says (seen on SERIAL0): STABILIZE, disarmed at boot.
    hb = vehicle.gcs.heartbeat
    fcu_mode = mavutil.mode_mapping_acm.get(hb.custom_mode)
    fcu_armed = bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert h.until(lambda: (h.status.get("mode"), h.status.get("armed")) == (fcu_mode, fcu_armed), 5.0), \
        (h.status.get("mode"), h.status.get("armed"), fcu_mode, fcu_armed)
    # Attitude and IMU stream before the EKF origin; odometry needs LOCAL_POSITION_NED.
    assert h.until(lambda: len(h.imu) > 10, 15.0), f"no /quad/imu: {s}"
    print(f"\n[a] status before the EKF origin: mode {s['mode']}, odom {len(h.odom)}, imu {len(h.imu)}")


def test_arm_refused_before_the_ekf_origin_with_the_fcus_reason(vehicle, bridge):
    """(c) /mavros_bridge/arm answers success false with the FCU's STATUSTEXT; the text is on the topic."""
    h = bridge
    if vehicle.ekf_origin:
        pytest.skip("this SITL already has its EKF origin (an earlier test of the module needed it), and "
                    "a refusal before the origin is only seen on a fresh SITL: the test runs when the "
                    "module runs in file order, as ./dev test does, or when it is run alone (-k arm_refused)")
    # The FCU up and streaming (at its first heartbeat, ~1 s, a refusal came with no text at all).
    assert h.until(lambda: len(h.imu) > 10, 15.0), f"no /quad/imu: {h.status}"
    res = h.call(SetBool, "/mavros_bridge/arm", SetBool.Request(data=True))
    assert not vehicle.ekf_origin
    print(f"\n[c] arm before the EKF origin -> {res.success}, {res.message!r}")
    assert not res.success
    assert res.message.startswith("arm: ") and "FAILED" in res.message, res.message
    assert ARM_REASON.search(res.message), f"no FCU reason in {res.message!r}\n{vehicle.describe()}"
    # The same text on /mavros_bridge/statustext: msg = the text, level from MAV_SEVERITY_CRITICAL.
    assert h.until(lambda: h.texts_matching(ARM_REASON), 5.0), \
        f"no 'Arm:' STATUSTEXT on /mavros_bridge/statustext: {[m.msg for m in h.texts]}"
    published = h.texts_matching(ARM_REASON)
    assert any(m.msg in res.message for m in published), ([m.msg for m in published], res.message)
    assert all(m.level == LOG_ERROR for m in published), [(m.msg, m.level) for m in published]
    # ... and it is what the FCU said (seen on SERIAL0 as well).
    said = {t for _, _, t in vehicle.gcs.texts}
    assert all(m.msg in said for m in published), (published, said)
    assert h.status.get("armed") is False


def test_telemetry_streams_at_the_requested_rates(ekf_origin, bridge):
    """(b) /quad/odom, /quad/imu, /quad/range from the real FCU: they arrive, rates > 20 % of requested."""
    h = bridge
    ok = h.until(lambda: len(h.odom) >= 200 and len(h.imu) >= 200 and len(h.range) >= 20, 30.0)
    assert ok, f"odom {len(h.odom)}, imu {len(h.imu)}, range {len(h.range)}: {h.status}"
    rates = {"odom": rate_hz(list(h.odom)[-150:]), "imu": rate_hz(list(h.imu)[-150:]),
             "range": rate_hz(list(h.range)[-20:])}
    observed = {k: v.get("observed_hz") for k, v in h.status.get("streams", {}).items()}
    print(f"\n[b] rates from stamps (Hz): { {k: round(v, 1) for k, v in rates.items()} }; "
          f"bridge observed_hz: {observed}")
    for name, got in rates.items():
        assert got > 0.2 * REQUESTED_HZ[name], f"{name} at {got:.1f} Hz, requested {REQUESTED_HZ[name]}"
    odom, imu = h.odom[-1], h.imu[-1]
    frames_ = (odom.header.frame_id, odom.child_frame_id, imu.header.frame_id)
    assert frames_ == ("map", "base_link", "base_link"), frames_
    if not h.status.get("armed"):
        # At rest on the ground (before the takeoff: at the origin), facing SITL's home heading,
        # the IMU's specific force up (FLU).
        assert abs(position(odom)[2]) < 0.5 and np.linalg.norm(velocity_W(odom)) < 0.3, position(odom)
        expected_yaw = math.pi / 2 - math.radians(HOME_HEADING_DEG - 360.0)
        assert abs(math.remainder(yaw(odom) - expected_yaw, 2 * math.pi)) < math.radians(15), \
            math.degrees(yaw(odom))
        a = imu.linear_acceleration
        assert abs(a.z - 9.81) < 1.0 and abs(a.x) < 1.0 and abs(a.y) < 1.0, (a.x, a.y, a.z)
    # Stamps are ROS time of the FCU's samples, not FCU boot time (~50 s here); loopback makes them a
    # few ms old, the bound only tolerates a starved test process (no wall-clock delay is asserted).
    age = h.node.get_clock().now().nanoseconds * 1e-9 - stamp_s(odom)
    assert -0.05 < age < 10.0, age


def test_guided_takeoff_on_the_altitude_setpoint(ekf_origin, bridge):
    """(d) GUIDED via ~/set_mode/offboard (offboard_mode GUIDED), ~/arm, then the altitude setpoint climbs."""
    h = bridge
    for role in ("offboard", "land", "hold"):
        assert h.node.create_client(Trigger, f"/mavros_bridge/set_mode/{role}").wait_for_service(10.0)
    assert h.until(lambda: len(h.odom) > 0, 20.0)
    z0 = position(h.odom[-1])[2]
    t0 = time.monotonic()
    fly_guided(h, TAKEOFF_ALT_M)
    odom = h.odom[-1]
    z = position(odom)[2]
    peak = max(position(m)[2] for m in h.odom)
    print(f"\n[d] took off from z {z0:.2f} to {z:.2f} m (peak {peak:.2f}) in {time.monotonic() - t0:.1f} s: "
          f"range {h.range[-1].range:.2f} m, mode {h.status.get('mode')}, armed {h.status.get('armed')}")
    assert h.status["armed"] is True and h.status["mode"] == "GUIDED"
    assert abs(z - TAKEOFF_ALT_M) < 0.5, z
    # The SITL rangefinder through the bridge: the height above the (flat) ground.
    assert h.until(lambda: h.range and abs(h.range[-1].range - position(h.odom[-1])[2]) < 0.7, 5.0), \
        (h.range[-1].range if h.range else None, z)


@pytest.mark.parametrize("name,roll,pitch,direction", [
    # FLU: +pitch about y (left) tips the nose down -> forward; +roll about x tips the right side down.
    ("nose down", 0.0, TILT_RAD, lambda psi: np.array([math.cos(psi), math.sin(psi)])),
    ("right side down", TILT_RAD, 0.0, lambda psi: np.array([math.sin(psi), -math.cos(psi)])),
])
def test_attitude_setpoint_moves_the_vehicle_the_tilted_way(ekf_origin, bridge, name, roll, pitch, direction):
    """(e) A few degrees of roll or pitch on /setpoint/attitude_altitude: /quad/odom accelerates that way."""
    h = bridge
    fly_guided(h)
    brake(h)  # at rest, GUIDED, level
    odom = h.odom[-1]
    psi, z_hold = yaw(odom), position(odom)[2]
    v0 = velocity_W(odom)[:2]
    expected = direction(psi)
    # Timed on the FCU's clock (the odometry's stamps: FCU time mapped to ROS time at rate 1),
    # not the wall clock: a loaded machine slows SITL, not the vehicle's response.
    t0_fcu_s = stamp_s(odom)
    h.setpoint = (quat_from_euler(roll, pitch, psi), z_hold)  # the altitude as it is: climb rate 0
    z_seen = []

    def moved():
        z_seen.append(position(h.odom[-1])[2])
        return float((velocity_W(h.odom[-1])[:2] - v0) @ expected) > 1.0

    ok = h.until(moved, 60.0)  # wall clock: only a stopped SITL takes this long
    dv = velocity_W(h.odom[-1])[:2] - v0
    took_fcu_s = stamp_s(h.odom[-1]) - t0_fcu_s
    h.hold_level()
    angle = math.degrees(math.acos(np.clip(dv @ expected / max(np.linalg.norm(dv), 1e-9), -1, 1)))
    print(f"\n[e] {name}: dv ENU {np.round(dv, 2)} after {took_fcu_s:.1f} s of FCU time, {angle:.0f} deg off "
          f"the expected {np.round(expected, 2)} (yaw ENU {math.degrees(psi):.0f} deg), "
          f"altitude {min(z_seen):.2f}..{max(z_seen):.2f} m")
    assert ok and took_fcu_s <= 15.0, \
        f"{name}: no 1 m/s towards {expected} in 15 s of FCU time ({took_fcu_s:.1f} s): dv {dv}; {h.status}"
    assert angle < 30.0, (name, dv, expected)
    assert max(abs(z - z_hold) for z in z_seen) < 1.5, (z_hold, min(z_seen), max(z_seen))
    assert h.status.get("mode") == "GUIDED", h.status
    brake(h)


def test_landing_target_found_and_precision_landing(ekf_origin, bridge):
    """(f) /landing_target/odom -> LANDING_TARGET: "PrecLand: Target Found", and LAND lands on it."""
    h = bridge
    fly_guided(h)
    p = position(h.odom[-1])
    h.target_W = p + np.array([0.0, 1.5, -p[2]])  # on the ground 1.5 m north of the vehicle
    t0 = time.monotonic()
    assert h.until(lambda: h.texts_matching(r"PrecLand: Target Found"), 10.0), \
        f"no 'PrecLand: Target Found' on /mavros_bridge/statustext: {[m.msg for m in h.texts]}; " \
        f"{h.status.get('counters')}\n{h.vehicle.describe()}"
    found = h.texts_matching(r"PrecLand: Target Found")[0]
    print(f"\n[f] '{found.msg}' (level {found.level}) {time.monotonic() - t0:.2f} s after the first target")
    assert found.level == LOG_INFO
    assert h.until(lambda: h.status.get("counters", {}).get("landing_target.sent", 0) > 0, 5.0), h.status
    # LAND (~/set_mode/land) uses precision landing (PLND_ENABLED): it lands on the target.
    res = h.call(Trigger, "/mavros_bridge/set_mode/land", Trigger.Request())
    assert res.success and res.message.startswith("LAND"), res.message
    assert h.until(lambda: h.status.get("mode") == "LAND", 10.0), h.status
    t_land = time.monotonic()
    assert h.until(lambda: h.status.get("armed") is False, 60.0), \
        f"not landed and disarmed: z {position(h.odom[-1])[2]:.2f}, {h.status}\n{h.vehicle.describe()}"
    miss = np.linalg.norm(position(h.odom[-1])[:2] - h.target_W[:2])
    print(f"[f] landed and disarmed {time.monotonic() - t_land:.1f} s after LAND, {miss:.2f} m from the "
          f"target (it started 1.5 m away)")
    assert miss < 0.5, miss
