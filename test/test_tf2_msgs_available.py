"""tf2_msgs/msg/TFMessage is there for /tf and /tf_static, and is upstream's type.

The PyPI ROS wheels have no tf2_msgs, so ./dev builds vendor/tf2_msgs (TFMessage only, upstream's
definition) when no tf2_msgs is installed; on a ROS 2 install the system's is used. Either way the
type must be the one RViz, Foxglove and `ros2 bag` know: upstream's name and RIHS01 type hash, and
CDR that upstream's definition reads and writes (rosbags' ROS 2 Jazzy type store carries upstream's
definitions and computes their hashes itself).

The decision "build the vendored package or not" is `tf2_msgs_elsewhere` and `workspace_packages`
in ./dev, tested here by sourcing ./dev in bash against made-up prefixes.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TYPE_NAME = "tf2_msgs/msg/TFMessage"


def _one_transform_message():
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    t = TransformStamped()
    t.header.stamp.sec, t.header.stamp.nanosec = 12, 345_000_000
    t.header.frame_id, t.child_frame_id = "map", "base_link"
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = 1.5, -2.0, 3.25
    t.transform.rotation.z, t.transform.rotation.w = 0.6, 0.8
    return TFMessage(transforms=[t])


def _upstream_store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def test_tfmessage_imports_with_its_type_support():
    from tf2_msgs.msg import TFMessage

    TFMessage.__class__.__import_type_support__()
    assert TFMessage._TYPE_SUPPORT is not None
    fields = TFMessage.get_fields_and_field_types()
    assert fields == {"transforms": "sequence<geometry_msgs/TransformStamped>"}


def test_the_ament_index_lists_tfmessage_as_ros2_interface_tools_look_it_up():
    """What rosidl_runtime_py.get_interfaces / `ros2 interface` read: the rosidl_interfaces index."""
    from ament_index_python.packages import get_resource

    content, _prefix = get_resource("rosidl_interfaces", "tf2_msgs")
    assert "msg/TFMessage.msg" in content.splitlines()


def test_the_graph_names_the_type_as_upstream_with_upstreams_hash(rclpy_context):
    """The name and type hash the middleware announces for a /tf publisher (what a recorder sees)."""
    import rclpy
    from tf2_msgs.msg import TFMessage

    node = rclpy.create_node("tf2_msgs_type_probe", context=rclpy_context)
    try:
        node.create_publisher(TFMessage, "/tf", 10)
        infos = node.get_publishers_info_by_topic("/tf")
        assert [info.topic_type for info in infos] == [TYPE_NAME]
        assert str(infos[0].topic_type_hash) == _upstream_store().hash_rihs01(TYPE_NAME)
    finally:
        node.destroy_node()


def test_a_transform_round_trips_through_rclpy_serialization():
    from rclpy.serialization import deserialize_message, serialize_message
    from tf2_msgs.msg import TFMessage

    msg = _one_transform_message()
    back = deserialize_message(serialize_message(msg), TFMessage)
    assert back == msg
    t = back.transforms[0]
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (12, 345_000_000)
    assert (t.header.frame_id, t.child_frame_id) == ("map", "base_link")
    assert (t.transform.translation.x, t.transform.translation.y) == (1.5, -2.0)
    assert (t.transform.translation.z, t.transform.rotation.z, t.transform.rotation.w) == (3.25, 0.6, 0.8)


def test_upstreams_definition_reads_and_writes_the_same_bytes():
    """What `ros2 bag` records and Foxglove reads: CDR of upstream's TFMessage, both ways.

    (Not byte equality: Fast CDR leaves alignment padding unset, rosbags writes zeros.)
    """
    from rclpy.serialization import deserialize_message, serialize_message
    from tf2_msgs.msg import TFMessage

    msg = _one_transform_message()
    store = _upstream_store()
    upstream = store.deserialize_cdr(serialize_message(msg), TYPE_NAME)
    t = upstream.transforms[0]
    assert (t.header.stamp.sec, t.header.stamp.nanosec, t.header.frame_id) == (12, 345_000_000, "map")
    assert (t.child_frame_id, t.transform.translation.z, t.transform.rotation.w) == ("base_link", 3.25, 0.8)
    assert deserialize_message(bytes(store.serialize_cdr(upstream, TYPE_NAME)), TFMessage) == msg


def test_the_vendored_definition_is_upstreams():
    assert (ROOT / "vendor" / "tf2_msgs" / "msg" / "TFMessage.msg").read_text() == (
        "geometry_msgs/TransformStamped[] transforms\n")


def _colcon_names(*args: str) -> list[str]:
    colcon = shutil.which("colcon") or str(Path(sys.executable).parent / "colcon")
    out = subprocess.run([colcon, "--log-base", os.devnull, "list", "--names-only", *args], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=True).stdout
    return out.split()


def test_a_plain_colcon_build_at_the_root_never_builds_the_vendored_package():
    """vendor/COLCON_IGNORE: a `colcon build` on a ROS 2 install must not shadow its tf2_msgs."""
    assert "tf2_msgs" not in _colcon_names()
    assert "tf2_msgs" not in _colcon_names("--base-paths", "src")
    assert _colcon_names("--base-paths", "vendor/tf2_msgs") == ["tf2_msgs"]  # what ./dev builds


# -- ./dev's decision: build vendor/tf2_msgs or not ------------------------------------------------


def _dev(tmp_path: Path, script: str, **env: str) -> subprocess.CompletedProcess:
    """Run bash `script` after sourcing ./dev, in a made-up workspace tmp_path/ws with venv tmp_path/venv."""
    ws = tmp_path / "ws"
    (ws / "src" / "pkg_a").mkdir(parents=True, exist_ok=True)
    (ws / "src" / "pkg_a" / "package.xml").write_text("<package/>")
    (tmp_path / "venv" / "lib" / "python3.11" / "site-packages").mkdir(parents=True, exist_ok=True)
    full_env = {"PATH": os.environ["PATH"], "AMENT_PREFIX_PATH": "", "PYTHONPATH": ""} | env
    prelude = (f'source {ROOT / "dev"}; ROOT={ws}; VENV={tmp_path / "venv"}; STAMPS={ws}/build/.dev-stamps; '
               f'cd "$ROOT"; mkdir -p "$STAMPS"; ')
    return subprocess.run(["bash", "-c", prelude + script], env=full_env, capture_output=True, text=True,
                          timeout=60)


def _ament_prefix(path: Path) -> Path:
    marker = path / "share" / "ament_index" / "resource_index" / "packages" / "tf2_msgs"
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text("")
    return path


def _python_dir(path: Path) -> Path:
    (path / "tf2_msgs").mkdir(parents=True, exist_ok=True)
    (path / "tf2_msgs" / "__init__.py").write_text("")
    return path


def test_without_any_tf2_msgs_the_vendored_one_is_built(tmp_path):
    res = _dev(tmp_path, "tf2_msgs_elsewhere")
    assert res.returncode == 1 and res.stdout == ""
    res = _dev(tmp_path, "workspace_packages")
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == ["pkg_a src/pkg_a", "tf2_msgs vendor/tf2_msgs"]


@pytest.mark.parametrize("where", ["ament", "pythonpath", "venv_ament", "venv_python"])
def test_an_installed_tf2_msgs_is_found(tmp_path, where):
    env = {}
    if where == "ament":
        found = _ament_prefix(tmp_path / "opt" / "ros" / "jazzy")
        env["AMENT_PREFIX_PATH"] = f"{tmp_path / 'other'}:{found}"
    elif where == "pythonpath":
        found = _python_dir(tmp_path / "opt" / "ros" / "jazzy" / "lib" / "python3.11" / "site-packages")
        env["PYTHONPATH"] = f"{tmp_path / 'other'}:{found}"
    elif where == "venv_ament":
        found = _ament_prefix(tmp_path / "venv")
    else:
        found = _python_dir(tmp_path / "venv" / "lib" / "python3.11" / "site-packages")
    res = _dev(tmp_path, "tf2_msgs_elsewhere", **env)
    assert res.returncode == 0 and res.stdout.strip() == str(found)


def test_our_own_install_does_not_count_as_installed(tmp_path):
    """A shell (or a nested ./dev) that sourced install/setup.bash still builds the vendored package."""
    own = tmp_path / "ws" / "install" / "tf2_msgs"
    _ament_prefix(own)
    site = _python_dir(own / "lib" / "python3.11" / "site-packages")
    res = _dev(tmp_path, "tf2_msgs_elsewhere", AMENT_PREFIX_PATH=f"{own}:{own}/", PYTHONPATH=str(site))
    assert res.returncode == 1 and res.stdout == ""


def test_an_installed_tf2_msgs_is_used_and_a_vendored_build_is_removed_saying_so_once(tmp_path):
    system = _ament_prefix(tmp_path / "opt" / "ros" / "jazzy")
    stale = tmp_path / "ws" / "install" / "tf2_msgs" / "share" / "tf2_msgs"
    stale.mkdir(parents=True)
    (tmp_path / "ws" / "build" / ".dev-stamps").mkdir(parents=True)
    (tmp_path / "ws" / "build" / ".dev-stamps" / "tf2_msgs").write_text("old stamp\n")
    first = _dev(tmp_path, "workspace_packages", AMENT_PREFIX_PATH=str(system))
    assert first.returncode == 0, first.stderr
    assert first.stdout.splitlines() == ["pkg_a src/pkg_a"]
    assert f"tf2_msgs is installed in {system}: not building vendor/tf2_msgs" in first.stderr
    assert not (tmp_path / "ws" / "install" / "tf2_msgs").exists()  # it would shadow the system's
    assert not (tmp_path / "ws" / "build" / ".dev-stamps" / "tf2_msgs").exists()
    second = _dev(tmp_path, "workspace_packages", AMENT_PREFIX_PATH=str(system))
    assert second.stdout.splitlines() == ["pkg_a src/pkg_a"] and second.stderr == ""
    # The system package gone again: back to building the vendored one.
    third = _dev(tmp_path, "workspace_packages")
    assert third.stdout.splitlines() == ["pkg_a src/pkg_a", "tf2_msgs vendor/tf2_msgs"]
