"""Fuzz the installed bridge from both sides (issue 16), with a pymavlink FCU peer on loopback UDP.

(a) ROS side: ``precland_common.testing.fuzz.FuzzRun`` on /setpoint/attitude_altitude,
    /quad/wrench_cmd and /landing_target/odom (good traffic, each message replaced by a seeded
    hostile copy with probability 1/2) while the peer streams telemetry. Every SET_ATTITUDE_TARGET
    and LANDING_TARGET the peer receives must be finite and in range, the node must stay up and
    good setpoints must come through again after the attack.
(b) FCU side: the peer interleaves hostile MAVLink (NaN/inf/float32-overflow/implausible values in
    ATTITUDE_QUATERNION, ATTITUDE, LOCAL_POSITION_NED, HIGHRES_IMU, SCALED_IMU, DISTANCE_SENSOR;
    times jumping; autopilot heartbeats from other components and systems) with its good stream.
    Every /quad/odom, /quad/imu and /quad/range must be finite and inside the envelope, the
    FCU-to-ROS offset must never move by more than its bound, the node must stay up and good
    telemetry must come back.

Rounds: ``PRECLAND_FUZZ_ROUNDS`` (``rounds_from_env``) or the defaults below (about 10 s each on a
2-core machine); both tests ``record()`` a report for the soak benchmark.
"""

import math
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from mavros_bridge.core import frames
from mavros_bridge.fcu_peer import FcuPeer
from mavros_bridge.testing import free_udp_port, start_bridge
from nav_msgs.msg import Odometry
from precland_common.core.envelope import Envelope
from precland_common.core.rotations import quat_from_euler
from precland_common.ros.interfaces import (
    COMMAND_QOS,
    LANDING_TARGET_ODOM,
    QUAD_IMU,
    QUAD_ODOM,
    QUAD_RANGE,
    SENSOR_QOS,
    SETPOINT_ATT_ALT,
    WRENCH_CMD,
)
from precland_common.testing.fuzz import FuzzRun, record, rounds_from_env
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, Range
from std_msgs.msg import String

ROS_SIDE_ROUNDS = rounds_from_env(1500)  # 3 messages per round
FCU_SIDE_ROUNDS = rounds_from_env(4000)  # 1 hostile MAVLink message per round
ENVELOPE = Envelope()  # the bridge runs with the defaults
MAX_ACCEL_MPS2 = 160.0  # telemetry_max_accel_mps2 default
FLOAT32_MAX = 3.4028234663852886e38
HOVER_N = 2.68 * 9.81
SETPOINT_Q = quat_from_euler(0.1, -0.05, 0.3)
TARGET_R = (0.5, 1.0, -2.0)


@pytest.fixture
def peer_at():
    peers = []

    def make(port):
        peer = FcuPeer(f"udpout:127.0.0.1:{port}", autopilot="px4", rates_hz={"HEARTBEAT": 4.0})
        s = peer.state
        s.q_NF_wxyz = frames.quat_wxyz_from_xyzw(quat_from_euler(0.05, -0.1, 0.4))
        s.rates_frd_radps, s.p_ned_m, s.v_ned_mps = [0.1, 0.2, 0.3], [3.0, 1.0, -2.0], [1.0, 0.5, -0.2]
        s.accel_frd_mps2, s.gyro_frd_radps = [0.1, 0.2, -9.81], [0.01, 0.02, 0.03]
        peers.append(peer)
        return peer.start()

    yield make
    for p in peers:
        p.stop()


def stamp_s(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def unit(q, tol=1e-3) -> bool:
    return abs(math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2) - 1.0) <= tol


def all_finite(*values) -> bool:
    return all(math.isfinite(float(v)) for v in values)


# --- checks of what the bridge publishes (None = fine)
def check_odom(m: Odometry):
    p, v, w, q = m.pose.pose.position, m.twist.twist.linear, m.twist.twist.angular, m.pose.pose.orientation
    if (m.header.frame_id, m.child_frame_id) != ("map", "base_link"):
        return f"odom frames {m.header.frame_id!r}/{m.child_frame_id!r}"
    if not all_finite(*vec(p), *vec(v), *vec(w), q.w, stamp_s(m.header)):
        return "odom: non-finite"
    if not unit(q):
        return "odom: quaternion not unit"
    why = ENVELOPE.state_violation(vec(p), vec(v), vec(w))
    return f"odom: {why}" if why else None


