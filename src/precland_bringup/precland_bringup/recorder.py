"""Record topics into a rosbag2 MCAP file that `ros2 bag info/play` and Foxglove open.

rosbag2 is not on PyPI; the pure-Python `rosbags` package writes the same
format (MCAP storage + metadata.yaml, bag version 9). Messages are recorded
as the serialized CDR bytes rclpy receives (``raw=True`` subscriptions), so
nothing is decoded or re-encoded on the way, and stamped with the receiving
node's clock (sim time under lockstep, like `ros2 bag record --use-sim-time`).
"""

from __future__ import annotations

import functools
import threading
from pathlib import Path

from precland_common.ros import interfaces as itf
from precland_common.ros.tf import TF_QOS, TF_STATIC_QOS
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

NAMESPACE_KEY = "precland.namespace"  # the bag's custom_data entry: the recording node's namespace

# Every topic of the README's topic table, plus the status topics.
# (topic, ROS type name, QoS the publisher offers).
RECORDED_TOPICS = (
    (itf.QUAD_ODOM, "nav_msgs/msg/Odometry", itf.SENSOR_QOS),
    # What the tracker and planner consume (the companion-side estimate): camera_time_offset
    # measures the camera's offset against it.
    (itf.QUAD_ODOM_COMPANION, "nav_msgs/msg/Odometry", itf.SENSOR_QOS),
    (itf.QUAD_IMU, "sensor_msgs/msg/Imu", itf.SENSOR_QOS),
    (itf.QUAD_RANGE, "sensor_msgs/msg/Range", itf.SENSOR_QOS),
    (itf.CAMERA_IMAGE, "sensor_msgs/msg/Image", itf.SENSOR_QOS),
    (itf.CAMERA_INFO, "sensor_msgs/msg/CameraInfo", itf.SENSOR_QOS),
    (itf.ROVER_GPS, "geometry_msgs/msg/PointStamped", itf.SENSOR_QOS),
    (itf.SIM_QUAD_TRUTH, "nav_msgs/msg/Odometry", itf.SENSOR_QOS),
    (itf.SIM_ROVER_TRUTH, "nav_msgs/msg/Odometry", itf.SENSOR_QOS),
    (itf.CLOCK, "rosgraph_msgs/msg/Clock", itf.SENSOR_QOS),
    (itf.LANDING_TARGET_ODOM, "nav_msgs/msg/Odometry", itf.COMMAND_QOS),
    (itf.LANDING_TARGET_VISIBLE, "precland_interfaces/msg/TargetVisibility", itf.COMMAND_QOS),
    (itf.SETPOINT_ATT_ALT, "geometry_msgs/msg/PoseStamped", itf.COMMAND_QOS),
    (itf.WRENCH_CMD, "geometry_msgs/msg/WrenchStamped", itf.COMMAND_QOS),
    (itf.DISTURBANCE_ESTIMATE, "geometry_msgs/msg/AccelStamped", itf.COMMAND_QOS),
    (itf.PLANNER_STATE, "std_msgs/msg/String", itf.STATE_QOS),
    (itf.CONTROLLER_STATUS, "std_msgs/msg/String", itf.STATE_QOS),
    (itf.TRACKER_STATUS, "std_msgs/msg/String", itf.STATE_QOS),
    (itf.SIM_EVENTS, "std_msgs/msg/String", itf.STATE_QOS),
    (itf.DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", itf.DIAGNOSTICS_QOS),
    # Recorded where tf2_msgs is importable (a ROS 2 install; here the vendored build).
    (itf.TF, "tf2_msgs/msg/TFMessage", TF_QOS),
    (itf.TF_STATIC, "tf2_msgs/msg/TFMessage", TF_STATIC_QOS),
)


# The workspace's own message types (src/precland_interfaces): rosbags knows the standard ones only.
OWN_TYPES = ("precland_interfaces/msg/TargetVisibility",)


@functools.cache
def bag_typestore():
    """The Jazzy type store with OWN_TYPES added from their installed .msg files, to write their
    definitions into a bag and to decode them (one store per process). A type whose package is
    not installed here is left out: read_bag then takes it from the bag's own definition."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in OWN_TYPES:
        pkg, _, leaf = name.split("/")
        try:
            text = (Path(get_package_share_directory(pkg)) / "msg" / f"{leaf}.msg").read_text()
        except (PackageNotFoundError, OSError):
            continue
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def _register_from_bag(typestore, conn) -> None:
    """A type the store lacks, from the definition the bag carries (rosbag2's concatenated .msg
    text: the type's own part comes before the first line of '=')."""
    if conn.msgtype in typestore.fielddefs or conn.msgdef is None:
        return
    own = conn.msgdef.data.split("\n" + "=" * 80)[0]
    typestore.register(get_types_from_msg(own, conn.msgtype))


def _python_type(ros_type: str):
    pkg, _, name = ros_type.split("/")
    module = __import__(f"{pkg}.msg", fromlist=[name])
    return getattr(module, name)


def _reader_qos(offered: QoSProfile) -> QoSProfile:
    """A deep queue so a busy recorder drops nothing the publisher offers."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                      reliability=offered.reliability,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL
                                  if offered.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                  else DurabilityPolicy.VOLATILE))


# rosbag2's "infinite" duration in metadata.yaml (rmw's RMW_DURATION_INFINITE as sec/nsec).
_INFINITE = QosTime(sec=2147483647, nsec=4294967295)


def _bag_qos(offered: QoSProfile) -> Qos:
    """The publisher's offered QoS as rosbag2 stores it, so `ros2 bag play` offers the same
    (a transient-local state topic replays transient-local: a late subscriber still gets it).
    rclpy's and rosbags' policy enums share rmw's numbering."""
    return Qos(history=QosHistory(int(offered.history)), depth=int(offered.depth),
               reliability=QosReliability(int(offered.reliability)),
               durability=QosDurability(int(offered.durability)),
               deadline=_INFINITE, lifespan=_INFINITE, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=_INFINITE, avoid_ros_namespace_conventions=False)


class BagRecorder:
    """Subscribes ``node`` to ``topics`` and writes them to ``path`` (a new folder)."""

    def __init__(self, node, path: Path, topics=RECORDED_TOPICS):
        self.path = Path(path)
        self._node = node
        self._lock = threading.Lock()
        self._typestore = bag_typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._closed = False
        self.error: str | None = None  # the first write error (a full disk): recording stopped there
        self.counts: dict[str, int] = {}
        self._subs = []
        # The bag holds fully qualified names (/uav1/quad/odom for a node in /uav1, as `ros2 bag
        # record` writes them) and the namespace they were recorded in: read_bag gives them back
        # in the interface's own relative form.
        self._writer.set_custom_data(NAMESPACE_KEY, node.get_namespace())
        for topic, ros_type, offered in topics:
            try:
                msg_type = _python_type(ros_type)
            except ImportError:
                node.get_logger().warning(f"not recording {topic}: {ros_type} is not importable here")
                continue
            conns = []
            sub = node.create_subscription(msg_type, topic, self._callback(topic, conns),
                                           _reader_qos(offered), raw=True)
            conns.append(self._writer.add_connection(sub.topic_name, ros_type, typestore=self._typestore,
                                                     offered_qos_profiles=[_bag_qos(offered)]))
            self.counts[topic] = 0
            self._subs.append(sub)

    def _callback(self, topic, conns):
        def write(raw: bytes) -> None:
            if not conns:  # a message before its connection exists (the same call made both)
                return
            conn = conns[0]
            with self._lock:
                if self._closed or self.error is not None:
                    return
                try:
                    self._writer.write(conn, self._node.get_clock().now().nanoseconds, raw)
                except OSError as exc:  # a full disk must not stop the landing: the bag ends here
                    self.error = f"recording stopped at the first write error: {exc}"
                    self._node.get_logger().error(self.error)
                    return
                self.counts[topic] += 1
        return write

    def close(self) -> None:
        """Finish the file (metadata.yaml, MCAP summary); safe to call twice; never raises.

        After a write error the summary of what was written is still attempted; if that fails
        too (the disk is still full) ``error`` says so.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
        for sub in self._subs:
            self._node.destroy_subscription(sub)
        try:
            self._writer.close()
        except OSError as exc:
            self.error = (self.error + "; " if self.error else "") + f"closing the bag failed: {exc}"


def bag_namespace(path: Path) -> str:
    """The namespace a bag of ours was recorded in (metadata.yaml custom_data; '/' for others)."""
    import yaml

    with open(Path(path) / "metadata.yaml") as f:
        info = yaml.safe_load(f)["rosbag2_bagfile_information"]
    return (info.get("custom_data") or {}).get(NAMESPACE_KEY, "/")


def read_bag(path: Path, topics=None, raw: bool = False):
    """Yield (topic, ros_type, t_ns, message) from a bag, decoded with the Jazzy type store
    (``raw``: the serialized CDR bytes as recorded, undecoded).

    ``topic`` (and the ``topics`` filter) in the interface's own form (precland_common's
    interfaces: "quad/odom", "/clock"), whatever namespace the bag was recorded in; a bag
    without our namespace note (another recorder's) is read as recorded in the root namespace.
    """
    from rosbags.rosbag2 import Reader

    typestore = bag_typestore()
    namespace = bag_namespace(path)
    with Reader(Path(path)) as reader:
        names = {c.id: itf.relative_to(c.topic, namespace) for c in reader.connections}
        conns = [c for c in reader.connections if topics is None or names[c.id] in topics]
        if not raw:
            for conn in conns:
                _register_from_bag(typestore, conn)
        for conn, t_ns, data in reader.messages(connections=conns):
            message = data if raw else typestore.deserialize_cdr(data, conn.msgtype)
            yield names[conn.id], conn.msgtype, t_ns, message
