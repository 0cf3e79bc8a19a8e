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


def _fuzz_sim(proc, node, executor, spin, inputs, seed, name, rounds, before_attack=lambda: True):
    """Attack rover_sim on ``inputs`` (hostile half), then check it is up, its /quad/odom finite and
    plausible throughout, flowing after, and bad input counted, never a callback error."""
    events = []
    node.create_subscription(String, itf.SIM_EVENTS, lambda m: events.append(json.loads(m.data)),
                             itf.STATE_QOS)
    run = FuzzRun(node, executor, spin, inputs=inputs,
                  outputs={itf.QUAD_ODOM: (Odometry, itf.SENSOR_QOS, _state_ok)}, seed=seed)
    assert run.wait_matched()
    assert before_attack(), proc.output()[-2000:]
    run.attack(rounds_from_env(rounds), hostile_fraction=0.5, period_s=0.002)
    recovered = run.recover(50, itf.QUAD_ODOM) if proc.poll() is None else 0
    report = {**run.report(), "recovered_outputs": recovered}
    record(name, report, proc)
    assert proc.poll() is None, proc.output()[-3000:]
    assert recovered > 0
    assert report["hostile"] > 0.3 * rounds_from_env(rounds) and report["violations"] == [], \
        report["violations"][:5]
    assert spin(executor, lambda: events and sum(events[-1]["rejected_inputs"].values()) > 0, 5.0)
    assert not any(k.endswith("_error") for k in events[-1]["rejected_inputs"]), events[-1]["rejected_inputs"]
    return events[-1]["rejected_inputs"]


def test_fuzzed_commands_never_reach_the_plant(start_node, rclpy_context, executor, spin):
    import rclpy

    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", "mode:=realtime",
                      "-p", "initial_z_m:=3.0", "-p", "camera.rate_hz:=10",
                      "-p", "publish_ground_truth:=false")
    node = rclpy.create_node("sim_fuzzer", context=rclpy_context)
    executor.add_node(node)
    _fuzz_sim(proc, node, executor, spin, {itf.WRENCH_CMD: (WrenchStamped, itf.COMMAND_QOS, _wrench)},
              17, "rover_sim", 500)


def test_fuzzed_tracker_answers_never_stop_the_lockstep_world(start_node, rclpy_context, executor, spin):
    """Lockstep with the 'visible' barrier only: hostile /landing_target/visible (wrong stamps,
    strings, ...) interleaved with good answers to the newest image. Each bad one is refused
    and counted; the world keeps stepping on the good ones, its state finite and plausible."""
    import rclpy
    from precland_common.ros.conversions import stamp_to_ns
    from sensor_msgs.msg import Image

    from precland_interfaces.msg import TargetVisibility

    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", "lockstep_barriers:=[visible]",
                      "-p", "lockstep_wait_for:=[visible]", "-p", "lockstep_timeout_s:=1.0",
                      "-p", "publish_ground_truth:=false")
    node = rclpy.create_node("sim_visible_fuzzer", context=rclpy_context)
    executor.add_node(node)
    newest_image_ns = [0]
    node.create_subscription(Image, itf.CAMERA_IMAGE,
                             lambda m: newest_image_ns.__setitem__(0, stamp_to_ns(m.header.stamp)),
                             itf.SENSOR_QOS)

    def _answer(_t_ns):  # a good answer: the newest image's stamp (the fuzzer's clock is not sim time)
        msg = TargetVisibility(visible=False)
        msg.header.stamp = stamp_from_ns(newest_image_ns[0])
        return msg

    # The first image before the attack: good answers then answer images, not t = 0 (a best-effort
    # image missed costs the dead-node limit once, then the next one comes).
    rejected = _fuzz_sim(proc, node, executor, spin,
                         {itf.LANDING_TARGET_VISIBLE: (TargetVisibility, itf.COMMAND_QUEUE_QOS, _answer)},
                         23, "rover_sim_visible", 300,
                         before_attack=lambda: spin(executor, lambda: newest_image_ns[0] > 0, 15.0))
    assert rejected.get("visible_future", 0) > 0, rejected
