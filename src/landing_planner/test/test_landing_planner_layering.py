"""The core must never import rclpy (or any ROS message package)."""

import ast
from pathlib import Path

import landing_planner.core

ROS_MODULES = ("rclpy", "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "std_srvs", "lifecycle_msgs",
               "rcl_interfaces", "builtin_interfaces", "dob_controller.interfaces")


def imported_modules(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


def test_core_has_no_ros_imports():
    core_dir = Path(landing_planner.core.__file__).parent
    files = sorted(core_dir.glob("*.py"))
    assert len(files) >= 6
    offenders = [(f.name, m) for f in files for m in imported_modules(f)
                 if any(m == r or m.startswith(r + ".") for r in ROS_MODULES)]
    assert offenders == []
