"""rover_sim_node across processes: topics, lockstep barrier, timeouts, determinism, bad input."""

import json
import math

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.rotations import euler_from_quat, quat_from_euler, rotation_from_quat
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2, VehicleParams
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import stamp_from_ns, stamp_to_ns
from precland_common.ros.diagnostics import find_status, status_level, status_values, subscribe
from rosgraph_msgs.msg import Clock
from rover_sim.core.camera import CameraParams
from rover_sim.core.sensors import StateEstimate, StateEstimateParams
from rover_sim.core.sim import SimParams
from rover_sim.params import DOCS, NodeParams, build, build_all, clock_period_steps, defaults
from sensor_msgs.msg import CameraInfo, Image, Imu, Range
from std_msgs.msg import String

from precland_interfaces.msg import TargetVisibility
from rover_sim import conversions as conv

VEH = VehicleParams()


# -- pure conversions and parameters -------------------------------------------------------

def test_odometry_twist_is_in_body_axes():
    q = quat_from_euler(0.0, 0.0, math.pi / 2)  # nose north
    est = StateEstimate(np.array([1.0, 2.0, 3.0]), np.array([2.0, 0.0, 0.5]), q, np.array([0.1, 0.2, 0.3]))
    msg = conv.odometry_msg(5_002_500_000, est, StateEstimateParams())
    assert (msg.header.frame_id, msg.child_frame_id) == ("map", "base_link")
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (5, 2_500_000)
    lin = msg.twist.twist.linear
    assert (lin.x, lin.y, lin.z) == pytest.approx((0.0, -2.0, 0.5))  # east = body right
    assert msg.twist.twist.angular.z == pytest.approx(0.3)
    assert msg.pose.covariance[0] == pytest.approx(0.5 ** 2 + 0.02 ** 2)
    again = conv.odometry_msg(7, est, StateEstimateParams(), msg)
    assert again is msg and msg.header.stamp.nanosec == 7


def test_odometry_and_imu_bytes_are_the_messages():
    """What the node publishes (cdr writers: bytes) is odometry_msg / imu_msg, field for field."""
    from precland_common.core.frames import FrameNames
    from rclpy.serialization import deserialize_message
    from rover_sim.core.sensors import CompanionEstimateParams, ImuSample

    rng = np.random.default_rng(4)
    frames = FrameNames.from_parameter("uav1/")
    params = StateEstimateParams()
    odom = conv.OdometryWriter(params, frames=frames)
    companion = conv.OdometryWriter(params, CompanionEstimateParams(), frames)
    imu = conv.ImuWriter(params, 0.03, 0.002, frames)
    for t_ns in (0, 2_500_000, 12_345_678_900):
        q = quat_from_euler(*rng.normal(size=3) * 0.2)
        est = StateEstimate(rng.normal(size=3), rng.normal(size=3), q, rng.normal(size=3))
        expected = conv.odometry_msg(t_ns, est, params, frames=frames)
        assert deserialize_message(odom(t_ns, est), Odometry) == expected
        assert deserialize_message(companion(t_ns, est), Odometry) == conv.odometry_msg(
            t_ns, est, params, None, CompanionEstimateParams(), frames)
        sample = ImuSample(rng.normal(size=3), rng.normal(size=3), quat_from_euler(0.1, -0.2, 0.3))
        assert deserialize_message(imu(t_ns, sample), Imu) == conv.imu_msg(t_ns, sample, params, 0.03, 0.002,
                                                                            None, frames)
    assert deserialize_message(conv.clock_bytes(7_000_000_001), Clock) == conv.clock_msg(7_000_000_001)


def test_camera_info_matches_the_pinhole_model():
    p = CameraParams()
    info = conv.camera_info_msg(0, p)
    assert info.header.frame_id == "camera_optical" and (info.width, info.height) == (320, 200)
    np.testing.assert_allclose(np.array(info.k).reshape(3, 3), p.camera_matrix())
    assert list(info.d) == [0.0] * 5
    img = conv.image_msg(0, np.zeros((200, 320), np.uint8))
    assert img.encoding == "mono8" and img.step == 320 and len(img.data) == 64000


def test_wrench_validation():
    """The message and its bytes (the node's raw subscription) give the same u and reasons."""
    from rclpy.serialization import serialize_message

    def both(msg):
        return msg, serialize_message(msg)

    msg = WrenchStamped()
    msg.header.frame_id = "base_link"
    msg.wrench.force.z, msg.wrench.torque.x = 26.0, 0.1
    for form in both(msg):
        np.testing.assert_array_equal(conv.wrench_from_msg(form, VEH), [26.0, 0.1, 0.0, 0.0])
    for field, value, reason in (("torque.y", math.nan, "wrench_nonfinite"),
                                 ("force.x", 1.0, "wrench_force_xy"),
                                 ("force.z", 1e4, "wrench_implausible"), ("frame", "map", "wrench_frame")):
        bad = WrenchStamped()
        bad.header.frame_id = "base_link"
        bad.wrench.force.z = 26.0
        if field == "frame":
            bad.header.frame_id = value
        else:
            part, axis = field.split(".")
            setattr(getattr(bad.wrench, part), axis, value)
        for form in both(bad):
            with pytest.raises(conv.InvalidMessage) as info:
                conv.wrench_from_msg(form, VEH)
            assert info.value.reason == reason
    with pytest.raises(conv.InvalidMessage) as info:
        conv.wrench_from_msg(serialize_message(msg)[:-8], VEH)
    assert info.value.reason == "wrench_malformed"


def test_every_parameter_has_a_description_and_is_in_the_yaml(repo_root):
    names = set(defaults())
    assert names <= set(DOCS), sorted(names - set(DOCS))
    assert all(DOCS[n].strip() for n in names)
    y = yaml.safe_load((repo_root / "config" / "rover_sim.yaml").read_text())
    listed = set(y["/**/rover_sim"]["ros__parameters"]) - {"use_sim_time"}
    assert listed == names
    # the YAML's values are the defaults
    built = build(SimParams(), y["/**/rover_sim"]["ros__parameters"])
    assert built == SimParams()
    assert (repo_root / "src/rover_sim/config/rover_sim.yaml").resolve() == \
        (repo_root / "config/rover_sim.yaml").resolve()


