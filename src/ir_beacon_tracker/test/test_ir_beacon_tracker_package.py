"""Package shape: ROS-free core, parameter file in sync with the dataclasses, install layout."""

import ast
from pathlib import Path

import yaml
from ir_beacon_tracker.parameters import DESCRIPTIONS, build, parameter_defaults

PKG = Path(__file__).resolve().parents[1]


def test_core_never_imports_rclpy_or_ros_messages():
    banned = ("rclpy", "sensor_msgs", "nav_msgs", "std_msgs", "geometry_msgs", "builtin_interfaces")
    files = sorted((PKG / "ir_beacon_tracker" / "core").glob("*.py"))
    files.append(PKG / "ir_beacon_tracker" / "parameters.py")
    assert len(files) >= 7
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert name.split(".")[0] not in banned, f"{path.name} imports {name}"


def test_yaml_holds_every_parameter_with_its_default_and_a_description():
    config = PKG / "config" / "ir_beacon_tracker.yaml"
    assert config.is_symlink() and config.resolve() == (PKG.parents[1] / "config" / "ir_beacon_tracker.yaml")
    values = yaml.safe_load(config.read_text())["ir_beacon_tracker"]["ros__parameters"]
    defaults = parameter_defaults()
    assert set(values) == set(defaults) == set(DESCRIPTIONS)
    for name, default in defaults.items():
        assert values[name] == (default if not isinstance(default, float) else round(default, 6)), name
    build(values)  # validates


def test_installed_share_has_package_xml_and_config():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("ir_beacon_tracker"))
    assert (share / "package.xml").is_file()
    assert (share / "config" / "ir_beacon_tracker.yaml").is_file()
