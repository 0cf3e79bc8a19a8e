"""Every node and the start script stop cleanly on SIGINT and SIGTERM, also when started with
SIGINT ignored (what ``node &`` in a shell script does): exit 0, no traceback."""

import signal
import socket
import subprocess
import sys

import pytest
from precland_common.ros.processes import wait_until


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _node_args(package):
    if package == "rover_sim":  # lockstep with nobody to wait for: stepping as fast as it can
        return ("--ros-args", "-p", "lockstep_startup_timeout_s:=0.0", "-p", "duration_s:=600.0")
    if package == "mavros_bridge":
        return ("--ros-args", "-p", f"connection_url:=udpin:127.0.0.1:{_free_udp_port()}")
    return ()


def _processes_on_domain(domain_id: str) -> list[str]:
    """Command lines of this machine's processes whose environment has ROS_DOMAIN_ID=domain_id."""
    from pathlib import Path

    found = []
    for proc_dir in Path("/proc").glob("[0-9]*"):
        try:
            env = (proc_dir / "environ").read_bytes().split(b"\0")
            cmd = (proc_dir / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if f"ROS_DOMAIN_ID={domain_id}".encode() in env and "_node" in cmd:
            found.append(cmd)
    return found


NODES = [("dob_controller", "dob_controller_node"), ("ir_beacon_tracker", "ir_beacon_tracker_node"),
         ("landing_planner", "landing_planner_node"), ("rover_sim", "rover_sim_node"),
         ("mavros_bridge", "mavros_bridge_node")]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("package,executable", NODES, ids=[n for n, _ in NODES])
def test_node_stops_cleanly_with_sigint_ignored_at_start(start_node, package, executable, sig):
    proc = start_node(package, executable, *_node_args(package), sigint_ignored=True)
    # Up: it has logged (every node logs once it is constructed and spinning).
    assert wait_until(lambda: "[INFO]" in proc.output() or proc.poll() is not None, 30.0), proc.output()
    assert proc.poll() is None, proc.output()
    if package == "rover_sim":  # it must be inside its stepping loop, not still starting
        assert wait_until(lambda: "lockstep" in proc.output() or proc.poll() is not None, 30.0)
    proc.proc.send_signal(sig)
    try:
        code = proc.proc.wait(20.0)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{executable} ignored {sig.name}:\n{proc.output()[-2000:]}")
    out = proc.output()
    assert code == 0, out[-3000:]
    assert "Traceback" not in out and "RCLError" not in out, out[-3000:]


def test_landing_run_stops_every_node_on_sigint_with_sigint_ignored_at_start(tmp_path, ros_env):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "precland_bringup.landing_run", "--out", str(out), "--no-record",
         "--time-limit", "60"], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        # Once the simulator runs (a SIGINT while a Python process is still importing its site
        # module ends in a traceback no code of ours can catch).
        sim_log = out / "logs" / "rover_sim.log"
        assert wait_until(lambda: (sim_log.exists() and "lockstep" in sim_log.read_text(errors="replace"))
                          or proc.poll() is not None, 90.0)
        proc.send_signal(signal.SIGINT)
        text, _ = proc.communicate(timeout=60.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "interrupted" in text, text[-3000:]
    assert "Traceback" not in text, text[-3000:]
    # Every node it started is gone, and none ended in a traceback.
    assert _processes_on_domain(ros_env["ROS_DOMAIN_ID"]) == []
    for log in (out / "logs").glob("*.log"):
        assert "Traceback" not in log.read_text(errors="replace"), (log.name, log.read_text()[-2000:])
    assert (out / "result.json").exists()


# A node whose constructor is hit by a signal: it has a subscription, a service and a timer (the
# entities the EventsExecutor registers C++ callbacks on as the node is added to it).
_SIGNAL_WHILE_BUILDING = """
import os, signal, sys
import rclpy
from builtin_interfaces.msg import Time
from precland_common.ros.node_main import run_node
from std_srvs.srv import Trigger

def make_node():
    rclpy.get_default_context().on_shutdown(lambda: print("context shut down", flush=True))
    node = rclpy.create_node("signalled_while_building")
    destroy = node.destroy_node
    node.destroy_node = lambda: (print("node destroyed", flush=True), destroy())[1]
    node.create_subscription(Time, "t", lambda m: None, 10)
    node.create_service(Trigger, "s", lambda req, res: res)
    node.create_timer(0.01, lambda: None)
    os.kill(os.getpid(), signal.SIG{name})
    return node

code = run_node(make_node, "signalled_while_building", sys.argv)
print("returned", code, "context ok:", rclpy.ok(), flush=True)
sys.exit(code)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_node_is_built_stops_it_in_order(ros_env, sig):
    """The signal only asks to stop: the node is added to its executor and taken off it again on
    a live context, then the context goes (rclpy's own handlers shut the context down under a
    half-registered EventsExecutor, which then aborted: exit -6)."""
    script = _SIGNAL_WHILE_BUILDING.replace("{name}", sig.name[3:])
    done = subprocess.run([sys.executable, "-c", script], env=ros_env, capture_output=True, text=True,
                          timeout=60, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-3000:]
    assert "returned 0 context ok: False" in done.stdout, out[-3000:]
    order = [line for line in done.stdout.splitlines() if line in ("node destroyed", "context shut down")]
    assert order == ["node destroyed", "context shut down"], out[-3000:]
    assert "Traceback" not in out and "callbacks remaining" not in out, out[-3000:]