def check_imu(m: Imu):
    f, w, q = vec(m.linear_acceleration), vec(m.angular_velocity), m.orientation
    if not all_finite(*f, *w, q.x, q.y, q.z, q.w):
        return "imu: non-finite"
    if np.max(np.abs(f)) > MAX_ACCEL_MPS2 or np.max(np.abs(w)) > ENVELOPE.max_body_rate_radps:
        return f"imu: out of bounds f={f.tolist()} w={w.tolist()}"
    if m.orientation_covariance[0] != -1.0 and not unit(q):
        return "imu: orientation not unit"
    return None


def check_range(m: Range):
    if not all_finite(m.min_range, m.max_range, m.field_of_view):
        return "range: non-finite limits"
    if not 0.0 < m.field_of_view <= math.pi:
        return f"range: field of view {m.field_of_view}"
    if m.range != math.inf and not (math.isfinite(m.range) and m.min_range <= m.range <= m.max_range
                                    and m.range <= 200.0):
        return f"range: {m.range} (limits {m.min_range}, {m.max_range})"  # +inf = no return (REP 117)
    return None


def check_attitude_target(m):
    q = m.q
    if not all_finite(*q, m.thrust):
        return f"SET_ATTITUDE_TARGET non-finite {list(q)} {m.thrust}"
    if abs(math.sqrt(sum(c * c for c in q)) - 1.0) > 1e-3:
        return f"SET_ATTITUDE_TARGET quaternion norm {math.sqrt(sum(c * c for c in q))}"
    if not 0.0 <= m.thrust <= 1.0 or m.type_mask != 7:
        return f"SET_ATTITUDE_TARGET thrust {m.thrust} type_mask {m.type_mask}"
    return None


def check_landing_target(m):
    values = (m.x, m.y, m.z, m.distance, m.angle_x, m.angle_y)
    if not all_finite(*values):
        return f"LANDING_TARGET non-finite {values}"
    bound = ENVELOPE.max_abs_position_m + ENVELOPE.max_target_distance_m
    if max(abs(m.x), abs(m.y), abs(m.z)) > bound or not 0.0 < m.distance <= ENVELOPE.max_target_distance_m:
        return f"LANDING_TARGET out of bounds {values}"
    if max(abs(m.angle_x), abs(m.angle_y)) > math.pi:
        return f"LANDING_TARGET angles {m.angle_x}, {m.angle_y}"
    return None


# --- (a) ROS side
def good_setpoint(t_ns):
    m = PoseStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    m.header.frame_id = "map"
    m.pose.position.z = 2.0
    q = m.pose.orientation
    q.x, q.y, q.z, q.w = (float(c) for c in SETPOINT_Q)
    return m


def good_wrench(t_ns):
    m = WrenchStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    m.header.frame_id = "base_link"
    m.wrench.force.z = HOVER_N
    return m


def good_target(t_ns):
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    m.header.frame_id, m.child_frame_id = "quad_enu", "landing_target"
    p = m.pose.pose.position
    p.x, p.y, p.z = TARGET_R
    m.pose.pose.orientation.w = 1.0
    return m


