"""Workspace-wide checks: layering, honest manifests, packaging, `ros2 run` resolution.

The layering rules (DESIGN.md, README "Packages"):

* precland_common is at the bottom: it imports no other package of the workspace;
* the five algorithm packages (controller, tracker, planner, simulator, bridge) import
  precland_common (and the message package precland_interfaces) only, never each other,
  neither in their code nor in their tests;
* precland_interfaces is messages only (ament_cmake + rosidl, no code of its own): every
  package its .msg files use is a dependency;
* only precland_bringup imports more than one algorithm package;
* cores (``<pkg>/core/``) never import ROS (rclpy, message packages, precland_common.ros);
* no module imports a node module (``<pkg>.node``): nodes are entry points only;
* every package.xml declares exactly what the package imports (exec_depend for its
  code, test_depend for what only its tests import): nothing undeclared, nothing unused,
  and the declared dependencies have no cycle.
"""

import ast
import configparser
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent.name for p in (ROOT / "src").glob("*/package.xml"))
COMMON = "precland_common"
INTERFACES = "precland_interfaces"  # the workspace's message types: the one CMake package
PYTHON_PACKAGES = [p for p in PACKAGES if p != INTERFACES]
BRINGUP = "precland_bringup"
ALGORITHMS = ("dob_controller", "ir_beacon_tracker", "landing_planner", "mavros_bridge", "rover_sim")

# Python import name -> rosdep key. ROS Python packages and message packages are their own key.
THIRD_PARTY_KEYS = {
    "numpy": "python3-numpy", "cv2": "python3-opencv", "yaml": "python3-yaml",
    "pymavlink": "python3-pymavlink", "serial": "python3-serial", "matplotlib": "python3-matplotlib",
    "rosbags": "python3-rosbags-pip", "pytest": "python3-pytest",
    "dask": "python3-dask-pip", "optuna": "python3-optuna-pip",
}
ROS_PYTHON_PACKAGES = {
    "rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs",
    "std_srvs", "lifecycle_msgs", "rosgraph_msgs", "diagnostic_msgs", "tf2_msgs", "ament_index_python",
}
ROS_MODULES = ROS_PYTHON_PACKAGES | {f"{COMMON}.ros"}
# Run-time dependencies no module imports by name, each with the reason.
INDIRECT = {"mavros_bridge": {"python3-serial"},  # pymavlink opens serial: links with pyserial
            # dask.distributed is the 'distributed' package; the recorder imports the message
            # types it records by name (recorder._python_type) and reads their .msg files
            "precland_bringup": {"python3-distributed-pip", INTERFACES}}
KNOWN_KEYS = (set(THIRD_PARTY_KEYS.values()) | ROS_PYTHON_PACKAGES | set(PACKAGES)
              | set().union(*INDIRECT.values()))
# What a message package's manifest names: the build tools and the generated code's runtime.
INTERFACE_KEYS = {"ament_cmake", "rosidl_default_generators", "rosidl_default_runtime"}