def test_building_parameters_names_the_dotted_parameter():
    with pytest.raises(ParameterError) as e:
        build(SimParams(), {"camera.noise_std_dn": -1.0})
    assert e.value.name == "camera.noise_std_dn"
    with pytest.raises(ParameterError) as e:
        build(SimParams(), {"plant.vehicle.mass_kg": 0.0})
    assert e.value.name == "plant.vehicle.mass_kg"
    with pytest.raises(ParameterError) as e:
        build(NodeParams(), {"lockstep_barriers": ["wrench", "bogus"]})
    assert e.value.name == "lockstep_barriers"
    for name, value in (("truth_rate_hz", 0.0), ("truth_rate_hz", float("nan")),
                        ("camera.mount_offset_B_m", [0.0, float("inf"), 0.0])):
        with pytest.raises(ParameterError) as e:  # refused, not a ZeroDivisionError at start-up
            build(SimParams(), {name: value})
        assert e.value.name.startswith(name)
    for value in (-1.0, 150.0, 800.0, float("nan")):  # not a whole divisor of the 400 Hz steps
        with pytest.raises(ParameterError) as e:
            build_all({"clock_rate_hz": value})
        assert e.value.name == "clock_rate_hz"
    with pytest.raises(ParameterError) as e:  # divides 400 Hz, but misses setpoint steps (every 4th)
        build_all({"clock_rate_hz": 400.0 / 3})
    assert e.value.name == "clock_rate_hz" and "setpoint" in str(e.value)
    assert clock_period_steps(*build_all({"clock_rate_hz": 400.0 / 3, "lockstep_barriers": ["wrench"]})) == 3
    assert clock_period_steps(*build_all({"clock_rate_hz": 100.0})) == 4
    assert clock_period_steps(*build_all({})) == 1  # 0: every step
    s = build(SimParams(), {"rover.speed_mps": 8, "camera.mount_offset_B_m": [0.1, 0.0, -0.05]})
    assert s.rover.speed_mps == 8.0 and s.camera.mount_offset_B_m == (0.1, 0.0, -0.05)


# -- across processes --------------------------------------------------------------------

class Responder:
    """Stand-in controller: one wrench per /quad/odom, stamped with that odom's stamp. A copy of
    the last odometry (the simulator's resend of one it has no answer to) is a repeat: counted,
    and its answer sent again, as dob_controller does. skip_every: never answer every n-th state
    (a dead-node test); lose_first: stamps (ns) whose first delivery is dropped, as a lost
    best-effort message."""

    def __init__(self, node, law, skip_every=0, frame_id="base_link", lose_first=()):
        self.node, self.law, self.skip_every, self.frame_id = node, law, skip_every, frame_id
        self.lose_first = set(lose_first)
        self.pub = node.create_publisher(WrenchStamped, itf.WRENCH_CMD, itf.COMMAND_QOS)
        self.odom = []
        self.repeats = []  # stamps (ns) received again
        self._answer = None  # the wrench sent for the newest odometry (None: none)
        node.create_subscription(Odometry, itf.QUAD_ODOM, self._on_odom, itf.SENSOR_QOS)

    def _on_odom(self, msg):
        stamp = stamp_to_ns(msg.header.stamp)
        if stamp in self.lose_first:
            self.lose_first.discard(stamp)
            return
        if self.odom and stamp_to_ns(self.odom[-1].header.stamp) == stamp:
            self.repeats.append(stamp)
            if self._answer is not None:
                self.pub.publish(self._answer)
            return
        self.odom.append(msg)
        self._answer = None
        if self.skip_every and len(self.odom) % self.skip_every == 0:
            return
        self._answer = conv_wrench(msg.header.stamp, self.law(msg), self.frame_id)
        self.pub.publish(self._answer)


def conv_wrench(stamp, u, frame_id="base_link"):
    w = WrenchStamped()
    w.header.stamp = stamp
    w.header.frame_id = frame_id
    w.wrench.force.z, w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = (float(c) for c in u)
    return w


def idle(_msg):
    return [0.0, 0.0, 0.0, 0.0]


def descend(msg):
    """Level attitude hold and a 0.4 m/s descent, from the (noisy) state estimate only."""
    o = msg.pose.pose.orientation
    q = np.array([o.x, o.y, o.z, o.w])
    roll, pitch, _ = euler_from_quat(q)
    w = msg.twist.twist.angular
    lin = msg.twist.twist.linear
    vz = (rotation_from_quat(q) @ [lin.x, lin.y, lin.z])[2]
    u1 = VEH.mass_kg * (GRAVITY_MPS2 + 3.0 * (-0.4 - vz))
    return [u1, -VEH.inertia_x_kgm2 * (60.0 * roll + 12.0 * w.x),
            -VEH.inertia_y_kgm2 * (60.0 * pitch + 12.0 * w.y), -VEH.inertia_z_kgm2 * 5.0 * w.z]


class Recorder:
    def __init__(self, node):
        self.msgs = {}
        for topic, mtype in ((itf.CLOCK, Clock), (itf.QUAD_IMU, Imu), (itf.QUAD_RANGE, Range),
                             (itf.CAMERA_IMAGE, Image), (itf.CAMERA_INFO, CameraInfo),
                             (itf.ROVER_GPS, PointStamped), (itf.SIM_QUAD_TRUTH, Odometry),
                             (itf.SIM_ROVER_TRUTH, Odometry)):
            self.msgs[topic] = []
            node.create_subscription(mtype, topic, self.msgs[topic].append, itf.SENSOR_QOS)
        self.events = []
        node.create_subscription(String, itf.SIM_EVENTS, lambda m: self.events.append(json.loads(m.data)),
                                 itf.STATE_QOS)
        self.diagnostics = []
        subscribe(node, self.diagnostics)

    def finished(self):
        return bool(self.events) and self.events[-1]["finished"]

    def final_diagnostic(self, executor, spin, item):
        """The status 'rover_sim: <item>' of the last /diagnostics, published at the end of the run."""
        def final():
            status = find_status(self.diagnostics, "rover_sim: simulation")
            return status is not None and status_values(status)["finished"] == "True"
        assert spin(executor, final, 10.0), [s.message for a in self.diagnostics for s in a.status]
        return find_status(self.diagnostics, f"rover_sim: {item}")


