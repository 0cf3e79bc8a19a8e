"""/tf and /tf_static, when tf2_msgs is there (any ROS 2 install; here the vendored build).

tf2_ros is not on the package registries, so nodes publish ``tf2_msgs/TFMessage`` themselves,
with the QoS tf2_ros's broadcasters use (so RViz, Foxglove and ``ros2 run tf2_ros
tf2_echo`` match): /tf reliable, volatile, keep last 100; /tf_static reliable, transient local,
keep last 1, one message holding every static transform of the node. Where tf2_msgs cannot be
imported a node logs that once and publishes no transforms; nothing else changes.
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from precland_common.core.camera import CameraMount
from precland_common.core.frames import LIDAR_P_B_M, LIDAR_Q_BL_XYZW, FrameNames
from precland_common.core.rotations import quat_from_rotation
from precland_common.ros import interfaces as itf

IDENTITY_Q = (0.0, 0.0, 0.0, 1.0)
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
TF_STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)


def tf_message_type():
    """tf2_msgs.msg.TFMessage, or None where tf2_msgs is not importable."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


def transform_msg(stamp, parent: str, child: str, p_m, q_xyzw) -> TransformStamped:
    """``child``'s pose in ``parent``: a vector in child coordinates maps to parent as R(q) v + p."""
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id, t.child_frame_id = parent, child
    p = np.asarray(p_m, dtype=float)
    q = np.asarray(q_xyzw, dtype=float)
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (float(v) for v in p)
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in q)
    return t


def odometry_transforms(msg, target_relative_frame: str | None = None) -> list[TransformStamped]:
    """/tf of an odometry message's pose: header.frame_id -> child_frame_id (map -> base_link),
    and, given its name, the vehicle-centred ENU frame the target estimate is in (map ->
    quad_enu: the vehicle's position, no rotation)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    xyz, stamp, parent = (p.x, p.y, p.z), msg.header.stamp, msg.header.frame_id
    out = [transform_msg(stamp, parent, msg.child_frame_id, xyz, (q.x, q.y, q.z, q.w))]
    if target_relative_frame is not None:
        out.append(transform_msg(stamp, parent, target_relative_frame, xyz, IDENTITY_Q))
    return out


def mount_transforms(stamp, frames: FrameNames, mount: CameraMount) -> list[TransformStamped]:
    """The static sensor mounts: base_link -> camera_optical from the tracker's camera_mount
    parameters (the very values it computes with: one source of truth), base_link -> lidar_link
    from the convention the estimators assume (precland_common.core.frames)."""
    camera_q = quat_from_rotation(mount.R_BC)
    return [transform_msg(stamp, frames.body, frames.camera_optical, mount.p_BC_B_m, camera_q),
            transform_msg(stamp, frames.body, frames.lidar, LIDAR_P_B_M, LIDAR_Q_BL_XYZW)]


class TfBroadcaster:
    """One node's /tf (``send``) and /tf_static (``send_static``, latched) publishers."""

    def __init__(self, node):
        self._type = tf_message_type()
        self._pub = self._pub_static = None
        if self._type is None:
            node.get_logger().warning("tf2_msgs is not importable: no /tf or /tf_static from this node")
            return
        self._pub = node.create_publisher(self._type, itf.TF, TF_QOS)
        self._pub_static = node.create_publisher(self._type, itf.TF_STATIC, TF_STATIC_QOS)

    @property
    def available(self) -> bool:
        return self._type is not None

    def wanted(self) -> bool:
        """Someone reads /tf now: a per-step caller builds its transforms only then."""
        return self._pub is not None and self._pub.get_subscription_count() > 0

    def send(self, transforms: list[TransformStamped]) -> None:
        if self._pub is not None:
            self._pub.publish(self._type(transforms=list(transforms)))

    def send_static(self, transforms: list[TransformStamped]) -> None:
        if self._pub_static is not None:
            self._pub_static.publish(self._type(transforms=list(transforms)))
