"""`ros2 param set` on every node, through the nodes' real parameter services.

Each node runs as `ros2 run` starts it; the test calls ``/<node>/set_parameters`` with values
parsed from strings exactly as ``ros2 param set NODE NAME VALUE`` parses them
(rclpy.parameter.get_parameter_value), and reads back with ``get_parameters``. A nonsensical
value must be refused with a reason naming the parameter, a read-only parameter must say
so, an integer for a float parameter must be accepted (and stored as a double), and the
node keeps running.
"""

import json

import pytest
from precland_common.ros import interfaces as itf
from rcl_interfaces.msg import ParameterType
from std_msgs.msg import String


def _check(client, refused, accepted, read_only):
    for name, value, why in refused:
        ok, reason = client.set(name, value)
        assert not ok, f"{name} := {value} was accepted"
        assert why in reason, (name, value, reason)
        # rclpy's own type check does not repeat the name ("Wrong parameter type, expected
        # 'Type.DOUBLE' got 'Type.STRING'"); every other refusal names the parameter.
        assert "Wrong parameter type" in reason or name.split("[")[0] in reason, (name, value, reason)
    for name in read_only:
        ok, reason = client.set(name, "1.0")
        assert not ok and "read-only" in reason, (name, reason)
    for name, value, expected in accepted:
        ok, reason = client.set(name, value)
        assert ok, (name, value, reason)
        got = client.get(name)
        if isinstance(expected, float):
            assert got.type == ParameterType.PARAMETER_DOUBLE and got.double_value == expected
        else:
            assert list(got.double_array_value) == expected


def test_dob_controller(start_node, param_client):
    proc = start_node("dob_controller", "dob_controller_node")
    client = param_client("dob_controller")
    _check(client,
           refused=[("dob.gamma_per_s", "[60.0, 500.0, 120.0, 120.0]", "Gamma * dt"),  # Gamma dt >= 1
                    ("dob.k_per_s", "[10.0, 20.0, -1.0, 20.0]", "must be > 0"),
                    ("setpoint_timeout_s", ".nan", "out of range"),
                    ("setpoint_max_tilt_deg", "120.0", "out of range"),
                    ("state_timeout_s", "abc", "Wrong parameter type")],
           accepted=[("dob.k_per_s", "[10, 25, 25, 20]", [10.0, 25.0, 25.0, 20.0]),
                     ("setpoint_timeout_s", "1", 1.0)],
           read_only=["vehicle.mass_kg", "rate_hz", "dob.normalisation", "frame_prefix"])
    assert proc.poll() is None


def test_ir_beacon_tracker(start_node, param_client):
    proc = start_node("ir_beacon_tracker", "ir_beacon_tracker_node")
    client = param_client("ir_beacon_tracker")
    _check(client,
           refused=[("gate_chi2", "-1.0", "out of range"),
                    ("pixel_sigma_px", "0.0", "must be > 0"),
                    ("init_detections", "40", "switch_detections"),  # must stay <= switch_detections
                    # `ros2 param set` makes a mixed int/float list a string: refused by type
                    ("camera_mount.R_BC_rowmajor", "[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]",
                     "Wrong parameter type"),
                    ("camera_mount.R_BC_rowmajor", "[2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]",
                     "rotation matrix")],
           accepted=[("pixel_sigma_px", "1", 1.0),
                     ("camera_mount.p_BC_B_m", "[0.01, 0.0, -0.05]", [0.01, 0.0, -0.05])],
           read_only=["odom_history_s", "range_max_age_s"])
    assert proc.poll() is None


def test_rover_sim(start_node, param_client):
    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", "mode:=realtime",
                      "-p", "publish_ground_truth:=false", "-p", "camera.rate_hz:=10")
    client = param_client("rover_sim")
    _check(client,
           refused=[("lockstep_timeout_s", "-1.0", "must be > 0"),
                    ("lockstep_timeout_s", ".nan", "must be a finite number"),
                    ("realtime_max_catchup_steps", "0", "must be > 0")],
           accepted=[("lockstep_timeout_s", "2", 2.0)],
           read_only=["rover.speed_mps", "plant.vehicle.mass_kg", "seed"])
    for name, value in (("rover.speed_mps", ".nan"), ("plant.vehicle.mass_kg", "abc")):
        ok, reason = client.set(name, value)  # the examples: refused, not silently ignored
        assert not ok and ("read-only" in reason or "Wrong parameter type" in reason), reason
    assert proc.poll() is None


