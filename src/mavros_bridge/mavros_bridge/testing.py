"""Test helpers for the bridge: the ROS side of a bridge test and the node started as a user runs it.

Used by the bridge's node, fuzz, real-FCU and SITL tests (and usable from a user's own tests):
:class:`Harness` subscribes to every output of the bridge and publishes its inputs at 50 Hz;
:func:`start_bridge` starts the installed node with the installed parameter file.
"""

from __future__ import annotations

import json

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.frames import PLAIN, FrameNames
from precland_common.core.rotations import quat_from_euler
from precland_common.ros.diagnostics import find_status
from precland_common.ros.interfaces import (
    COMMAND_QOS,
    DIAGNOSTICS,
    DIAGNOSTICS_QOS,
    LANDING_TARGET_ODOM,
    QUAD_IMU,
    QUAD_ODOM,
    QUAD_RANGE,
    SENSOR_QOS,
    SETPOINT_ATT_ALT,
    STATE_QOS,
    TF,
    WRENCH_CMD,
)
from precland_common.ros.tf import TF_QOS, tf_message_type
from rcl_interfaces.msg import Log
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, Range
from std_msgs.msg import Bool, String

from mavros_bridge.core import frames
from mavros_bridge.sitl import free_udp_port  # noqa: F401  (re-exported for the tests)

HOVER_N = 2.68 * 9.81


class Harness:
    """In-test ROS side: subscribers to the bridge's outputs, publishers of its inputs (in the
    bridge's ``frames``: its frame_prefix)."""

    def __init__(self, context, executor, frames: FrameNames = PLAIN):
        self.node = rclpy.create_node("bridge_test", context=context)
        executor.add_node(self.node)
        self.frames = frames
        self.got = {"odom": [], "imu": [], "range": [], "connected": [], "status": [], "statustext": [],
                    "diagnostics": [], "tf": []}
        n = self.node
        tf_type = tf_message_type()
        if tf_type is not None:  # every transform of /tf, one list
            n.create_subscription(tf_type, TF, lambda m: self.got["tf"].extend(m.transforms), TF_QOS)
        n.create_subscription(Odometry, QUAD_ODOM, lambda m: self.got["odom"].append(m), SENSOR_QOS)
        n.create_subscription(Imu, QUAD_IMU, lambda m: self.got["imu"].append(m), SENSOR_QOS)
        n.create_subscription(Range, QUAD_RANGE, lambda m: self.got["range"].append(m), SENSOR_QOS)
        n.create_subscription(Bool, "/mavros_bridge/connected",
                              lambda m: self.got["connected"].append(m.data), STATE_QOS)
        n.create_subscription(String, "/mavros_bridge/status",
                              lambda m: self.got["status"].append(json.loads(m.data)), STATE_QOS)
        n.create_subscription(Log, "/mavros_bridge/statustext", self.got["statustext"].append,
                              QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        n.create_subscription(DiagnosticArray, DIAGNOSTICS, self.got["diagnostics"].append, DIAGNOSTICS_QOS)
        self.pub_sp = n.create_publisher(PoseStamped, SETPOINT_ATT_ALT, COMMAND_QOS)
        self.pub_wrench = n.create_publisher(WrenchStamped, WRENCH_CMD, COMMAND_QOS)
        self.pub_target = n.create_publisher(Odometry, LANDING_TARGET_ODOM, COMMAND_QOS)
        self.setpoint_q = quat_from_euler(0.17, 0.0, 0.0)
        self.altitude_sp = 2.0
        self.sending = False
        self.stamp_offset_s = 0.0  # added to the stamps of setpoint and wrench
        self.target_r = None
        n.create_timer(0.02, self._publish)

    def _publish(self):
        now = self.node.get_clock().now().to_msg()
        if self.sending:
            stamp = (self.node.get_clock().now() + Duration(seconds=self.stamp_offset_s)).to_msg()
            sp = PoseStamped()
            sp.header.stamp, sp.header.frame_id = stamp, self.frames.world
            sp.pose.position.z = self.altitude_sp
            q = sp.pose.orientation
            q.x, q.y, q.z, q.w = (float(c) for c in self.setpoint_q)
            self.pub_sp.publish(sp)
            w = WrenchStamped()
            w.header.stamp, w.header.frame_id = stamp, self.frames.body
            w.wrench.force.z = HOVER_N
            self.pub_wrench.publish(w)
        if self.target_r is not None:
            t = Odometry()
            t.header.stamp, t.header.frame_id, t.child_frame_id = (now, self.frames.target_relative,
                                                                    self.frames.target)
            p = t.pose.pose.position
            p.x, p.y, p.z = self.target_r
            self.pub_target.publish(t)

    def last_status(self):
        return self.got["status"][-1] if self.got["status"] else {}

    def counter(self, name: str) -> int:
        return self.last_status().get("counters", {}).get(name, 0)

    def texts(self) -> list[str]:
        return [m.msg for m in self.got["statustext"]]

    def diagnostic(self, item: str):
        """The latest /diagnostics status 'mavros_bridge: <item>' (None before one)."""
        return find_status(self.got["diagnostics"], f"mavros_bridge: {item}")

    def call(self, executor, spin, srv_type, name, request, timeout_s=5.0):
        """One request (mode and arming requests are not sent twice)."""
        from precland_common.ros.services import call_service

        client = self.node.create_client(srv_type, name)
        return call_service(client, request, lambda done, t_s: spin(executor, done, t_s),
                            ready_timeout_s=10.0, answer_timeout_s=timeout_s, attempts=1)


def start_bridge(start_node, link, *params):
    """The node as a user runs it: installed params file, then test overrides. ``link``: a loopback
    UDP port to listen on, or a whole connection URL."""
    from ament_index_python.packages import get_package_share_directory

    params_file = f"{get_package_share_directory('mavros_bridge')}/config/mavros_bridge.yaml"
    url = link if isinstance(link, str) else f"udpin:127.0.0.1:{link}"
    args = ["--ros-args", "--params-file", params_file, "-p", f"connection_url:={url}"]
    for p in params:
        args += ["-p", p]
    return start_node("mavros_bridge", "mavros_bridge_node", *args)


def set_peer_pose(peer):
    s = peer.state
    s.q_NF_wxyz = frames.quat_wxyz_from_xyzw(quat_from_euler(0.1, -0.2, 0.3))
    s.rates_frd_radps = [0.1, 0.2, 0.3]
    s.p_ned_m, s.v_ned_mps = [3.0, 1.0, -2.0], [1.0, 0.5, -0.2]
    s.accel_frd_mps2, s.gyro_frd_radps = [0.1, 0.2, -9.81], [0.01, 0.02, 0.03]
    s.distance_cm = 153