def run_sim(start_node, rclpy_context, executor, spin, law, args=(), skip_every=0, record=False,
            timeout_s=30.0, lose_first=()):
    node = __import__("rclpy").create_node("rover_sim_test_peer", context=rclpy_context)
    executor.add_node(node)
    responder = Responder(node, law, skip_every, lose_first=lose_first) if law is not None else None
    rec = Recorder(node)
    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", *args)
    ok = spin(executor, lambda: rec.finished() or proc.poll() is not None, timeout_s)
    assert ok and rec.finished(), proc.output()[-3000:]
    return responder, rec, proc


def test_clock_rate_hz_thins_the_clock_not_the_steps(start_node, rclpy_context, executor, spin):
    """clock_rate_hz 100: /clock at each 10 ms of sim time only; every 400 Hz step still flies and
    is answered (odometry and wrench per step), with its exact stamp."""
    responder, rec, _ = run_sim(start_node, rclpy_context, executor, spin, idle,
                                ("-p", "duration_s:=0.5", "-p", "clock_rate_hz:=100.0"))
    assert rec.events[-1]["lockstep_timeouts"] == 0
    assert [stamp_to_ns(m.header.stamp) for m in responder.odom] == [k * 2_500_000 for k in range(200)]
    clocks = [stamp_to_ns(m.clock) for m in rec.msgs[itf.CLOCK]]
    # best effort: a starved reader may miss one, never sees one between the 10 ms ticks
    assert clocks == sorted(clocks) and len(clocks) >= 45 and all(t % 10_000_000 == 0 for t in clocks)


def test_lockstep_publishes_every_topic_in_step_with_the_clock(start_node, rclpy_context, executor, spin):
    responder, rec, proc = run_sim(start_node, rclpy_context, executor, spin, idle,
                                   ("-p", "duration_s:=1.0", "-p", "seed:=3"), record=True)
    ev = rec.events[-1]
    assert ev["lockstep_timeouts"] == 0 and ev["crash"] is None and ev["t_s"] == pytest.approx(1.0)
    odom = responder.odom
    assert len(odom) == 400
    stamps = [stamp_to_ns(m.header.stamp) for m in odom]
    assert stamps == [k * 2_500_000 for k in range(400)]
    clocks = [stamp_to_ns(m.clock) for m in rec.msgs[itf.CLOCK]]
    assert clocks == sorted(clocks) and clocks[:3] == [0, 2_500_000, 5_000_000] and len(clocks) >= 399
    assert odom[0].header.frame_id == "map" and odom[0].child_frame_id == "base_link"
    # standing still on the ground, motors idle: the IMU reads +g along body z
    acc = np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                    for m in rec.msgs[itf.QUAD_IMU]])
    assert len(acc) >= 390 and acc[:, 2].mean() == pytest.approx(GRAVITY_MPS2, abs=0.2)
    # the camera: 50 Hz, exposure stamps, delivered 20 ms later (first frame at t = 20 ms)
    imgs = rec.msgs[itf.CAMERA_IMAGE]
    assert len(imgs) == 49 and stamp_to_ns(imgs[0].header.stamp) == 0
    assert imgs[0].encoding == "mono8" and (imgs[0].width, imgs[0].height) == (320, 200)
    info = rec.msgs[itf.CAMERA_INFO]
    assert [stamp_to_ns(i.header.stamp) for i in info] == [stamp_to_ns(i.header.stamp) for i in imgs]
    # the lidar sees the ground 0 m below (vehicle standing on it), 100 Hz
    ranges = rec.msgs[itf.QUAD_RANGE]
    assert len(ranges) == 100 and all(abs(r.range) < 0.1 for r in ranges)
    assert len(rec.msgs[itf.ROVER_GPS]) == 4  # 5 Hz with 0.2 s latency over 1 s
    truth = rec.msgs[itf.SIM_QUAD_TRUTH]
    assert len(truth) == 100 and truth[0].pose.pose.position.x == pytest.approx(-6.0)
    rover = rec.msgs[itf.SIM_ROVER_TRUTH]
    speed = [m.twist.twist.linear.x for m in rover]
    assert 1.7 < np.mean(speed) < 2.3
    # /diagnostics on sim time, from the lockstep loop: at t = 1 s, the end. The command rate is
    # counted on sim time: one wrench per step, 400 per simulated second, however fast the run.
    run = rec.final_diagnostic(executor, spin, "simulation")
    assert run.message == "finished at t = 1.000 s (duration_s)" and status_level(run) == 0
    assert stamp_to_ns(rec.diagnostics[-1].header.stamp) == 1_000_000_000
    inputs = rec.final_diagnostic(executor, spin, "inputs")
    assert status_level(inputs) == 0 and status_values(inputs)["wrench.rate_hz"] == "400"
    lockstep = rec.final_diagnostic(executor, spin, "lockstep")
    assert status_level(lockstep) == 0 and lockstep.message.startswith("waiting for wrench; 0 timeouts")
    assert {s.name for s in rec.diagnostics[-1].status} == {
        f"rover_sim: {n}" for n in ("simulation", "lockstep", "inputs", "rejections", "touchdown")}
    assert proc.stop() == 0


def test_first_step_waits_for_every_announced_clock_reader(start_node, rclpy_context, executor, spin):
    # Two /clock readers announced, one there (the Recorder): the simulator must not step, so a
    # recorder that matches late still gets the flight from t = 0.
    node = __import__("rclpy").create_node("rover_sim_clock_readers", context=rclpy_context)
    executor.add_node(node)
    responder, rec = Responder(node, idle), Recorder(node)
    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", "duration_s:=0.2",
                      "-p", "lockstep_wait_for_clock_readers:=2")
    # Once the simulator's /clock writer and our odom reader have matched, it would step now...
    assert spin(executor, lambda: node.count_publishers(itf.CLOCK) > 0 and proc.poll() is None, 20.0)
    spin(executor, lambda: bool(responder.odom) or proc.poll() is not None, 1.5)
    assert not responder.odom and not rec.msgs[itf.CLOCK], "stepped with one of two /clock readers"
    late = []
    node.create_subscription(Clock, itf.CLOCK, late.append, itf.SENSOR_QOS)
    assert spin(executor, lambda: rec.finished() or proc.poll() is not None, 30.0) and rec.finished()
    assert late and min(stamp_to_ns(m.clock) for m in late) < 50_000_000  # the late reader saw the start
    assert len(responder.odom) == 80 and rec.events[-1]["lockstep_timeouts"] == 0
    assert proc.stop() == 0


