"""Bags with the workspace's own message type: written with its definition, read back where the
type is not installed, and the report reads a bag from before the stamped visibility."""

from pathlib import Path

from precland_bringup.report import load_run
from precland_common.ros import interfaces as itf
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from precland_bringup import recorder

VISIBLE = "/" + itf.LANDING_TARGET_VISIBLE


def _write(path: Path, msgtype: str, messages, store) -> None:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(VISIBLE, msgtype, typestore=store)
        for t_ns, msg in messages:
            writer.write(conn, t_ns, store.serialize_cdr(msg, msgtype))


def test_a_bag_carries_the_visibility_type_and_is_read_without_it_installed(tmp_path):
    store = recorder.bag_typestore()
    vis_type = store.types["precland_interfaces/msg/TargetVisibility"]
    header, time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    msg = vis_type(header=header(stamp=time(sec=2, nanosec=500), frame_id="camera_optical"), visible=True)
    _write(tmp_path / "bag", "precland_interfaces/msg/TargetVisibility", [(2_000_000_500, msg)], store)
    # A reader that knows only the standard types takes the definition from the bag.
    bare = get_typestore(Stores.ROS2_JAZZY)
    assert "precland_interfaces/msg/TargetVisibility" not in bare.fielddefs
    with Reader(tmp_path / "bag") as reader:
        conn = reader.connections[0]
        recorder._register_from_bag(bare, conn)
        (_, _, data), = list(reader.messages())
    back = bare.deserialize_cdr(data, conn.msgtype)
    assert back.visible is True and (back.header.stamp.sec, back.header.stamp.nanosec) == (2, 500)
    assert back.header.frame_id == "camera_optical"


def test_the_report_reads_a_bag_with_the_old_unstamped_visibility(tmp_path):
    store = get_typestore(Stores.ROS2_JAZZY)
    bool_type = store.types["std_msgs/msg/Bool"]
    _write(tmp_path / "bag", "std_msgs/msg/Bool",
           [(1_000_000_000, bool_type(data=False)), (1_020_000_000, bool_type(data=True))], store)
    t_s, visible = load_run(tmp_path / "bag")["visible"]
    assert list(t_s) == [1.0, 1.02] and list(visible) == [0.0, 1.0]  # timed by receipt, as recorded
