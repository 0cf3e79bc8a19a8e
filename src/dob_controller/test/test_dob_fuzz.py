"""Fuzz: dob_controller_node under hostile /quad/odom and setpoints, interleaved with good ones.

Whatever arrives, the node stays up, every wrench it publishes is finite and within what the
motors can make, every disturbance estimate is finite, and good input gets good commands
again once the attack stops. PRECLAND_FUZZ_ROUNDS scales it (bench/fuzz_soak.py).
"""

import json

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.rotations import quat_from_euler
from precland_common.core.vehicle import VehicleParams
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import stamp_from_ns
from precland_common.testing.fuzz import FuzzRun, record, rounds_from_env
from std_msgs.msg import String

VEHICLE = VehicleParams()
Q = quat_from_euler(0.02, -0.01, 0.3)


def _odom(t_ns):
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id, msg.child_frame_id = itf.WORLD_FRAME, itf.BODY_FRAME
    msg.pose.pose.position.x, msg.pose.pose.position.z = 1.0, 2.0
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in Q)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = 0.3, 0.05
    return msg


def _setpoint(t_ns):
    msg = PoseStamped()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = itf.WORLD_FRAME
    msg.pose.position.z = 2.2
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quat_from_euler(0.05, 0.0, 0.3))
    return msg


def _wrench_ok(msg):
    f = VEHICLE.motor_force_max_n
    u = np.array([msg.wrench.force.z, msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z])
    limits = np.array([4 * f, VEHICLE.arm_length_m * f, VEHICLE.arm_length_m * f,
                       2 * VEHICLE.force_to_torque_m * f]) * (1 + 1e-9)
    if u[0] < 0.0 or np.any(np.abs(u) > limits):
        return f"wrench {u.tolist()} outside the motors' limits"
    return None


def test_fuzzed_inputs_never_make_a_bad_command(start_node, rclpy_context, executor, spin):
    import rclpy

    proc = start_node("dob_controller", "dob_controller_node")
    node = rclpy.create_node("dob_fuzzer", context=rclpy_context)
    executor.add_node(node)
    statuses = []
    node.create_subscription(String, itf.CONTROLLER_STATUS, statuses.append, itf.STATE_QOS)
    run = FuzzRun(node, executor, spin,
                  inputs={itf.QUAD_ODOM: (Odometry, itf.SENSOR_QOS, _odom),
                          itf.SETPOINT_ATT_ALT: (PoseStamped, itf.COMMAND_QOS, _setpoint)},
                  outputs={itf.WRENCH_CMD: (WrenchStamped, None, _wrench_ok),
                           itf.DISTURBANCE_ESTIMATE: (AccelStamped, None, None)}, seed=16)
    assert run.wait_matched()
    run.attack(20, hostile_fraction=0.0)  # good traffic first: the controller is tracking
    run.attack(rounds_from_env(600))
    recovered = run.recover(100, itf.WRENCH_CMD) if proc.poll() is None else 0
    report = {**run.report(), "recovered_outputs": recovered}
    record("dob_controller", report, proc)
    assert proc.poll() is None, proc.output()[-3000:]
    assert recovered >= 50  # commanding again (best-effort odometry)
    assert report["hostile"] > 200 and report["violations"] == [], report["violations"][:5]

    # Counted by reason, never as a callback error; the state is read as bytes and the corrupted
    # ones among the hostile messages (FuzzRun's wire attacks) are refused by name.
    def rejected():
        return json.loads(statuses[-1].data)["rejections"] if statuses else {}
    assert any(k.startswith("wire_") for k in report["hostile_by_kind"]), report["hostile_by_kind"]
    assert spin(executor, lambda: rejected().get("odom_malformed", 0) > 0, 5.0), rejected()
    assert not any(k.endswith("_error") for k in rejected()), rejected()