def test_missing_commands_are_counted_as_lockstep_timeouts(start_node, rclpy_context, executor, spin):
    _, rec, _ = run_sim(start_node, rclpy_context, executor, spin, idle, (
        "-p", "duration_s:=0.5", "-p", "lockstep_timeout_s:=1.0"), skip_every=50)
    ev = rec.events[-1]
    assert ev["lockstep_timeouts_by_barrier"]["wrench"] == 4  # odom 50, 100, 150, 200 of 200
    # Nothing else: no planner or tracker here (a clean clone once counted a fifth, another
    # barrier's: likely a killed node of an earlier test still in discovery on a reused domain
    # id, which precland_common.ros.domains now lets rest; a 1 s limit, not 0.3 s, for load).
    assert ev["lockstep_timeouts"] == 4, ev["lockstep_timeouts_by_barrier"]


def test_a_lost_odometry_is_resent_and_answered_instead_of_timing_out(start_node, rclpy_context, executor,
                                                                      spin):
    """The first delivery of two odometries lost (as a best-effort message is, to a reader that
    matched late): each is published again after lockstep_resend_s, byte for byte, answered, and
    the step goes on with that answer; no dead-node timeout."""
    lost = (0, 100 * 2_500_000)  # step 0 (the start-up race) and step 100
    responder, rec, _ = run_sim(start_node, rclpy_context, executor, spin, idle, (
        "-p", "duration_s:=0.5", "-p", "lockstep_resend_s:=0.2", "-p", "lockstep_timeout_s:=20.0"),
        lose_first=lost)
    ev = rec.events[-1]
    assert ev["lockstep_timeouts"] == 0, ev
    assert ev["lockstep_resends"] >= 2  # more only if a copy is itself late beside other work
    # each stamp once, in order: the copies of the lost ones took their place
    assert [stamp_to_ns(m.header.stamp) for m in responder.odom] == [k * 2_500_000 for k in range(200)]


def test_lockstep_resend_s_zero_never_resends(start_node, rclpy_context, executor, spin):
    lost = 10 * 2_500_000
    responder, rec, _ = run_sim(start_node, rclpy_context, executor, spin, idle, (
        "-p", "duration_s:=0.1", "-p", "lockstep_resend_s:=0.0", "-p", "lockstep_timeout_s:=1.0"),
        lose_first=(lost,))
    ev = rec.events[-1]
    assert ev["lockstep_resends"] == 0 and ev["lockstep_timeouts_by_barrier"]["wrench"] >= 1, ev
    assert lost not in [stamp_to_ns(m.header.stamp) for m in responder.odom] and not responder.repeats


def test_odometry_latency_keeps_the_lockstep_contract(start_node, rclpy_context, executor, spin):
    responder, rec, _ = run_sim(start_node, rclpy_context, executor, spin, idle, (
        "-p", "duration_s:=0.25", "-p", "estimate.latency_s:=0.01"))
    assert rec.events[-1]["lockstep_timeouts"] == 0
    stamps = [stamp_to_ns(m.header.stamp) for m in responder.odom]
    assert stamps == [k * 2_500_000 for k in range(100 - 4)]  # 10 ms = 4 steps behind the clock


def answer(image_stamp_ns: int, visible: bool = False) -> TargetVisibility:
    """The tracker's answer to the image stamped ``image_stamp_ns``."""
    msg = TargetVisibility(visible=visible)
    msg.header.stamp = stamp_from_ns(image_stamp_ns)
    return msg


class StandInTracker:
    """Answers each image with one /landing_target/visible once it has odometry on ``topic``
    stamped at least the image's stamp minus 5 ms, as the tracker pairs images (offset 0), in
    float seconds as it does; with ``imu_period_s``, also an /quad/imu sample within 1.5
    periods of the image (the tracker's wait_for_imu, ImuHistory.covers)."""

    def __init__(self, node, topic, imu_period_s=None, future_copies=(), malformed_copies=()):
        """``future_copies``: after the answers with these indices, the same answer stamped an
        hour ahead (a tracker with a broken clock); ``malformed_copies``: the same answer with
        a nanosec of 1e9 or more (see ``malformed``)."""
        self.malformed_copies = set(malformed_copies)
        # A deep queue: an answer and its future copy go out back to back (keep-last-1 may drop one).
        self.pub = node.create_publisher(TargetVisibility, itf.LANDING_TARGET_VISIBLE, itf.COMMAND_QUEUE_QOS)
        self.odom, self.pending, self.answered, self.imu = [], [], [], []
        self.imu_period_s = imu_period_s
        self.future_copies = set(future_copies)
        node.create_subscription(Image, itf.CAMERA_IMAGE, self._on_image, itf.SENSOR_QOS)
        node.create_subscription(Odometry, topic, self._on_odom, itf.SENSOR_HISTORY_QOS)
        if imu_period_s is not None:
            node.create_subscription(Imu, itf.QUAD_IMU, self._on_imu, itf.SENSOR_HISTORY_QOS)

    def _on_image(self, msg):
        self.pending.append(stamp_to_ns(msg.header.stamp))
        self._answer()

    def _on_odom(self, msg):
        if self.odom and self.odom[-1].header.stamp == msg.header.stamp:
            return  # a resend: the tracker's history keeps one sample per stamp
        self.odom.append(msg)
        self._answer()

    def _on_imu(self, msg):
        self.imu.append(stamp_to_ns(msg.header.stamp))
        self._answer()

    def _covered(self, image_ns):
        if self.imu_period_s is None:
            return True
        return bool(self.imu) and self.imu[-1] * 1e-9 >= image_ns * 1e-9 - 1.5 * self.imu_period_s

    def _answer(self):
        newest = stamp_to_ns(self.odom[-1].header.stamp) if self.odom else None
        while self.pending and newest is not None and self.pending[0] * 1e-9 <= newest * 1e-9 + 0.005 \
                and self._covered(self.pending[0]):
            self.answered.append(self.pending.pop(0))
            self.pub.publish(answer(self.answered[-1]))
            if len(self.answered) - 1 in self.future_copies:
                self.pub.publish(answer(self.answered[-1] + 3600 * 1_000_000_000))
            if len(self.answered) - 1 in self.malformed_copies:
                self.pub.publish(malformed(answer(self.answered[-1])))


def malformed(msg):
    """``msg`` with its stamp written as sec - 1 and nanosec + 1e9: the same sum, no valid stamp."""
    msg.header.stamp.sec -= 1
    msg.header.stamp.nanosec += 1_000_000_000
    return msg


