"""Fuzz: rover_sim_node (real time) under hostile /quad/wrench_cmd, interleaved with good commands.

The simulated world never takes a bad command: the node stays up, keeps publishing a finite,
plausible state, and counts what it refused. PRECLAND_FUZZ_ROUNDS scales it (bench/fuzz_soak.py).
"""

import json

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.envelope import Envelope
from precland_common.core.vehicle import GRAVITY_MPS2, VehicleParams
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import stamp_from_ns, vehicle_state_from_odometry
from precland_common.testing.fuzz import FuzzRun, record, rounds_from_env
from std_msgs.msg import String

HOVER_N = VehicleParams().mass_kg * GRAVITY_MPS2


def _wrench(t_ns):
    msg = WrenchStamped()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = itf.BODY_FRAME
    msg.wrench.force.z = HOVER_N
    return msg


def _state_ok(msg):
    try:
        vehicle_state_from_odometry(msg, Envelope())
    except ValueError as exc:
        return str(exc)
    return None


def test_fuzzed_commands_never_reach_the_plant(start_node, rclpy_context, executor, spin):
    import rclpy

    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", "mode:=realtime",
                      "-p", "initial_z_m:=3.0", "-p", "camera.rate_hz:=10",
                      "-p", "publish_ground_truth:=false")
    node = rclpy.create_node("sim_fuzzer", context=rclpy_context)
    executor.add_node(node)
    events = []
    node.create_subscription(String, itf.SIM_EVENTS, lambda m: events.append(json.loads(m.data)),
                             itf.STATE_QOS)
    run = FuzzRun(node, executor, spin, inputs={itf.WRENCH_CMD: (WrenchStamped, itf.COMMAND_QOS, _wrench)},
                  outputs={itf.QUAD_ODOM: (Odometry, itf.SENSOR_QOS, _state_ok)}, seed=17)
    assert run.wait_matched()
    run.attack(rounds_from_env(500), hostile_fraction=0.5, period_s=0.002)
    recovered = run.recover(50, itf.QUAD_ODOM) if proc.poll() is None else 0
    report = {**run.report(), "recovered_outputs": recovered}
    record("rover_sim", report, proc)
    assert proc.poll() is None, proc.output()[-3000:]
    assert recovered > 0
    assert report["hostile"] > 150 and report["violations"] == [], report["violations"][:5]
    assert spin(executor, lambda: events and sum(events[-1]["rejected_inputs"].values()) > 0, 5.0)
    assert not any(k.endswith("_error") for k in events[-1]["rejected_inputs"]), events[-1]["rejected_inputs"]