def test_ros_side_fuzz(start_node, rclpy_context, executor, spin, peer_at):
    port = free_udp_port()
    proc = start_bridge(start_node, port)
    node = rclpy.create_node("fuzz_ros_side", context=rclpy_context)
    executor.add_node(node)
    peer = peer_at(port)
    fz = FuzzRun(node, executor, spin,
                 inputs={SETPOINT_ATT_ALT: (PoseStamped, COMMAND_QOS, good_setpoint),
                         WRENCH_CMD: (WrenchStamped, COMMAND_QOS, good_wrench),
                         LANDING_TARGET_ODOM: (Odometry, COMMAND_QOS, good_target)},
                 outputs={QUAD_ODOM: (Odometry, SENSOR_QOS, check_odom)}, seed=16)
    assert spin(executor, lambda: len(fz.outputs[QUAD_ODOM]) > 10, 20.0), proc.output()
    assert fz.wait_matched()
    fz.recover(100, QUAD_ODOM)  # good traffic: the stream starts
    assert spin(executor, lambda: peer.messages("SET_ATTITUDE_TARGET") and peer.messages("LANDING_TARGET"),
                10.0), proc.output()

    t0 = time.monotonic()
    fz.attack(ROS_SIDE_ROUNDS)
    attack_s = time.monotonic() - t0
    assert proc.poll() is None, proc.output()
    n_sat, n_lt = len(peer.messages("SET_ATTITUDE_TARGET")), len(peer.messages("LANDING_TARGET"))
    recovered_odom = fz.recover(100, QUAD_ODOM)
    # Good setpoints and targets come through again, with the good values.
    assert spin(executor, lambda: len(peer.messages("SET_ATTITUDE_TARGET")) > n_sat + 5
                and len(peer.messages("LANDING_TARGET")) > n_lt, 10.0)
    last = peer.messages("SET_ATTITUDE_TARGET")[-1][1]
    expected_q = frames.quat_wxyz_from_xyzw(frames.quat_ned_frd_from_enu_flu(SETPOINT_Q))
    assert np.allclose(last.q, expected_q, atol=1e-6) and last.thrust == pytest.approx(0.5, abs=1e-6)
    lt = peer.messages("LANDING_TARGET")[-1][1]
    assert lt.distance == pytest.approx(math.dist(TARGET_R, (0, 0, 0)), abs=1e-5)

    fcu_violations = [why for mtype, check in (("SET_ATTITUDE_TARGET", check_attitude_target),
                                               ("LANDING_TARGET", check_landing_target))
                      for _, m in peer.messages(mtype) if (why := check(m)) is not None]
    report = fz.report()
    report.update({"duration_s": round(attack_s, 2), "recovered_odom": recovered_odom,
                   "fcu_received": {t: len(peer.messages(t))
                                    for t in ("SET_ATTITUDE_TARGET", "LANDING_TARGET")},
                   "fcu_violations": fcu_violations[:20], "crashed": proc.poll() is not None})
    record("mavros_bridge_ros_side", report, proc)
    print(f"ros side: {report['good']} good + {report['hostile']} hostile in {attack_s:.1f} s, "
          f"outputs {report['outputs']}, FCU got {report['fcu_received']}")
    assert report["hostile"] > ROS_SIDE_ROUNDS  # ~1.5 per round
    assert report["violations"] == [] and fcu_violations == [], (report["violations"][:5], fcu_violations[:5])
    assert proc.poll() is None, proc.output()


# --- (b) FCU side
HOSTILE_FLOATS = (math.nan, math.inf, -math.inf, 1e39, -1e39, 3e38, -3e38, 1e30, 1e6, -1e6, 5e-324)
TIME_JUMPS_S = (0.9, 3600.0, 1e6, -0.5, -3600.0, -1e6)


def f32(v: float) -> float:
    """What a float32 field carries: beyond FLOAT32_MAX is +-inf on the wire (pymavlink cannot pack it)."""
    return math.copysign(math.inf, v) if math.isfinite(v) and abs(v) > FLOAT32_MAX else v