def test_mavros_bridge(start_node, param_client):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = start_node("mavros_bridge", "mavros_bridge_node", "--ros-args",
                      "-p", f"connection_url:=udpin:127.0.0.1:{port}")
    client = param_client("mavros_bridge")
    _check(client,
           refused=[("hover_throttle", "2.0", "out of range"),
                    ("hover_throttle", ".nan", "out of range"),
                    ("setpoint_timeout_s", "0.001", "setpoint_timeout_s"),  # < one setpoint period
                    ("landing_target_frame", "ecef", "must be one of"),
                    ("max_climb_rate_mps", "fast", "Wrong parameter type")],
           accepted=[("max_climb_rate_mps", "3", 3.0), ("hover_throttle", "0.45", 0.45)],
           read_only=["setpoint_rate_hz", "connection_url", "thrust_mode", "system_id", "frame_prefix",
                      "range_noise_std_m"])
    ok, reason = client.set("setpoint_rate_hz", "-50.0")  # the example
    assert not ok and "read-only" in reason
    assert proc.poll() is None


def test_landing_planner_configured_and_unconfigured(start_node, param_client):
    proc = start_node("landing_planner", "landing_planner_node")
    client = param_client("landing_planner")
    # Unconfigured: any valid value, used at the next configure; nonsense refused.
    _check(client,
           refused=[("descent_rate_max_mps", "abc", "Wrong parameter type"),
                    ("rate_hz", ".nan", "out of range"),
                    ("schedule_mode", "fast", "must be one of"),
                    ("horizontal_close_exit_radius_m", "0.1", "horizontal_close_exit_radius_m")],
           accepted=[("rate_hz", "50", 50.0), ("position_gain_per_s", "3", 3.0)],
           read_only=["frame_prefix"])
    ok, reason = client.set("schedule_mode", "paper")
    assert ok, reason
    _lifecycle(client, "configure")
    # Configured: gains apply at once, the procedure's shape waits for an unconfigured node.
    ok, reason = client.set("schedule_mode", "improved")
    assert not ok and "only while unconfigured" in reason
    ok, reason = client.set("rate_hz", "100")
    assert not ok and "only while unconfigured" in reason
    ok, reason = client.set("velocity_gain_per_s", "5")
    assert ok, reason
    assert proc.poll() is None


def test_landing_planner_configure_failure_is_reported_with_its_reason(start_node, param_client, spin):
    proc = start_node("landing_planner", "landing_planner_node", "--ros-args",
                      "-p", "descent_rate_max_mps:=abc", "-p", "final_descent_rate_mps:=fast")
    client = param_client("landing_planner")
    states = []
    client.node.create_subscription(String, itf.PLANNER_STATE, lambda m: states.append(json.loads(m.data)),
                                    itf.STATE_QOS)
    # Said at start-up already, before anyone tries to configure.
    assert spin(client.executor, lambda: any("error" in s for s in states), 10.0), states
    assert "descent_rate_max_mps" in states[-1]["error"] and states[-1]["phase"] == "UNCONFIGURED"
    assert _lifecycle(client, "configure", expect=False) is False
    assert spin(client.executor, lambda: "configure failed" in states[-1].get("error", ""), 10.0), states
    state = states[-1]
    assert state["phase"] == "UNCONFIGURED" and state["lifecycle"] == "unconfigured"
    assert "descent_rate_max_mps" in state["error"]
    assert "configure failed" in proc.output() and "descent_rate_max_mps" in proc.output()
    ok, reason = client.set("descent_rate_max_mps", "1.2")  # fix the first ...
    assert ok, reason
    assert _lifecycle(client, "configure", expect=False) is False  # ... the second still holds it back
    assert "final_descent_rate_mps" in proc.output()
    ok, reason = client.set("final_descent_rate_mps", "0.8")  # ... fix the second too
    assert ok, reason
    assert _lifecycle(client, "configure") is True  # ... and configure works
    assert client.get("final_descent_rate_mps").double_value == 0.8
    assert proc.poll() is None