class StandInPlanner:
    """A setpoint stamped t at every 10 ms tick of /clock once it has odometry on ``topic`` (the
    planner publishes none without a vehicle state)."""

    def __init__(self, node, topic, lose_odom=0, malformed_copies=()):
        """``lose_odom``: the first n odometries never arrive (a reader that matched late);
        ``malformed_copies``: after the setpoints with these indices, a copy with a nanosec of
        1e9 or more (see ``malformed``)."""
        # A deep queue: a setpoint and its copy go out back to back.
        self.pub = node.create_publisher(PoseStamped, itf.SETPOINT_ATT_ALT, itf.COMMAND_QUEUE_QOS)
        self.has_odom, self.sent, self.lose_odom = False, [], lose_odom
        self.malformed_copies = set(malformed_copies)
        self.stepped = None  # the clock (ns) of the last 10 ms step, with or without a setpoint
        node.create_subscription(Odometry, topic, self._on_odom, itf.SENSOR_QOS)
        node.create_subscription(Clock, itf.CLOCK, self._on_clock, itf.SENSOR_QOS)

    def _on_odom(self, _msg):
        if self.lose_odom > 0:
            self.lose_odom -= 1
            return
        self.has_odom = True

    def _on_clock(self, msg):
        """As landing_planner steps: once per 10 ms tick; a copy of that tick's clock sends its
        setpoint again, or steps again if it had none (no vehicle state then)."""
        t = stamp_to_ns(msg.clock)
        if t <= 0 or t % 10_000_000:
            return
        if self.stepped is not None and t < self.stepped:
            return
        if t == self.stepped and self.sent and self.sent[-1] == t:
            self.pub.publish(self._setpoint(msg.clock))
            return
        self.stepped = t
        if self.has_odom:
            self.sent.append(t)
            self.pub.publish(self._setpoint(msg.clock))
            if len(self.sent) - 1 in self.malformed_copies:
                self.pub.publish(malformed(self._setpoint(msg.clock)))

    @staticmethod
    def _setpoint(stamp):
        sp = PoseStamped()
        sp.header.stamp = stamp
        return sp


def run_with_tracker(start_node, rclpy_context, executor, spin, args, imu_period_s=None, future_copies=(),
                     planner_loses_odom=0, timeout_s=2.0, malformed_copies=()):
    node = __import__("rclpy").create_node("rover_sim_test_tracker", context=rclpy_context)
    executor.add_node(node)
    responder = Responder(node, idle)
    tracker = StandInTracker(node, itf.QUAD_ODOM_COMPANION, imu_period_s, future_copies, malformed_copies)
    StandInPlanner(node, itf.QUAD_ODOM_COMPANION, planner_loses_odom, malformed_copies)
    rec = Recorder(node)
    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", f"lockstep_timeout_s:={timeout_s}",
                      "-p", "lockstep_wait_for:=[wrench, visible, setpoint]", *args)
    assert spin(executor, lambda: rec.finished() or proc.poll() is not None, 60.0), proc.output()[-2000:]
    return responder, tracker, rec.events[-1]


def test_a_planner_that_lost_its_first_odometry_gets_it_again(start_node, rclpy_context, executor, spin):
    """The planner publishes no setpoint before it has a vehicle state: one whose reader lost the
    first odometries would hold the setpoint barrier until the dead-node limit. The simulator
    resends the newest /quad/odom_companion and /clock instead; the barrier then holds."""
    _, tracker, ev = run_with_tracker(start_node, rclpy_context, executor, spin, (
        "-p", "duration_s:=0.25", "-p", "lockstep_resend_s:=0.2"), planner_loses_odom=4, timeout_s=20.0)
    assert ev["lockstep_timeouts"] == 0, ev
    assert ev["lockstep_resends"] >= 1
    assert len(tracker.answered) == 12  # the images answered as ever (the copies are no new samples)


def test_future_stamped_tracker_answers_are_rejected_and_never_fake_the_barrier(start_node, rclpy_context,
                                                                               executor, spin):
    """/landing_target/visible is stamped with the image it answers: one stamped after the newest
    image would hold the barrier of every image to come. Each is rejected and counted; every
    image is still answered (and waited for) by its own stamp."""
    _, tracker, ev = run_with_tracker(start_node, rclpy_context, executor, spin,
                                      ("-p", "duration_s:=0.25"), future_copies=(2, 5, 8))
    assert ev["lockstep_timeouts"] == 0
    assert ev["rejected_inputs"].get("visible_future") == 3, ev["rejected_inputs"]
    # 50 Hz frames over 0.25 s, each answered once, in order
    assert len(tracker.answered) >= 10 and tracker.answered == sorted(set(tracker.answered))


def test_answers_with_a_nanosec_of_1e9_or_more_are_refused_and_counted(start_node, rclpy_context, executor,
                                                                         spin):
    """A stamp written as sec - 1 and nanosec + 1e9 sums to a step's stamp: taken, it could hold a
    barrier it does not answer. Each is refused by name (visible_malformed, setpoint_malformed);
    every image and setpoint step is still answered."""
    _, tracker, ev = run_with_tracker(start_node, rclpy_context, executor, spin,
                                      ("-p", "duration_s:=0.25"), malformed_copies=(2, 5, 8))
    assert ev["lockstep_timeouts"] == 0, ev
    assert ev["rejected_inputs"].get("visible_malformed") == 3, ev["rejected_inputs"]
    assert ev["rejected_inputs"].get("setpoint_malformed") == 3, ev["rejected_inputs"]
    assert len(tracker.answered) >= 10 and tracker.answered == sorted(set(tracker.answered))


def test_companion_stream_is_the_odometry_by_default(start_node, rclpy_context, executor, spin):
    responder, tracker, ev = run_with_tracker(start_node, rclpy_context, executor, spin,
                                              ("-p", "duration_s:=0.25", "-p", "estimate.latency_s:=0.01"))
    assert ev["lockstep_timeouts"] == 0
    odom, companion = responder.odom, tracker.odom
    assert len(companion) == len(odom) == 96
    for a, b in zip(odom, companion):
        assert b.header == a.header and b.child_frame_id == a.child_frame_id
        assert b.pose == a.pose and b.twist == a.twist  # values and covariances
    assert len(tracker.answered) == 12  # every image of 0.25 s (20 ms late), each answered


