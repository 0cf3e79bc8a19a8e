"""Fuzz: the installed planner node, configured, active and landing, under hostile inputs.

Good traffic (a vehicle hovering 3 m up, the lidar on the platform top, the rover's GPS and
a tracker estimate of a target right below) on every input topic, each message replaced by a
hostile copy (precland_common.testing.fuzz.mutate: NaN/inf/1e30/1e39/1e308, zero and
denormal quaternions, stamps far in the past/future, wrong frames, resized arrays) with
probability 0.5, seeded. The node must stay up, every setpoint must be finite, a unit
quaternion tilted at most tilt_max_deg, at an altitude inside the envelope, and setpoints
must keep coming once the attack stops. PRECLAND_FUZZ_ROUNDS sets the rounds (the soak
benchmark), PRECLAND_FUZZ_REPORT collects the report.
"""

import json
import math
import time

import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped
from landing_planner.core.params import PlannerParams
from nav_msgs.msg import Odometry
from precland_common.core.envelope import Envelope
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import stamp_from_ns
from precland_common.testing.fuzz import FuzzRun, record, rounds_from_env
from precland_common.testing.messages import hover_odometry, lidar_range
from sensor_msgs.msg import Range
from std_msgs.msg import String
from std_srvs.srv import Trigger

from precland_interfaces.msg import TargetVisibility

ROUNDS = rounds_from_env(2000)
SEED = 16
ENVELOPE = Envelope()
TILT_MAX_DEG = PlannerParams().tilt_max_deg
ALTITUDE_M = 3.0


def _odom(t_ns):
    return hover_odometry(t_ns, ALTITUDE_M)


def _range(t_ns):
    return lidar_range(t_ns, ALTITUDE_M - 0.2)


def _gps(t_ns):
    msg = PointStamped()
    msg.header.stamp = stamp_from_ns(t_ns)
    msg.header.frame_id = itf.WORLD_FRAME
    msg.point.x, msg.point.y, msg.point.z = 0.5, 0.2, 0.2
    return msg


def _visible(t_ns):
    msg = TargetVisibility(visible=True)
    msg.header.stamp = stamp_from_ns(t_ns - 20_000_000)  # the frame of _target's estimate
    return msg


def _target(t_ns):
    msg = Odometry()
    msg.header.stamp = stamp_from_ns(t_ns - 20_000_000)  # the tracker is 20 ms late
    msg.header.frame_id, msg.child_frame_id = itf.TARGET_RELATIVE_FRAME, itf.TARGET_FRAME
    p = msg.pose.pose.position
    p.x, p.y, p.z = 0.1, -0.05, -(ALTITUDE_M - 0.2)
    msg.pose.pose.orientation.w = 1.0
    msg.twist.covariance[35] = itf.UNKNOWN_VARIANCE
    return msg


def _check_setpoint(msg):
    o, z = msg.pose.orientation, msg.pose.position.z
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
    if abs(norm - 1.0) > 1e-6:
        return f"quaternion norm {norm}"
    tilt_deg = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (o.x * o.x + o.y * o.y)))))
    if tilt_deg > TILT_MAX_DEG + 1e-6:
        return f"tilt {tilt_deg:.3f} deg"
    return ENVELOPE.altitude_violation(z)


def test_landing_planner_survives_hostile_input_and_recovers(start_node, rclpy_context, executor, spin):
    proc = start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", "autostart:=true")
    node = rclpy.create_node("landing_planner_fuzzer", context=rclpy_context)
    executor.add_node(node)
    run = FuzzRun(node, executor, spin, seed=SEED,
                  inputs={itf.QUAD_ODOM: (Odometry, itf.SENSOR_QOS, _odom),
                          itf.QUAD_RANGE: (Range, itf.SENSOR_QOS, _range),
                          itf.ROVER_GPS: (PointStamped, itf.SENSOR_QOS, _gps),
                          itf.LANDING_TARGET_ODOM: (Odometry, itf.COMMAND_QOS, _target),
                          itf.LANDING_TARGET_VISIBLE: (TargetVisibility, itf.COMMAND_QOS, _visible)},
                  outputs={itf.SETPOINT_ATT_ALT: (PoseStamped, None, _check_setpoint),
                           itf.PLANNER_STATE: (String, itf.STATE_QOS, None)})
    assert run.wait_matched(), proc.output()  # autostart: configured and active, subscriptions up

    def phase():
        states = run.outputs[itf.PLANNER_STATE]
        return json.loads(states[-1].data)["phase"] if states else None

    # Landing before the attack: start_landing once setpoints show the planner has fresh odometry,
    # with good traffic meanwhile (attack(..., 0.0): good rounds, no pause after them) so that it
    # still has when the call is handled.
    assert any(run.recover(10, itf.SETPOINT_ATT_ALT) > 0 for _ in range(100)), proc.output()
    start = node.create_client(Trigger, itf.START_LANDING_SRV)
    assert spin(executor, start.service_is_ready, 20.0)
    run.attack(20, hostile_fraction=0.0)
    reply = start.call_async(Trigger.Request())
    for _ in range(100):
        if reply.done():
            break
        run.attack(10, hostile_fraction=0.0)
    assert reply.done() and reply.result().success, reply.result()
    for _ in range(100):
        if phase() == "DESCEND":
            break
        run.attack(10, hostile_fraction=0.0)
    assert phase() == "DESCEND", phase()

    t0 = time.monotonic()
    run.attack(ROUNDS, hostile_fraction=0.5)
    recovered = run.recover(100, itf.SETPOINT_ATT_ALT)
    report = {**run.report(), "duration_s": round(time.monotonic() - t0, 1), "recovered_outputs": recovered}
    report["rejected"] = json.loads(run.outputs[itf.PLANNER_STATE][-1].data).get("rejected", {})
    report["phase_after"] = phase()
    record("landing_planner", report, proc)
    print(report)
    assert proc.poll() is None, proc.output()
    assert report["hostile"] > ROUNDS  # about half of 5 messages a round
    assert report["violations"] == [], report["violations"][:10]
    assert recovered > 0, (report, proc.output()[-3000:])

    # Counted by reason, never as a callback error; the odometry is read as bytes and the
    # corrupted ones among the hostile messages (FuzzRun's wire attacks) are refused by name.
    def rejected():
        return json.loads(run.outputs[itf.PLANNER_STATE][-1].data).get("rejected", {})
    assert any(k.startswith("wire_") for k in report["hostile_by_kind"]), report["hostile_by_kind"]
    assert spin(executor, lambda: rejected().get("odom_malformed", 0) > 0, 5.0), rejected()
    assert not any(k.endswith("_error") for k in rejected()), rejected()
