"""Workspace-wide checks: layering, packaging, `ros2 run` resolution."""

import ast
import configparser
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent.name for p in (ROOT / "src").glob("*/package.xml"))
# rosdep keys a package.xml may name (ROS 2 Jazzy + rosdistro python keys) and our own packages.
KNOWN_KEYS = {
    "rclpy", "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs", "std_srvs", "lifecycle_msgs",
    "rosgraph_msgs", "rcl_interfaces", "builtin_interfaces", "diagnostic_msgs", "ament_index_python",
    "python3-numpy", "python3-opencv", "python3-pymavlink", "python3-serial", "python3-pytest",
    "python3-matplotlib",
    "python3-yaml", "ament_copyright", "ament_flake8", "ament_pep257",
} | set(PACKAGES)


def _core_modules():
    for pkg in PACKAGES:
        for path in sorted((ROOT / "src" / pkg / pkg / "core").glob("*.py")):
            yield f"{pkg}.core.{path.stem}" if path.stem != "__init__" else f"{pkg}.core"


def test_cores_never_import_rclpy():
    modules = list(_core_modules())
    assert modules, "no core modules found"
    code = ("import importlib, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
            "assert not bad, bad\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_is_format3_with_known_rosdep_keys(pkg):
    root = ET.parse(ROOT / "src" / pkg / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.find("export/build_type").text == "ament_python"
    deps = [e.text for tag in ("depend", "exec_depend", "build_depend", "test_depend")
            for e in root.findall(tag)]
    assert "rclpy" in deps
    unknown = sorted(set(deps) - KNOWN_KEYS)
    assert not unknown, f"{pkg}: not rosdep keys we know: {unknown}"


def _console_scripts(pkg):
    tree = ast.parse((ROOT / "src" / pkg / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    return [ast.literal_eval(v).split("=")[0].strip() for v in value.elts]
    return []


@pytest.mark.parametrize("pkg", PACKAGES)
def test_executables_resolve_like_ros2_run(pkg):
    from ament_index_python.packages import get_package_share_directory
    from rover_sim.processes import find_executable

    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "src" / pkg / "setup.cfg")
    assert cfg["install"]["install_scripts"] == f"$base/lib/{pkg}"
    assert (ROOT / "src" / pkg / "resource" / pkg).is_file()
    scripts = _console_scripts(pkg)
    assert scripts, f"{pkg} installs no node"
    for exe in scripts:
        assert find_executable(pkg, exe).name == exe
    share = Path(get_package_share_directory(pkg))
    assert (share / "package.xml").is_file()
    config = ROOT / "config" / f"{pkg}.yaml"
    if config.exists():
        assert (share / "config" / f"{pkg}.yaml").read_text() == config.read_text()


def test_ci_runs_exactly_the_readme_test_command():
    readme = (ROOT / "README.md").read_text().splitlines()
    assert readme[2:6] and "./dev land" in readme[3] and "./dev test" in readme[4]
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.startswith("#")]
    assert ci[-1].strip() == "exec ./dev test"