def test_a_slow_late_companion_stream_defers_the_image_barrier(start_node, rclpy_context, executor, spin):
    """40 Hz, 20 ms late, images stamped on arrival: an image's odometry comes after the image. The
    simulator waits for each answer once the odometry it needs is out, never the dead-node limit
    (waiting for every image at once, as before the companion stream, timed out here; so did
    images 5 ms after an odometry stamp from 1.18 s on, before the 4 ms slack)."""
    responder, tracker, ev = run_with_tracker(start_node, rclpy_context, executor, spin, (
        "-p", "duration_s:=1.25", "-p", "companion_estimate.rate_hz:=40.0",
        "-p", "companion_estimate.latency_s:=0.02", "-p", "companion_estimate.velocity_error_std_mps:=0.2",
        "-p", "camera.stamp_on_arrival:=true", "-p", "camera.latency_s:=0.04"))
    assert ev["lockstep_timeouts"] == 0, ev
    assert len(responder.odom) == 500  # /quad/odom: every step, as ever
    stamps = [stamp_to_ns(m.header.stamp) for m in tracker.odom]
    assert stamps == [k * 25_000_000 for k in range(len(stamps))] and len(stamps) == 50
    # images stamped (delivered) 40, 60, ... 1240 ms: all but the last, whose odometry is late
    assert len(tracker.answered) == 60
    odom = {stamp_to_ns(m.header.stamp): m for m in responder.odom}
    v = [(m.twist.twist.linear.x - odom[stamp_to_ns(m.header.stamp)].twist.twist.linear.x)
         for m in tracker.odom]
    assert min(abs(x) for x in v) > 0.0  # the companion's own velocity error


def test_an_imu_later_than_the_companion_stream_defers_the_image_barrier(start_node, rclpy_context, executor,
                                                                         spin):
    """/quad/imu at 100 Hz, 50 ms late, the companion stream 20 ms: a tracker that waits for the
    IMU (as in lockstep) can answer an image only once the sample near it is out; the simulator
    waits for each answer from then on, never the dead-node limit."""
    _, tracker, ev = run_with_tracker(start_node, rclpy_context, executor, spin, (
        "-p", "duration_s:=1.25", "-p", "companion_estimate.rate_hz:=40.0",
        "-p", "companion_estimate.latency_s:=0.02", "-p", "imu.rate_hz:=100.0", "-p", "imu.latency_s:=0.05",
        "-p", "camera.stamp_on_arrival:=true", "-p", "camera.latency_s:=0.04"), imu_period_s=0.01)
    assert ev["lockstep_timeouts"] == 0, ev
    imu = tracker.imu
    assert imu == [k * 10_000_000 for k in range(len(imu))] and len(imu) == 120  # 100 Hz, 50 ms late
    assert len(tracker.answered) >= 58  # images of 40-1240 ms: all but the last one or two


def land(start_node, rclpy_context, executor, spin):
    args = ("-p", "duration_s:=2.0", "-p", "seed:=11", "-p", "rover.speed_mps:=0.0",
            "-p", "rover.speed_variation_mps:=0.0", "-p", "initial_x_m:=0.2", "-p", "initial_y_m:=-0.1",
            "-p", "initial_z_m:=0.8")
    _, rec, proc = run_sim(start_node, rclpy_context, executor, spin, descend, args)
    # Gone before the next landing: a lingering simulator's transient-local outcome would
    # otherwise be the next run's too (its recorder matched it), and compare a run with itself.
    assert proc.stop() == 0
    return rec.events[-1]


def test_lockstep_landing_is_repeatable_across_processes(start_node, rclpy_context, executor, spin):
    a = land(start_node, rclpy_context, executor, spin)
    b = land(start_node, rclpy_context, executor, spin)
    for ev in (a, b):
        assert ev["lockstep_timeouts"] == 0 and ev["crash"] is None
        assert ev["touchdown"]["surface"] == "platform"
    ta, tb = a["touchdown"], b["touchdown"]
    assert abs(ta["x_platform_m"] - tb["x_platform_m"]) < 1e-3
    assert abs(ta["y_platform_m"] - tb["y_platform_m"]) < 1e-3
    assert ta["t_s"] == tb["t_s"]
    # started 7.5 cm ahead / 10 cm right of the centre; the estimate's drift moves it a little
    assert ta["x_platform_m"] == pytest.approx(0.075, abs=0.1)
    assert ta["y_platform_m"] == pytest.approx(-0.1, abs=0.1)


def test_bad_wrench_is_rejected_counted_and_survived(start_node, rclpy_context, executor, spin):
    def nan_sometimes(msg):
        return [math.nan, 0, 0, 0] if stamp_to_ns(msg.header.stamp) % 100_000_000 == 0 else [0, 0, 0, 0]

    # The dead-node limit (wall clock) 1 s: at 0.3 s the test failed once beside another test
    # worker (a good answer that a loaded machine delays past the limit is a timeout too).
    # No resends: each rejected NaN command would be sent again with its odometry.
    _, rec, proc = run_sim(start_node, rclpy_context, executor, spin, nan_sometimes, (
        "-p", "duration_s:=0.5", "-p", "lockstep_timeout_s:=1.0", "-p", "lockstep_resend_s:=0.0"))
    ev = rec.events[-1]
    assert ev["rejected_inputs"]["wrench_nonfinite"] == 5  # t = 0, 0.1, 0.2, 0.3, 0.4 s
    assert ev["lockstep_timeouts"] == 5  # a rejected command does not satisfy the barrier
    rejected = rec.final_diagnostic(executor, spin, "rejections")
    assert status_level(rejected) == 1 and "wrench_nonfinite 5" in rejected.message
    assert status_values(rejected) == {"wrench_nonfinite": "5"}
    assert ev["finished"] and proc.stop() == 0


