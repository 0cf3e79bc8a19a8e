"""Benchmark of mavros_bridge_node against a loopback FcuPeer (no hardware).

Measures, for each telemetry rate:
  * FCU -> ROS latency: ATTITUDE_QUATERNION sent by the peer -> /quad/odom callback,
  * stamp error: /quad/odom header stamp - the wall time the peer sent the message
    (the time-sync offset estimator's error plus the minimum link latency),
  * delivery: odometry messages received / attitude messages sent,
  * ROS -> FCU setpoint age: /setpoint/attitude_altitude published -> first
    SET_ATTITUDE_TARGET carrying it received by the peer (50 Hz stream resampling
    a 100 Hz planner),
  * CPU of the bridge process (user + system time / wall time).

Usage: ./dev exec python bench/mavros_bridge_latency.py [--seconds 10] [--rates 100 250]
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from mavros_bridge.core import frames
from mavros_bridge.fcu_peer import FcuPeer
from nav_msgs.msg import Odometry
from precland_common.core.rotations import euler_from_quat, quat_from_euler
from precland_common.ros.domains import lease_domain
from precland_common.ros.interfaces import COMMAND_QOS, QUAD_ODOM, SENSOR_QOS, SETPOINT_ATT_ALT, WRENCH_CMD
from precland_common.ros.processes import NodeProcess
from rclpy.executors import SingleThreadedExecutor

YAW_STEP_RAD = 1e-3  # setpoint sequence number encoded in the yaw
# telemetry sequence number encoded in the roll rate, small enough to stay inside the bridge's
# telemetry_max_body_rate_radps (35 rad/s) for 30,000 samples and exact in float32
RATE_STEP_RADPS = 1e-3


class TaggedPeer(FcuPeer):
    """Puts a sequence number in ATTITUDE_QUATERNION.rollspeed (x RATE_STEP_RADPS), records the send time."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.seq = 0
        self.sent_wall: dict[int, float] = {}

    def _encode(self, mtype):
        if mtype == "ATTITUDE_QUATERNION":
            self.seq += 1
            self.state.rates_frd_radps = [self.seq * RATE_STEP_RADPS, 0.0, 0.0]
            self.sent_wall[self.seq] = time.time()
        return super()._encode(mtype)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(rate_hz: float, seconds: float, domain: int) -> dict:
    port = free_udp_port()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    log = Path(tempfile.mkdtemp()) / "bridge.log"
    bridge = NodeProcess("mavros_bridge", "mavros_bridge_node", env=env, log_path=log, args=[
        "--ros-args", "-p", f"connection_url:=udpin:127.0.0.1:{port}",
        "-p", f"stream_rate_attitude_hz:={rate_hz}", "-p", f"stream_rate_imu_hz:={rate_hz}"])
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("bridge_bench", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    peer = TaggedPeer(f"udpout:127.0.0.1:{port}", autopilot="px4",
                      rates_hz={"ATTITUDE_QUATERNION": rate_hz, "HIGHRES_IMU": rate_hz})
    peer.state.p_ned_m = [0.0, 0.0, -2.0]
    odom = []  # (seq, receive wall, stamp)
    node.create_subscription(Odometry, QUAD_ODOM, lambda m: odom.append(
        (int(round(m.twist.twist.angular.x / RATE_STEP_RADPS)), time.time(),
         m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)), SENSOR_QOS)
    pub_sp = node.create_publisher(PoseStamped, SETPOINT_ATT_ALT, COMMAND_QOS)
    pub_w = node.create_publisher(WrenchStamped, WRENCH_CMD, COMMAND_QOS)
    published = {}  # setpoint seq -> monotonic publish time

    def publish_setpoint():
        seq = len(published) + 1
        sp = PoseStamped()
        sp.header.stamp, sp.header.frame_id = node.get_clock().now().to_msg(), "map"
        sp.pose.position.z = 2.0
        q = quat_from_euler(0.0, 0.0, seq * YAW_STEP_RAD)
        o = sp.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in q)
        w = WrenchStamped()
        w.header.stamp, w.header.frame_id = sp.header.stamp, "base_link"
        w.wrench.force.z = 26.29
        published[seq] = time.monotonic()
        pub_sp.publish(sp)
        pub_w.publish(w)

    try:
        peer.start()
        deadline = time.monotonic() + 20.0
        while not odom and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        if not odom:
            raise RuntimeError("no odometry from the bridge:\n" + bridge.output())
        odom.clear()
        node.create_timer(0.01, publish_setpoint)  # the planner's 100 Hz
        cpu0, wall0 = cpu_seconds(bridge.pid), time.monotonic()
        seq0 = peer.seq
        while time.monotonic() - wall0 < seconds:
            executor.spin_once(timeout_sec=0.005)
        cpu = (cpu_seconds(bridge.pid) - cpu0) / (time.monotonic() - wall0)
        seq1 = peer.seq
        for _ in range(50):
            executor.spin_once(timeout_sec=0.005)
    finally:
        peer.stop()
        bridge.stop()
        node.destroy_node()
        executor.shutdown()
        context.try_shutdown()

    lat, stamp_err = [], []
    for seq, t_recv, stamp in odom:
        if seq0 < seq <= seq1 and seq in peer.sent_wall:
            lat.append(t_recv - peer.sent_wall[seq])
            stamp_err.append(stamp - peer.sent_wall[seq])
    ages, seen = [], set()
    for t_arr, m in peer.messages("SET_ATTITUDE_TARGET"):
        yaw_enu = euler_from_quat(frames.quat_enu_flu_from_ned_frd(frames.quat_xyzw_from_wxyz(m.q)))[2]
        seq = int(round(yaw_enu / YAW_STEP_RAD))
        if seq in published and seq not in seen:
            seen.add(seq)
            ages.append(t_arr - published[seq])
    delivered = len([s for s, _, _ in odom if seq0 < s <= seq1]) / max(1, seq1 - seq0)
    return {"rate": rate_hz, "lat": np.array(lat) * 1e3, "stamp": np.array(stamp_err) * 1e3,
            "delivered": delivered, "ages": np.array(ages) * 1e3, "cpu": cpu}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 250.0])
    args = ap.parse_args()
    rows = []
    for r in args.rates:
        with lease_domain() as lease:  # a ROS domain no other run on this machine holds
            rows.append(run(r, args.seconds, lease.domain_id))
    print("| attitude+IMU rate | FCU->ROS latency p50 / p95 / max (ms) | stamp error p50 / max (ms) "
          "| odom delivered | setpoint age at send p50 / p95 / max (ms) | bridge CPU |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        lat, st, ages = r["lat"], r["stamp"], r["ages"]
        print(f"| {r['rate']:.0f} Hz | {np.median(lat):.2f} / {np.percentile(lat, 95):.2f} / {lat.max():.2f} "
              f"| {np.median(st):.3f} / {np.abs(st).max():.3f} | {100 * r['delivered']:.1f} % "
              f"| {np.median(ages):.1f} / {np.percentile(ages, 95):.1f} / {ages.max():.1f} "
              f"| {100 * r['cpu']:.0f} % |")
    assert all(math.isfinite(r["cpu"]) for r in rows)


if __name__ == "__main__":
    main()