def test_landing_planner_autostart_is_read_only_and_a_bad_value_stops_the_node(start_node, param_client):
    """The same for frame_prefix (issue 18): read once at start-up, never fixable by configure."""
    import time

    proc = start_node("landing_planner", "landing_planner_node")
    for name, value in (("autostart", "true"), ("frame_prefix", "uav2/")):
        ok, reason = param_client("landing_planner").set(name, value)
        assert not ok and "read-only" in reason, (name, reason)
    bad = {name: start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", override)
           for name, override in (("autostart", "autostart:=1"), ("frame_prefix", "frame_prefix:=/uav1"))}
    deadline = time.monotonic() + 15.0
    while any(b.poll() is None for b in bad.values()) and time.monotonic() < deadline:
        time.sleep(0.05)  # waiting for the processes to exit, not for ROS discovery
    for name, b in bad.items():
        assert b.poll() == 2 and f"parameter '{name}'" in b.output(), b.output()
    assert proc.poll() is None


def _lifecycle(client, label: str, expect: bool = True) -> bool:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState

    ids = {"configure": Transition.TRANSITION_CONFIGURE, "activate": Transition.TRANSITION_ACTIVATE}
    change = client.node.create_client(ChangeState, itf.PLANNER_CHANGE_STATE_SRV)
    reply = client.call(change, ChangeState.Request(transition=Transition(id=ids[label])))
    assert reply.success == expect, label
    return reply.success


@pytest.mark.parametrize("pkg, exe, override, name", [
    ("dob_controller", "dob_controller_node", "rate_hz:=400", "rate_hz"),
    ("ir_beacon_tracker", "ir_beacon_tracker_node", "gate_chi2:=12", "gate_chi2"),
    ("landing_planner", "landing_planner_node", "descent_rate_max_mps:=2", "descent_rate_max_mps"),
])
def test_integer_start_up_values_for_float_parameters_are_accepted(start_node, param_client, pkg, exe,
                                                                   override, name):
    proc = start_node(pkg, exe, "--ros-args", "-p", override)
    client = param_client(pkg)
    got = client.get(name)
    assert got.type == ParameterType.PARAMETER_DOUBLE and got.double_value == float(override.split("=")[1])
    assert proc.poll() is None


@pytest.mark.parametrize("pkg, exe", [("dob_controller", "dob_controller_node"),
                                      ("landing_planner", "landing_planner_node"),
                                      ("rover_sim", "rover_sim_node")])
@pytest.mark.parametrize("case", ["typo", "other_node", "missing", "malformed"])
def test_bad_start_up_parameters_are_one_clear_line_and_exit_2(start_node, tmp_path, pkg, exe, case):
    """Issue 16: a typo, another node's YAML, a missing or a malformed file started the node
    silently on its defaults or ended in a traceback."""
    import time

    path = tmp_path / "params.yaml"
    if case == "typo":
        path.write_text(f"{pkg}:\n  ros__parameters:\n    rate_hzz: 400\n")
    elif case == "other_node":
        path.write_text("some_other_node:\n  ros__parameters:\n    rate_hz: 400.0\n")
    elif case == "malformed":
        path.write_text(f"{pkg}:\n  ros__parameters: [rate_hz: 400\n")
    proc = start_node(pkg, exe, "--ros-args", "--params-file", str(path))
    deadline = time.monotonic() + 20.0
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # waiting for the process to exit, not for ROS discovery
    out = proc.output()
    assert proc.poll() == 2, out
    assert "Traceback" not in out and "refusing to start" in out
    expected = {"typo": "did you mean 'rate_hz'", "other_node": "has no section for node",
                "missing": "cannot read the parameter file", "malformed": "is not valid YAML"}[case]
    if pkg == "rover_sim" and case == "typo":
        expected = "unknown parameter"  # the simulator has no rate_hz: no close name to offer
    assert expected in out, out