def test_future_stamped_wrenches_neither_block_later_commands_nor_fake_the_barrier(
        start_node, rclpy_context, executor, spin):
    """Issue 16: one wrench stamped +3600 s made every later command 'stale' and satisfied every
    later lockstep wait, so the vehicle flew uncommanded. Each future copy is rejected and
    counted, and every later command is still taken."""
    sent = []

    def hover(msg):
        sent.append(msg)
        return [VEH.mass_kg * GRAVITY_MPS2, 0.0, 0.0, 0.0]

    future_sent = []

    class FutureCopies(Responder):
        def _on_odom(self, msg):
            n = len(self.odom)
            super()._on_odom(msg)
            # At t = 0.1, 0.2, ... 0.5 s: the same command, stamped an hour ahead. Several, 0.1 s
            # apart: each follows the real answer on one keep-last-1 topic, and on a busy machine
            # the next answer can overwrite a copy before the simulator takes it. Not again for a
            # resent odometry (a repeat: only its answer again).
            if len(self.odom) != n and len(self.odom) in (40, 80, 120, 160, 200):
                future = conv_wrench(msg.header.stamp, [VEH.mass_kg * GRAVITY_MPS2, 0, 0, 0])
                future.header.stamp.sec += 3600
                self.pub.publish(future)
                future_sent.append(len(self.odom))

    node = __import__("rclpy").create_node("rover_sim_test_peer", context=rclpy_context)
    executor.add_node(node)
    FutureCopies(node, hover)
    rec = Recorder(node)
    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", "duration_s:=1.0",
                      "-p", "initial_z_m:=2.0", "-p", "lockstep_timeout_s:=2.0")
    assert spin(executor, lambda: rec.finished() or proc.poll() is not None, 60.0), proc.output()[-2000:]
    ev = rec.events[-1]
    assert len(future_sent) == 5
    assert 1 <= ev["rejected_inputs"].get("wrench_future", 0) <= len(future_sent), ev["rejected_inputs"]
    assert "wrench_stale" not in ev["rejected_inputs"]  # later commands were taken
    # A copy can also overwrite the real answer before the simulator takes it: that step then
    # waits for the resend (its odometry again, answered again), or at worst the limit.
    assert ev["lockstep_timeouts"] <= len(future_sent)
    assert ev["crash"] is None and ev["touchdown"] is None  # hovered
    assert proc.stop() == 0


def test_runs_without_peers_and_in_real_time(start_node, rclpy_context, executor, spin):
    # nobody to wait for: it starts at once and is done before discovery; the outcome
    # still reaches a late subscriber (transient local) while it lingers
    _, rec, proc = run_sim(start_node, rclpy_context, executor, spin, None, (
        "-p", "duration_s:=0.5", "-p", "lockstep_startup_timeout_s:=0.0"))
    # (how fast: bench/sim_speed.py; a real-time factor is a wall-clock figure, not a test)
    assert rec.events[-1]["lockstep_timeouts"] == 0 and rec.events[-1]["t_s"] == pytest.approx(0.5)
    assert proc.stop() == 0
    _, rec, _ = run_sim(start_node, rclpy_context, executor, spin, None, (
        "-p", "duration_s:=0.5", "-p", "mode:=realtime"))
    ev = rec.events[-1]
    assert ev["t_s"] == pytest.approx(0.5)
    assert not rec.msgs[itf.CLOCK]  # no /clock in real time