class HostileFcu:
    """Seeded hostile MAVLink messages built from the peer's good state."""

    KINDS = ("attitude_quaternion", "attitude", "local_position_ned", "highres_imu", "scaled_imu",
             "distance_sensor", "time_jump", "heartbeat_other")

    def __init__(self, peer: FcuPeer, seed: int):
        self.peer, self.mav, self.rng = peer, peer.link.mav, np.random.default_rng(seed)
        self.by_kind: dict[str, int] = {}

    def _bad(self, good: list[float], n_max: int = 2) -> list[float]:
        out = list(good)
        for i in self.rng.choice(len(out), size=int(self.rng.integers(1, n_max + 1)), replace=False):
            out[int(i)] = f32(HOSTILE_FLOATS[int(self.rng.integers(len(HOSTILE_FLOATS)))])
        return out

    def _t_ms(self, jump_s: float = 0.0) -> int:
        return int(min(max(0.0, self.peer.boot_time_s() + jump_s), 2**32 / 1e3 - 1) * 1e3)

    def next(self):
        """(message, (system id, component id) or None, kind)."""
        kind = self.KINDS[int(self.rng.integers(len(self.KINDS)))]
        s, mav = self.peer.state, self.mav
        if kind == "attitude_quaternion":
            if self.rng.random() < 0.3:
                q = [[0.0] * 4, [5e-324, 0.0, 0.0, 5e-324], [0.5, 0.5, 0.0, 0.0], [1e30, 0.0, 0.0, 1.0]][
                    int(self.rng.integers(4))]
                msg = mav.attitude_quaternion_encode(self._t_ms(), *q, *s.rates_frd_radps)
            else:
                values = self._bad(s.q_NF_wxyz + s.rates_frd_radps)
                msg = mav.attitude_quaternion_encode(self._t_ms(), *values)
        elif kind == "attitude":
            msg = mav.attitude_encode(self._t_ms(), *self._bad([0.05, -0.1, 0.4] + s.rates_frd_radps))
        elif kind == "local_position_ned":
            msg = mav.local_position_ned_encode(self._t_ms(), *self._bad(s.p_ned_m + s.v_ned_mps))
        elif kind == "highres_imu":
            good = s.accel_frd_mps2 + s.gyro_frd_radps + [0.2, 0.0, 0.4, 1013.0, 0.0, 0.0, 25.0]
            msg = mav.highres_imu_encode(int(self.peer.boot_time_s() * 1e6), *self._bad(good, 3), 0x3F)
        elif kind == "scaled_imu":
            values = [int(v) for v in self.rng.choice([-32768, 32767, 0, -1000, 30000], size=9)]
            msg = mav.scaled_imu_encode(self._t_ms(), *values)
        elif kind == "distance_sensor":
            variant = int(self.rng.integers(4))
            dist, lo, hi = [(65535, 10, 1200), (150, 1200, 10), (1500, 10, 1200), (60000, 10, 65000)][variant]
            fov = f32(HOSTILE_FLOATS[int(self.rng.integers(len(HOSTILE_FLOATS)))])
            quat = self._bad([1.0, 0.0, 0.0, 0.0])
            msg = mav.distance_sensor_encode(self._t_ms(), lo, hi, dist, mavlink.MAV_DISTANCE_SENSOR_LASER, 0,
                                             25, 0, horizontal_fov=fov, quaternion=quat)
        elif kind == "time_jump":  # good values, FCU time jumping
            jump = float(TIME_JUMPS_S[int(self.rng.integers(len(TIME_JUMPS_S)))])
            which = int(self.rng.integers(3))
            if which == 0:
                msg = mav.attitude_quaternion_encode(self._t_ms(jump), *s.q_NF_wxyz, *s.rates_frd_radps)
            elif which == 1:
                msg = mav.local_position_ned_encode(self._t_ms(jump), *s.p_ned_m, *s.v_ned_mps)
            else:
                t_us = int(max(0.0, self.peer.boot_time_s() + jump) * 1e6)
                msg = mav.highres_imu_encode(t_us, *s.accel_frd_mps2, *s.gyro_frd_radps,
                                             0.0, 0.0, 0.0, 1013.0, 0.0, 0.0, 25.0, 0x3F)
        else:  # an autopilot heartbeat from another component of our system, or another system
            autopilots = (mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_AUTOPILOT_PX4)
            autopilot = autopilots[int(self.rng.integers(2))]
            custom_mode = int(self.rng.integers(2**32))
            msg = mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, autopilot, 0, custom_mode,
                                       mavlink.MAV_STATE_ACTIVE)
            self.by_kind[kind] = self.by_kind.get(kind, 0) + 1
            if self.rng.random() < 0.5:
                return msg, (None, int(self.rng.choice([0, 2, 154, 190]))), kind
            return msg, (7, 1), kind  # the same component id, another system
        self.by_kind[kind] = self.by_kind.get(kind, 0) + 1
        return msg, None, kind


