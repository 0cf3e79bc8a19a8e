"""bag_compare: what it leaves out (the wall clock) and what it reads as one message (a resend)."""

import json
from pathlib import Path

from nav_msgs.msg import Odometry
from precland_bringup.bag_compare import compare
from precland_bringup.recorder import bag_typestore
from precland_common.ros import interfaces as itf
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from sensor_msgs.msg import Imu
from std_msgs.msg import String

ODOM, IMU, EVENTS = itf.QUAD_ODOM, itf.QUAD_IMU, itf.SIM_EVENTS  # as read_bag names them


def _stamped(msg_type, k: int):
    """CDR of a message stamped k steps; through rosbags' serializer, which zeroes the alignment
    padding (rclpy's leaves whatever its buffer held there: two tests once saw different bytes)."""
    msg = msg_type()
    msg.header.stamp.nanosec = 2_500_000 * k
    name = {Odometry: "nav_msgs/msg/Odometry", Imu: "sensor_msgs/msg/Imu"}[msg_type]
    store = bag_typestore()
    return bytes(store.serialize_cdr(store.deserialize_cdr(serialize_message(msg), name), name))


def _bag(path: Path, odom=(), imu=(), events=()) -> Path:
    store = bag_typestore()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, ros_type, items in ((ODOM, "nav_msgs/msg/Odometry", [_stamped(Odometry, k) for k in odom]),
                                       (IMU, "sensor_msgs/msg/Imu", [_stamped(Imu, k) for k in imu]),
                                       (EVENTS, "std_msgs/msg/String",
                                        [serialize_message(String(data=json.dumps(e))) for e in events])):
            if not items:
                continue
            conn = writer.add_connection("/" + topic, ros_type, typestore=store)
            for i, data in enumerate(items):
                writer.write(conn, 1 + i, data)
    return path


RESENT = [{"t_s": 1.0, "lockstep_resends": 3}]
NONE_RESENT = [{"t_s": 1.0, "lockstep_resends": 0}]


def test_a_resent_odometry_is_the_message_it_repeats(tmp_path):
    a = _bag(tmp_path / "a", odom=[0, 1, 2], imu=[0, 1, 2], events=NONE_RESENT)
    b = _bag(tmp_path / "b", odom=[0, 1, 1, 1, 2], imu=[0, 1, 2], events=RESENT)
    assert compare(a, b) == []


def test_a_repeat_elsewhere_or_without_resends_is_a_difference(tmp_path):
    a = _bag(tmp_path / "a", odom=[0, 1, 2], imu=[0, 1, 2], events=NONE_RESENT)
    b = _bag(tmp_path / "b", odom=[0, 1, 0, 2], imu=[0, 1, 1, 2], events=RESENT)  # not right after; imu
    topics = {d.topic: d for d in compare(a, b)}
    assert set(topics) == {ODOM, IMU}
    assert topics[ODOM].first_index == 2 and topics[IMU].first_index == 2
    c = _bag(tmp_path / "c", odom=[0, 1, 1, 2], imu=[0, 1, 2], events=NONE_RESENT)  # a run that resent none
    (d,) = compare(a, c)
    assert d.topic == ODOM and d.first_index == 2


def test_the_wall_clock_event_keys_are_left_out(tmp_path):
    ev = {"t_s": 1.0, "lockstep_timeouts": 0, "wall_time_s": 3.0, "realtime_factor": 0.3,
          "lockstep_resends": 0}
    a = _bag(tmp_path / "a", events=[ev])
    b = _bag(tmp_path / "b", events=[dict(ev, wall_time_s=9.0, realtime_factor=0.1, lockstep_resends=4)])
    c = _bag(tmp_path / "c", events=[dict(ev, lockstep_timeouts=1)])
    assert compare(a, b) == []
    (d,) = compare(a, c)
    assert d.topic == EVENTS and d.first_index == 0


def test_the_controllers_repeat_count_is_left_out(tmp_path):
    store = bag_typestore()

    def bag(name, status):
        with Writer(tmp_path / name, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conn = writer.add_connection("/" + itf.CONTROLLER_STATUS, "std_msgs/msg/String", typestore=store)
            writer.write(conn, 1, serialize_message(String(data=json.dumps(status))))
        return tmp_path / name

    a = bag("a", {"steps": 10, "repeated_state": 0})
    assert compare(a, bag("b", {"steps": 10, "repeated_state": 7})) == []
    c = bag("c", {"steps": 11, "repeated_state": 0})
    assert [d.topic for d in compare(a, c)] == [itf.CONTROLLER_STATUS]