def test_invalid_parameter_exits_non_zero_naming_it(start_node, spin):
    import time
    bad = {"camera.rate_hz": "30.0", "rover.speed_mps": "fast"}
    procs = {name: start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", f"{name}:={value}")
             for name, value in bad.items()}
    deadline = time.monotonic() + 20.0
    while any(p.poll() is None for p in procs.values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    for name, proc in procs.items():
        assert proc.poll() == 2, proc.output()
        assert f"parameter '{name}'" in proc.output()


class SlowPeers:
    """Stand-in planner and tracker that answer late (wall clock), and optionally fall silent.

    Planner: a PoseStamped stamped t_k for every /clock t_k on the 100 Hz grid.
    Tracker: one answer per image (stamped with it). Both answer ``delay_s`` after the trigger, so
    a simulator that did not wait would publish the odometry first.
    """

    def __init__(self, node, delay_s=0.005, planner_until_s=math.inf, tracker_skip=()):
        from geometry_msgs.msg import PoseStamped

        self.pending = []
        self.delay_s, self.planner_until_s, self.tracker_skip = delay_s, planner_until_s, set(tracker_skip)
        self.sent_setpoints, self.images = set(), 0
        self.odom_before_setpoint = 0
        self.sp_pub = node.create_publisher(PoseStamped, itf.SETPOINT_ATT_ALT, itf.COMMAND_QOS)
        self.vis_pub = node.create_publisher(TargetVisibility, itf.LANDING_TARGET_VISIBLE, itf.COMMAND_QOS)
        self._pose = PoseStamped
        node.create_subscription(Clock, itf.CLOCK, self._on_clock, itf.SENSOR_QOS)
        node.create_subscription(Image, itf.CAMERA_IMAGE, self._on_image, itf.SENSOR_QOS)
        node.create_subscription(Odometry, itf.QUAD_ODOM, self._on_odom, itf.SENSOR_QOS)
        from rclpy.clock import Clock as RosClock
        from rclpy.clock import ClockType
        node.create_timer(0.001, self._flush, clock=RosClock(clock_type=ClockType.STEADY_TIME))
        import time
        self._now = time.monotonic

    def _on_clock(self, msg):
        t = stamp_to_ns(msg.clock)
        if t % 10_000_000 == 0 and t * 1e-9 < self.planner_until_s:
            sp = self._pose()
            sp.header.stamp = msg.clock
            sp.header.frame_id = "map"
            sp.pose.orientation.w = 1.0
            self.pending.append((self._now() + self.delay_s, self.sp_pub, sp, t))

    def _on_image(self, msg):
        self.images += 1
        if self.images not in self.tracker_skip:
            vis = answer(stamp_to_ns(msg.header.stamp))
            self.pending.append((self._now() + self.delay_s, self.vis_pub, vis, None))

    def _on_odom(self, msg):
        t = stamp_to_ns(msg.header.stamp)
        # t = 0 excluded: a planner's timer first fires one period in, so step 0 has no barrier
        if 0 < t and t % 10_000_000 == 0 and t * 1e-9 < self.planner_until_s and t not in self.sent_setpoints:
            self.odom_before_setpoint += 1

    def _flush(self):
        now = self._now()
        while self.pending and self.pending[0][0] <= now:
            _, pub, msg, t = self.pending.pop(0)
            pub.publish(msg)
            if t is not None:
                self.sent_setpoints.add(t)


def test_lockstep_waits_for_late_setpoints_and_tracker_answers(start_node, rclpy_context, executor, spin):
    node = __import__("rclpy").create_node("rover_sim_slow_peers", context=rclpy_context)
    executor.add_node(node)
    peers = SlowPeers(node)
    _, rec, _ = run_sim(start_node, rclpy_context, executor, spin, idle, (
        "-p", "duration_s:=0.4", "-p", "lockstep_wait_for:=['wrench', 'setpoint', 'visible']"))
    ev = rec.events[-1]
    assert ev["lockstep_timeouts"] == 0
    # Setpoints t = 0 .. 0.39 s were all needed; the one for the last /clock (0.40 s) may or may
    # not go out before the run ends (the peer's own timing: a loaded CI machine sent it).
    grid_ns = [k * 10_000_000 for k in range(41)]
    assert set(grid_ns[:40]) <= peers.sent_setpoints <= set(grid_ns) and peers.images == 19
    assert peers.odom_before_setpoint == 0  # every odom t_k on the 100 Hz grid came after setpoint t_k


def test_silent_planner_and_skipped_frame_stall_barriers_once(start_node, rclpy_context, executor, spin):
    node = __import__("rclpy").create_node("rover_sim_quiet_peers", context=rclpy_context)
    executor.add_node(node)
    SlowPeers(node, delay_s=0.0, planner_until_s=0.2, tracker_skip=(5,))
    _, rec, _ = run_sim(start_node, rclpy_context, executor, spin, idle, (
        # The dead-node limit is wall clock: 1 s, not less, or a loaded machine's pause of the
        # test's own wrench answers counts as a third stall (0.3 s did, beside two busy processes).
        "-p", "duration_s:=0.6", "-p", "lockstep_timeout_s:=1.0",
        "-p", "lockstep_wait_for:=['wrench', 'setpoint', 'visible']"))
    by = rec.events[-1]["lockstep_timeouts_by_barrier"]
    assert by == {"setpoint": 1, "visible": 1, "wrench": 0}
    # The silent planner is still declared dead at the end; the tracker published again.
    lockstep = rec.final_diagnostic(executor, spin, "lockstep")
    assert status_level(lockstep) == 1 and lockstep.message.startswith(
        "setpoint: landing_planner declared dead (1 timeouts), not waited for until it publishes again")
    assert status_values(lockstep)["visible.stalled"] == "False"


def test_frame_prefix_names_every_frame_and_tf_places_the_vehicle_and_the_rover(start_node, rclpy_context,
                                                                                executor, spin):
    """frame_prefix 'uav1': every vehicle frame id carries it (map does not); /tf holds
    map -> uav1/base_link where /quad/odom says (and uav1/quad_enu, the target estimate's frame:
    there, unrotated) and map -> uav1/rover_truth, at the truth rate."""
    from precland_common.ros.tf import TF_QOS
    from tf2_msgs.msg import TFMessage

    node = __import__("rclpy").create_node("rover_sim_test_peer", context=rclpy_context)
    executor.add_node(node)
    responder = Responder(node, idle, frame_id="uav1/base_link")
    rec = Recorder(node)
    tf = []
    node.create_subscription(TFMessage, itf.TF, tf.append, TF_QOS)
    proc = start_node("rover_sim", "rover_sim_node", "--ros-args", "-p", "duration_s:=0.5", "-p", "seed:=3",
                      "-p", "frame_prefix:=uav1")
    assert spin(executor, lambda: rec.finished() or proc.poll() is not None, 30.0), proc.output()[-3000:]
    ev = rec.events[-1]
    assert ev["lockstep_timeouts"] == 0 and ev["rejected_inputs"] == {}, ev  # its wrenches were taken
    odom = responder.odom[0]
    assert (odom.header.frame_id, odom.child_frame_id) == ("map", "uav1/base_link")
    assert rec.msgs[itf.QUAD_IMU][0].header.frame_id == "uav1/base_link"
    assert rec.msgs[itf.QUAD_RANGE][0].header.frame_id == "uav1/lidar_link"
    assert rec.msgs[itf.QUAD_RANGE][0].variance == pytest.approx(SimParams().lidar.noise_std_m ** 2)
    assert {m.header.frame_id for m in rec.msgs[itf.CAMERA_IMAGE] + rec.msgs[itf.CAMERA_INFO]} == {
        "uav1/camera_optical"}
    assert rec.msgs[itf.SIM_QUAD_TRUTH][0].child_frame_id == "uav1/base_link"
    assert rec.msgs[itf.SIM_ROVER_TRUTH][0].child_frame_id == "uav1/rover_truth"
    assert spin(executor, lambda: len(tf) >= 40, 10.0), len(tf)  # 100 Hz over 0.5 s of sim time
    pairs = {(t.header.frame_id, t.child_frame_id) for m in tf for t in m.transforms}
    assert pairs == {("map", "uav1/base_link"), ("map", "uav1/quad_enu"), ("map", "uav1/rover_truth")}
    # The vehicle's transform is the /quad/odom pose of the same stamp.
    odom_by_stamp = {stamp_to_ns(m.header.stamp): m.pose.pose for m in responder.odom}
    body = [t for m in tf for t in m.transforms if t.child_frame_id == "uav1/base_link"]
    for t in body:
        pose = odom_by_stamp[stamp_to_ns(t.header.stamp)]
        assert (t.transform.translation.x, t.transform.translation.z, t.transform.rotation.w) == (
            pose.position.x, pose.position.z, pose.orientation.w)
    rover = [t for m in tf for t in m.transforms if t.child_frame_id == "uav1/rover_truth"]
    truth = {stamp_to_ns(m.header.stamp): m.pose.pose.position.x for m in rec.msgs[itf.SIM_ROVER_TRUTH]}
    assert all(t.transform.translation.x == truth[stamp_to_ns(t.header.stamp)] for t in rover
               if stamp_to_ns(t.header.stamp) in truth) and rover


def test_a_wrench_in_another_vehicles_frame_is_refused():
    from precland_common.core.frames import FrameNames

    frames = FrameNames.from_parameter("uav1/")
    assert conv.wrench_from_msg(conv_wrench(conv.stamp_from_ns(0), [20.0, 0, 0, 0], "uav1/base_link"),
                                frames=frames)[0] == 20.0
    for wrong in ("base_link", "uav2/base_link"):
        with pytest.raises(conv.InvalidMessage) as err:
            conv.wrench_from_msg(conv_wrench(conv.stamp_from_ns(0), [20.0, 0, 0, 0], wrong), frames=frames)
        assert err.value.reason == "wrench_frame"