def true_offset_s(peer: FcuPeer) -> float:
    """ROS (system) time minus the peer's FCU boot time: what the bridge must estimate."""
    return (time.time() - time.monotonic()) + peer._t0 - peer._boot_s


def test_fcu_side_fuzz(start_node, rclpy_context, executor, spin, peer_at):
    import json

    port = free_udp_port()
    proc = start_bridge(start_node, port)
    node = rclpy.create_node("fuzz_fcu_side", context=rclpy_context)
    executor.add_node(node)
    outputs = {"odom": [], "imu": [], "range": []}
    violations: list[str] = []
    statuses: list[dict] = []
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)  # SENSOR_QOS, deeper

    def collector(key, check):
        def on_msg(m):
            outputs[key].append(m)
            why = check(m)
            if why is not None:
                violations.append(why)
        return on_msg

    node.create_subscription(Odometry, QUAD_ODOM, collector("odom", check_odom), deep)
    node.create_subscription(Imu, QUAD_IMU, collector("imu", check_imu), deep)
    node.create_subscription(Range, QUAD_RANGE, collector("range", check_range), deep)
    node.create_subscription(String, "/mavros_bridge/status", lambda m: statuses.append(json.loads(m.data)),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    peer = peer_at(port)
    assert spin(executor, lambda: all(len(v) > 5 for v in outputs.values()), 20.0), proc.output()
    sent_before = sum(peer.sent.values())
    hostile = HostileFcu(peer, seed=16)
    t0 = time.monotonic()
    for i in range(FCU_SIDE_ROUNDS):
        msg, source, _ = hostile.next()
        system, component = source or (None, None)
        peer.inject(msg, component_id=component, system_id=system)
        if i % 10 == 9:  # pace (~10 per 15 ms): interleaved with the good stream, not a flood
            spin(executor, lambda: peer.pending() < 20, 5.0, step_s=0.002)
            spin(executor, lambda: False, 0.015, step_s=0.005)
    assert spin(executor, lambda: peer.pending() == 0, 10.0)
    attack_s = time.monotonic() - t0
    assert proc.poll() is None, proc.output()
    assert violations == [], (len(violations), violations[:5])
    # Good telemetry comes back: fresh odometry with the peer's good values.
    n = {k: len(v) for k, v in outputs.items()}
    assert spin(executor, lambda: all(len(outputs[k]) > n[k] + 10 for k in n), 10.0), proc.output()
    recovered = sum(len(outputs[k]) - n[k] for k in n)
    assert np.allclose(vec(outputs["odom"][-1].pose.pose.position), [1.0, 3.0, 2.0], atol=1e-5)
    # The FCU-to-ROS offset never left its bound (time_outlier_s 0.05 s + loopback delay) during the attack.
    truth = true_offset_s(peer)
    offsets = [st["fcu_time_offset_s"] for st in statuses if st.get("fcu_time_offset_s") is not None]
    worst = max(abs(o - truth) for o in offsets)
    assert worst < 0.06, (worst, offsets[-5:])
    assert spin(executor, lambda: statuses[-1].get("rejected", {}).get("heartbeat.not_fcu"), 5.0)
    last = statuses[-1]
    report = {"good": sum(peer.sent.values()) - sent_before, "hostile": FCU_SIDE_ROUNDS,
              "hostile_by_kind": dict(sorted(hostile.by_kind.items())),
              "outputs": {k: len(v) for k, v in outputs.items()}, "violations": violations[:20],
              "duration_s": round(attack_s, 2), "offset_error_max_s": round(worst, 4),
              "recovered_outputs": recovered,
              "rejected": last.get("rejected", {}), "time_sync": last.get("time_sync", {}),
              "crashed": proc.poll() is not None}
    record("mavros_bridge_fcu_side", report, proc)
    print(f"fcu side: {report['good']} good + {report['hostile']} hostile in {attack_s:.1f} s, "
          f"outputs {report['outputs']}, offset error max {worst * 1e3:.1f} ms, "
          f"rejected {report['rejected']}")
    assert violations == [], violations[:5]
    assert sum(last["rejected"].values()) > FCU_SIDE_ROUNDS / 4  # the attack did reach the bridge
    assert proc.poll() is None, proc.output()