def _imports(path: Path) -> set[str]:
    """Absolute module names imported anywhere in a file (also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def _key(module: str) -> str | None:
    """rosdep key of an imported module; None for the standard library."""
    top = module.split(".")[0]
    if top in sys.stdlib_module_names or top == "__future__":
        return None
    if top in THIRD_PARTY_KEYS:
        return THIRD_PARTY_KEYS[top]
    if top in ROS_PYTHON_PACKAGES or top in PACKAGES:
        return top
    return f"<no rosdep key known for '{top}'>"


def _package_imports(pkg: str) -> tuple[set[str], set[str]]:
    """(modules its code imports, modules its tests import)."""
    base = ROOT / "src" / pkg
    code = set().union(*(_imports(p) for p in sorted((base / pkg).rglob("*.py"))))
    tests = set().union(set(), *(_imports(p) for p in sorted((base / "test").rglob("*.py"))))
    return code, tests


def _manifest(pkg: str) -> tuple[set[str], set[str]]:
    root = ET.parse(ROOT / "src" / pkg / "package.xml").getroot()
    run = {e.text for tag in ("depend", "exec_depend") for e in root.findall(tag)}
    test = {e.text for e in root.findall("test_depend")}
    return run, test


def _workspace_deps(modules: set[str], own: str) -> set[str]:
    return {m.split(".")[0] for m in modules if m.split(".")[0] in PACKAGES} - {own}


def _core_modules():
    """(path, module name) of every core module."""
    for pkg in PYTHON_PACKAGES:
        for path in sorted((ROOT / "src" / pkg / pkg / "core").glob("*.py")):
            yield path, f"{pkg}.core" if path.stem == "__init__" else f"{pkg}.core.{path.stem}"


def test_cores_never_import_ros():
    cores = list(_core_modules())
    assert len(cores) > 20, "core modules not found"
    offenders = [(str(f.relative_to(ROOT)), m) for f, _ in cores for m in _imports(f)
                 if any(m == r or m.startswith(r + ".") for r in ROS_MODULES)]
    assert offenders == []
    # And at run time: importing every core pulls in no rclpy.
    modules = [name for _, name in cores]
    code = ("import importlib, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            "bad = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
            "assert not bad, bad\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_manifest_declares_exactly_what_the_package_imports(pkg):
    code, tests = _package_imports(pkg)
    run_keys = ({k for k in map(_key, code) if k} - {pkg}) | INDIRECT.get(pkg, set())
    test_keys = {k for k in map(_key, tests) if k} - {pkg} - run_keys
    if tests:
        test_keys.add("python3-pytest")  # the runner of every package's test/ (ament_python)
    run, test = _manifest(pkg)
    assert not any(k.startswith("<") for k in run_keys | test_keys), sorted(run_keys | test_keys)
    assert sorted(run_keys - run) == [], f"{pkg}: imported by its code but not an exec_depend"
    assert sorted(run - run_keys) == [], f"{pkg}: exec_depend that its code never imports"
    assert sorted(test_keys - test) == [], f"{pkg}: imported by its tests but not a test_depend"
    assert sorted(test - test_keys) == [], f"{pkg}: test_depend that no test needs beyond exec_depend"


def test_layering_common_at_the_bottom_algorithms_independent_bringup_on_top():
    graph = {}
    for pkg in PYTHON_PACKAGES:
        code, tests = _package_imports(pkg)
        graph[pkg] = _workspace_deps(code | tests, pkg)
    assert set(ALGORITHMS) | {COMMON, BRINGUP, INTERFACES} == set(PACKAGES)
    assert graph[COMMON] == set()
    for pkg in ALGORITHMS:
        assert graph[pkg] - {INTERFACES} == {COMMON}, f"{pkg} imports {sorted(graph[pkg])}"
    assert graph[BRINGUP] >= {COMMON}
    several = [p for p in PYTHON_PACKAGES if len(graph[p] & set(ALGORITHMS)) > 1]
    assert several == [BRINGUP]


def test_declared_dependencies_have_no_cycle():
    deps = {}
    for pkg in PACKAGES:
        run, test = _manifest(pkg)
        deps[pkg] = (run | test) & set(PACKAGES)
    done, order = set(), []
    while len(done) < len(PACKAGES):
        ready = [p for p in PACKAGES if p not in done and deps[p] <= done]
        assert ready, f"cycle among {sorted(set(PACKAGES) - done)}"
        done.update(ready)
        order += ready
    assert deps[COMMON] == deps[INTERFACES] == set() and order[-1] == BRINGUP


def test_no_module_imports_a_node_module():
    """Nodes are entry points: no library code or benchmark builds on one (a package's own tests may
    spin its node in-process)."""
    nodes = {f"{pkg}.node" for pkg in PYTHON_PACKAGES}
    paths = [p for pkg in PYTHON_PACKAGES for p in sorted((ROOT / "src" / pkg / pkg).rglob("*.py"))]
    paths += sorted((ROOT / "bench").glob("*.py"))
    offenders = [(str(p.relative_to(ROOT)), m) for p in paths for m in _imports(p) if m in nodes]
    assert offenders == []


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_is_format3_with_known_rosdep_keys(pkg):
    root = ET.parse(ROOT / "src" / pkg / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.find("export/build_type").text == ("ament_cmake" if pkg == INTERFACES else "ament_python")
    deps = [e.text for tag in ("depend", "exec_depend", "build_depend", "buildtool_depend", "test_depend")
            for e in root.findall(tag)]
    unknown = sorted(set(deps) - KNOWN_KEYS - (INTERFACE_KEYS if pkg == INTERFACES else set()))
    assert not unknown, f"{pkg}: not rosdep keys we know: {unknown}"


def _console_scripts(pkg) -> dict[str, str]:
    """executable -> 'module:function' of a package's setup.py."""
    tree = ast.parse((ROOT / "src" / pkg / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    entries = [ast.literal_eval(v).split("=") for v in value.elts]
                    return {exe.strip(): target.strip() for exe, target in entries}
    return {}


def test_interface_package_declares_what_its_messages_use_and_is_installed():
    from ament_index_python.packages import get_package_share_directory

    base = ROOT / "src" / INTERFACES
    msgs = sorted((base / "msg").glob("*.msg"))
    assert msgs
    used = set()
    for path in msgs:
        for line in path.read_text().splitlines():
            field = line.split("#")[0].split()
            if field and "/" in field[0]:
                used.add(field[0].split("/")[0])
    root = ET.parse(base / "package.xml").getroot()
    assert used <= {e.text for e in root.findall("depend")}
    assert root.find("member_of_group").text == "rosidl_interface_packages"
    cmake = (base / "CMakeLists.txt").read_text()
    share = Path(get_package_share_directory(INTERFACES))
    for path in msgs:
        assert f'"msg/{path.name}"' in cmake  # generated, and installed as it is here
        assert (share / "msg" / path.name).read_text() == path.read_text()


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_executables_resolve_like_ros2_run(pkg):
    from ament_index_python.packages import get_package_share_directory
    from precland_common.ros.processes import find_executable

    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "src" / pkg / "setup.cfg")
    assert cfg["install"]["install_scripts"] == f"$base/lib/{pkg}"
    assert (ROOT / "src" / pkg / "resource" / pkg).is_file()
    scripts = _console_scripts(pkg)
    assert bool(scripts) == (pkg != COMMON), f"{pkg}: executables {scripts}"
    for exe, target in scripts.items():
        assert find_executable(pkg, exe).name == exe
        module, function = target.split(":")
        path = ROOT / "src" / pkg / Path(*module.split("."))
        assert path.with_suffix(".py").is_file(), f"{pkg}: {exe} -> {target}: no such module"
        assert f"def {function}(" in path.with_suffix(".py").read_text(), f"{pkg}: {exe} -> {target}"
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
