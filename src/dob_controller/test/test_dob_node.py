"""dob_controller_node in its own process, as `ros2 run` starts it."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from precland_common.core.rotations import quat_from_euler
from precland_common.core.vehicle import GRAVITY_MPS2, VehicleParams
from precland_common.ros import interfaces
from precland_common.ros.conversions import stamp_from_ns, stamp_to_ns
from precland_common.ros.diagnostics import status_level, status_values, subscribe
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

PARAMS = str(Path(get_package_share_directory("dob_controller")) / "config" / "dob_controller.yaml")
VEHICLE = VehicleParams()


def test_executable_resolves_like_ros2_run():
    from precland_common.ros.processes import find_executable

    prefix = Path(get_package_prefix("dob_controller"))
    exe = find_executable("dob_controller", "dob_controller_node")
    assert exe == prefix / "lib" / "dob_controller" / "dob_controller_node"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "dob_controller").is_file()
    installed = Path(PARAMS).read_text()
    assert "dob_controller:" in installed and "ros__parameters:" in installed


def test_wrench_bytes_are_the_wrench_message():
    from dob_controller.conversions import WrenchWriter, wrench_message
    from precland_common.core.frames import FrameNames
    from rclpy.serialization import deserialize_message

    frames = FrameNames.from_parameter("uav1/")
    write = WrenchWriter(frames)
    for t_ns, u in ((0, [0.0, 0.0, 0.0, 0.0]), (2_502_500_000, [26.1, -0.12, 0.03, 1e-3])):
        expected = wrench_message(stamp_from_ns(t_ns), np.array(u), frames)
        assert deserialize_message(write(t_ns, np.array(u)), WrenchStamped) == expected


def test_disturbance_message_is_labelled_with_the_channels_not_a_tf_frame():
    from dob_controller.conversions import disturbance_message, wrench_message
    from precland_common.core.frames import FrameNames

    frames = FrameNames.from_parameter("uav1")
    msg = disturbance_message(Odometry().header.stamp, np.array([0.5, 1, -2, 3]), frames)
    assert msg.header.frame_id == "uav1/dob_channels"
    a = msg.accel
    assert (a.linear.x, a.linear.y, a.linear.z) == (0.0, 0.0, 0.5)  # d1: altitude channel, m/s^2
    assert (a.angular.x, a.angular.y, a.angular.z) == (1.0, -2.0, 3.0)  # d2..d4: roll, pitch, yaw
    assert disturbance_message(msg.header.stamp, np.zeros(4)).header.frame_id == "dob_channels"
    assert wrench_message(msg.header.stamp, np.zeros(4), frames).header.frame_id == "uav1/base_link"


def _odom(stamp, z=2.0, roll=0.0, frame="map", child="base_link"):
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.child_frame_id = child
    msg.pose.pose.position.z = z
    q = quat_from_euler(roll, 0.0, 0.0)
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return msg


def _setpoint(stamp, z=2.0, roll=0.0):
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = "map"
    msg.pose.position.z = z
    q = quat_from_euler(roll, 0.0, 0.0)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return msg


class Harness:
    """Test-side node: publishes state + setpoints, records wrenches and status."""

    def __init__(self, rclpy_context, executor, spin, body="base_link"):
        import rclpy

        self.body = body  # the states' child_frame_id: the node's <frame_prefix>base_link
        self.node = rclpy.create_node("dob_test_harness", context=rclpy_context)
        executor.add_node(self.node)
        self.executor, self.spin = executor, spin
        self.pub_odom = self.node.create_publisher(Odometry, interfaces.QUAD_ODOM, interfaces.SENSOR_QOS)
        self.pub_sp = self.node.create_publisher(PoseStamped, interfaces.SETPOINT_ATT_ALT,
                                                 interfaces.COMMAND_QOS)
        self.wrenches = {}
        self.wrench_count = 0  # every wrench received (wrenches keeps one per stamp)
        self.wrench_frames = set()
        self.status = []
        self._last_stamp_ns = 0
        # Deep queue on the test side: the node publishes keep-last-1 (reliable),
        # and the test must see every sample to count them.
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(WrenchStamped, interfaces.WRENCH_CMD, self._on_wrench, deep)
        # The status is published on every change: a keep-last-1 reader can lose a short-lived
        # one (state back, then stale again) before the test takes it, so read it deep.
        deep_state = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, interfaces.CONTROLLER_STATUS,
                                      lambda m: self.status.append(json.loads(m.data)), deep_state)
        self.diagnostics = []
        subscribe(self.node, self.diagnostics)

    def _on_wrench(self, msg):
        self.wrench_count += 1
        key = stamp_to_ns(msg.header.stamp)
        self.wrench_frames.add(msg.header.frame_id)
        w = msg.wrench
        self.wrenches[key] = np.array([w.force.z, w.torque.x, w.torque.y, w.torque.z])

    def wait_connected(self):
        assert self.spin(self.executor, lambda: self.pub_odom.get_subscription_count() > 0
                         and self.pub_sp.get_subscription_count() > 0
                         and self.node.count_publishers(interfaces.WRENCH_CMD) > 0, 20.0)
        # Matched on this side does not mean matched on the node's side yet:
        # stream until the first command comes back.
        for _ in range(200):
            if self.wrenches:
                break
            self.stream(4)
        assert self.wrenches, "no wrench from dob_controller_node"
        self.wrenches.clear()

    def stream(self, n, setpoint=None, odom_kw=None, period_s=0.005, answered=False):
        """Publish n states ``period_s`` apart (stamps from now on); returns the stamps in ns.

        ``answered``: publish the next state only once the wrench for this one arrived (at most
        2 s), as the lockstep simulator does, so a busy machine cannot make the node drop
        states from its queue.
        """
        from rclpy.time import Time

        stamps = []
        step_ns = int(period_s * 1e9)
        t_ns = max(self.node.get_clock().now().nanoseconds, self._last_stamp_ns + step_ns)
        for _ in range(n):
            stamp = Time(nanoseconds=t_ns).to_msg()
            stamps.append(t_ns)
            if setpoint is not None:
                self.pub_sp.publish(_setpoint(stamp, **setpoint))
            self.pub_odom.publish(_odom(stamp, **{"child": self.body, **(odom_kw or {})}))
            if answered:
                self.spin(self.executor, lambda t=t_ns: t in self.wrenches, 2.0, step_s=period_s / 4)
            self.spin(self.executor, lambda t=t_ns: self.node.get_clock().now().nanoseconds >= t, 1.0,
                      step_s=period_s / 4)
            t_ns += step_ns
        self._last_stamp_ns = t_ns - step_ns
        return stamps

    def send_until_counted(self, make_state, reason, setpoint, tries=5):
        """Publish ``make_state(now_ns)`` between fresh states until the status counts ``reason``;
        returns how many were sent. /quad/odom is best effort: a node starved on a loaded machine
        may drop a single sample (CI runs did), so a test of one bad state sends it again."""
        sent = 0
        while sent < tries and not self.last_status(lambda s: True)["rejections"].get(reason, 0):
            self.pub_odom.publish(make_state(self.node.get_clock().now().nanoseconds))
            sent += 1
            self.stream(10, setpoint=setpoint)
        return sent

    def diagnostic(self, item, predicate, timeout_s=5.0):
        """Spin until a /diagnostics status 'dob_controller: <item>' (1 Hz) matches; returns it."""
        def match():
            return next((s for a in reversed(self.diagnostics) for s in a.status
                         if s.name == f"dob_controller: {item}" and predicate(s)), None)
        ok = self.spin(self.executor, lambda: match() is not None, timeout_s)
        assert ok, f"no matching {item}: {[s for a in self.diagnostics[-2:] for s in a.status]}"
        return match()

    def last_status(self, predicate, timeout_s=5.0):
        """Spin until a status (published on change and at 1 Hz) matches; returns it."""
        def match():
            return next((s for s in reversed(self.status) if predicate(s)), None)
        ok = self.spin(self.executor, lambda: match() is not None, timeout_s)
        assert ok, f"status never matched; last: {self.status[-1:]}"
        return match()


def _harness(rclpy_context, executor, spin, start_node, *args, body="base_link"):
    node = start_node("dob_controller", "dob_controller_node", "--ros-args", "--params-file", PARAMS, *args)
    h = Harness(rclpy_context, executor, spin, body)
    h.wait_connected()
    h.proc = node
    return h


@pytest.fixture
def harness(rclpy_context, executor, spin, start_node):
    """The node with a 2 s state timeout. The states are stamped on the wall clock here (no sim
    time), and on a loaded machine one may reach the node over the configured 0.1 s late and be
    refused as stale, which is not what these tests are about (with the suite on two workers a
    hostile state was counted stale instead of implausible, and 200 states got under 90 %
    answers; issue 12 saw 95 answers for 200). The state-timeout test uses strict_harness."""
    return _harness(rclpy_context, executor, spin, start_node, "-p", "state_timeout_s:=2.0")


@pytest.fixture
def prefixed_harness(rclpy_context, executor, spin, start_node):
    """As ``harness``, with frame_prefix uav1/ (issue 18): the states are map -> uav1/base_link."""
    return _harness(rclpy_context, executor, spin, start_node, "-p", "state_timeout_s:=2.0",
                    "-p", "frame_prefix:=uav1/", body="uav1/base_link")


@pytest.fixture
def strict_harness(rclpy_context, executor, spin, start_node):
    """The node as configured (config/dob_controller.yaml: state_timeout_s 0.1)."""
    return _harness(rclpy_context, executor, spin, start_node)


def test_idle_until_setpoint_then_bounded_wrench_one_per_state(harness):
    stamps = harness.stream(40, answered=True)
    idle = [harness.wrenches[s] for s in stamps if s in harness.wrenches]
    assert len(idle) >= 20  # best-effort state: a state older than state_timeout_s is refused
    assert all(np.all(w == 0.0) for w in idle)  # motors idle before any setpoint

    n_before = len(harness.wrenches)
    stamps = harness.stream(200, setpoint={"z": 2.0}, answered=True)
    got = [harness.wrenches[s] for s in stamps if s in harness.wrenches]
    # Exactly one command per state, stamped with it: nothing else comes out.
    assert len(harness.wrenches) - n_before == len(got)
    # Each state waited for its answer; only one the node saw too late (state_timeout_s) is lost.
    assert len(got) >= 0.9 * len(stamps)
    hover = VEHICLE.mass_kg * GRAVITY_MPS2
    for w in got[20:]:
        assert 0.0 <= w[0] <= 4 * VEHICLE.motor_force_max_n
        assert abs(w[0] - hover) < 0.25 * hover  # holding a hover it is already in
        assert np.all(np.abs(w[1:]) < 0.5)
    status = harness.last_status(lambda s: s["steps"] > 100)
    assert status["mode"] == "track" and status["controller"] == "dob"
    # /diagnostics at 1 Hz on the node clock: the watchdog said so while the states came (no rate
    # is asserted here: the states are paced by the wall clock).
    watchdog = harness.diagnostic("watchdog", lambda s: status_level(s) == 0)
    assert watchdog.message == "commanding: tracking the setpoints"
    assert status_values(watchdog)["mode"] == "track"
    inputs = harness.diagnostic("inputs", lambda s: int(status_values(s)["odom.count"]) > 200)
    assert status_values(inputs)["odom.topic"].endswith(interfaces.QUAD_ODOM)  # resolved: in the root
    assert status_values(inputs)["odom.expected_hz"] == "400"
    harness.diagnostic("rejections", lambda s: True)


def test_nan_and_wrong_frame_states_are_rejected_and_counted(prefixed_harness):
    """On a node with frame_prefix uav1/ (issue 18): states of map -> uav1/base_link are flown and
    the commands are in uav1/ frames; the plain base_link is a wrong frame like any other."""
    harness = prefixed_harness
    estimates = []
    harness.node.create_subscription(AccelStamped, interfaces.DISTURBANCE_ESTIMATE, estimates.append,
                                     QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    good = harness.stream(20, setpoint={"z": 2.0}, answered=True)
    assert sum(s in harness.wrenches for s in good) >= 10
    assert harness.wrench_frames == {"uav1/base_link"}
    assert harness.spin(harness.executor, lambda: estimates, 5.0)
    assert {m.header.frame_id for m in estimates} == {"uav1/dob_channels"}  # a label, not a tf frame
    plain = harness.stream(10, setpoint={"z": 2.0}, odom_kw={"child": "base_link"})
    # The first odom_frame: nothing else here is in a wrong frame yet.
    harness.last_status(lambda s: s["rejections"].get("odom_frame", 0) >= 1)
    why = "child_frame_id 'base_link', expected 'uav1/base_link'"  # logged at the first one
    assert harness.spin(harness.executor, lambda: why in harness.proc.output(), 5.0), harness.proc.output()
    bad = harness.stream(10, setpoint={"z": 2.0}, odom_kw={"z": math.nan})
    wrong = harness.stream(10, setpoint={"z": 2.0}, odom_kw={"frame": "odom"})
    harness.stream(5, setpoint={"z": 2.0})
    status = harness.last_status(lambda s: s["rejected_state"] >= 15)
    assert not any(s in harness.wrenches for s in plain + bad + wrong)  # never flown
    assert status["rejected_state"] <= 30 and status["mode"] == "track"


def test_malformed_state_bytes_are_rejected_and_counted(harness):
    """The node reads /quad/odom as bytes (a raw subscription): bytes that are no Odometry are
    counted as odom_malformed, never flown, and the node keeps commanding. (Empty bytes are in
    the unit tests only: Fast DDS does not deliver an empty payload to another process.)"""
    from precland_common.testing.fuzz import mutate_wire
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(5)
    harness.stream(10, setpoint={"z": 2.0}, answered=True)
    sent = []
    for kind in ("truncated", "big_endian", "string_length", "trailing", "short") * 3:
        t_ns = harness.node.get_clock().now().nanoseconds
        raw = serialize_message(_odom(stamp_from_ns(t_ns), child=harness.body))
        # 'short': not even a whole header stamp (counted under the same reason)
        harness.pub_odom.publish(raw[:10] if kind == "short" else mutate_wire(raw, rng, kind)[0])
        sent.append(t_ns)
        harness.stream(5, setpoint={"z": 2.0})
    # Best effort: a sample may be lost on a loaded machine; most must arrive and be counted.
    status = harness.last_status(lambda s: s["rejections"].get("odom_malformed", 0) >= 10)
    assert status["rejections"]["odom_malformed"] <= len(sent)
    assert set(status["rejections"]) == {"odom_malformed"}
    assert not any(t in harness.wrenches for t in sent)  # never flown
    after = harness.stream(20, setpoint={"z": 2.0}, answered=True)
    assert sum(s in harness.wrenches for s in after) >= 10
    assert harness.proc.poll() is None and harness.last_status(lambda s: True)["mode"] == "track"


def test_bad_setpoints_rejected_and_stale_setpoint_holds_level(harness):
    harness.stream(20, setpoint={"z": 2.0, "roll": math.radians(60.0)})  # beyond 45 deg
    # Reliable keep-last-1: a busy node may see only the newest of a burst.
    status = harness.last_status(lambda s: s["rejected_setpoint"] >= 1)
    assert status["mode"] == "idle" and status["steps"] == 0, harness.status  # never flown
    harness.stream(20, setpoint={"z": 2.0, "roll": 0.1})
    harness.last_status(lambda s: s["mode"] == "track")
    n_status = len(harness.status)
    harness.stream(200)  # 1 s of state, no new setpoint (timeout 0.5 s)
    harness.last_status(lambda s: s["mode"] == "hold")
    assert any(s["mode"] == "hold" for s in harness.status[n_status:])
    status = harness.last_status(lambda s: s["stale_setpoint_steps"] > 20)
    assert status["rejected_state"] == 0


def test_stops_commanding_when_state_goes_stale(strict_harness):
    harness = strict_harness
    stamps = harness.stream(40, setpoint={"z": 2.0})
    harness.spin(harness.executor, lambda: stamps[-1] in harness.wrenches, 2.0)
    n_before = len(harness.wrenches)
    harness.last_status(lambda s: s["state_stale"], timeout_s=5.0)
    assert len(harness.wrenches) == n_before  # nothing published without state
    stale = harness.diagnostic("watchdog", lambda s: status_level(s) == 2)
    assert stale.message.startswith("no valid state for more than 0.1 s: stopped commanding")
    n_status = len(harness.status)
    stamps = harness.stream(20, setpoint={"z": 2.0})
    harness.spin(harness.executor, lambda: any(not s["state_stale"] for s in harness.status[n_status:]), 5.0)
    assert any(not s["state_stale"] for s in harness.status[n_status:])  # commanding again
    assert any(s in harness.wrenches for s in stamps)


@pytest.mark.parametrize("override, name", [
    ("dob.gamma_per_s:=[60.0,500.0,120.0,120.0]", "dob.gamma_per_s[1]"),
    ("dob.k_per_s:=[10.0,20.0,0.0,20.0]", "dob.k_per_s[2]"),
    ("vehicle.mass_kg:=-1.0", "vehicle.mass_kg"),
    ("controller:=lqr", "controller"),
    ("frame_prefix:=/uav1", "frame_prefix"),  # tf takes no leading '/'
])
def test_bad_parameters_refuse_to_start(start_node, override, name):
    node = start_node("dob_controller", "dob_controller_node", "--ros-args",
                      "--params-file", PARAMS, "-p", override)
    node.proc.wait(timeout=30)
    assert node.poll() == 2
    out = node.output()
    assert "refusing to start" in out and f"'{name}'" in out, out


def test_live_gain_change_keeps_the_disturbance_estimate(harness, param_client):
    """`ros2 param set` of the gains in flight: the estimate carries on, it is not reset.

    The state is held 10 m below the setpoint (no plant: nothing moves), so the thrust
    saturates and the observer settles on d1 = g - u1_max / m, an equilibrium that does not
    depend on the gains. Rebuilding the controller (the old behaviour) restarts it at
    Gamma sigma, about -60 m/s^2 here.
    """
    estimates = []
    harness.node.create_subscription(AccelStamped, interfaces.DISTURBANCE_ESTIMATE,
                                     lambda m: estimates.append(m.accel.linear.z),
                                     QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    settled = GRAVITY_MPS2 - 4 * VEHICLE.motor_force_max_n / VEHICLE.mass_kg
    harness.stream(600, setpoint={"z": 12.0})
    assert harness.spin(harness.executor, lambda: estimates and abs(estimates[-1] - settled) < 0.05, 5.0), \
        estimates[-5:]
    client = param_client("dob_controller")
    for name, value in (("dob.gamma_per_s", "[90.0, 180.0, 180.0, 180.0]"),
                        ("dob.k_per_s", "[14, 30, 30, 30]"), ("dob.lambda_per_s", "[1.5, 6.0, 6.0, 6.0]")):
        assert client.set(name, value)[0], name
    n_before = len(estimates)
    harness.stream(100, setpoint={"z": 12.0})
    assert harness.spin(harness.executor, lambda: len(estimates) > n_before + 20, 5.0)
    after = estimates[n_before:]
    assert max(abs(d - settled) for d in after) < 0.05, after[:5]
    assert list(client.get("dob.gamma_per_s").double_array_value) == [90.0, 180.0, 180.0, 180.0]


def test_invalid_parameter_change_is_refused_at_runtime(rclpy_context):
    from dob_controller.node import DobControllerNode

    node = DobControllerNode(context=rclpy_context)
    try:
        result = node.set_parameters([Parameter("dob.gamma_per_s", value=[60.0, 120.0, 120.0, 450.0])])[0]
        assert not result.successful and "dob.gamma_per_s[3]" in result.reason
        assert node.get_parameter("dob.gamma_per_s").value[3] == 120.0
        result = node.set_parameters([Parameter("dob.k_per_s", value=[10.0, 25.0, 25.0, 20.0])])[0]
        assert result.successful
        assert node.supervisor.controller.gains.k_per_s == (10.0, 25.0, 25.0, 20.0)
    finally:
        node.destroy_node()


# -- single hostile messages (issue 16): each once broke the controller ----------------------------

def _hostile_state(stamp, field):
    msg = _odom(stamp)
    if field == "twist.linear.z":
        msg.twist.twist.linear.z = 1e308
    elif field == "twist.angular.x":
        msg.twist.twist.angular.x = 1e308
    elif field == "position.x":
        msg.pose.pose.position.x = 1e30
    return msg


@pytest.mark.parametrize("field", ["twist.linear.z", "twist.angular.x", "position.x"])
def test_one_implausible_state_is_rejected_and_the_commands_stay_finite(harness, field):
    from rclpy.time import Time

    harness.stream(40, setpoint={"z": 2.0})
    harness.send_until_counted(lambda ns: _hostile_state(Time(nanoseconds=ns + 1_000_000).to_msg(), field),
                               "odom_implausible", setpoint={"z": 2.0})
    stamps = harness.stream(100, setpoint={"z": 2.0})
    harness.spin(harness.executor, lambda: stamps[-1] in harness.wrenches, 5.0)
    got = [w for w in harness.wrenches.values()]
    assert all(np.all(np.isfinite(w)) for w in got)  # before: every later wrench was NaN
    assert sum(s in harness.wrenches for s in stamps) >= 50  # still commanding
    status = harness.last_status(lambda s: s["rejections"].get("odom_implausible", 0) >= 1)
    assert status["nonfinite_resets"] == 0 and status["mode"] == "track"


@pytest.mark.parametrize("z", [1e308, 1e6, -1e6])
def test_an_implausible_altitude_setpoint_is_rejected(harness, z):
    harness.stream(40, setpoint={"z": 2.0})
    stamps = harness.stream(60, setpoint={"z": z})
    harness.spin(harness.executor, lambda: stamps[-1] in harness.wrenches, 5.0)
    hover = VEHICLE.mass_kg * GRAVITY_MPS2
    late = [harness.wrenches[s] for s in stamps[20:] if s in harness.wrenches]
    assert late and all(abs(w[0] - hover) < 0.25 * hover for w in late)  # before: 56 N (all motors) or 0 N
    assert all(np.all(np.isfinite(w)) for w in harness.wrenches.values())
    harness.last_status(lambda s: s["rejections"].get("setpoint_implausible", 0) >= 1)


def test_a_repeated_state_is_counted_and_answered_with_the_same_command(harness):
    """The lockstep simulator resends an odometry it has had no answer to (lockstep_resend_s). To
    the node the copy is a repeat of the state it stepped: no second step, its command again, the
    same bytes (the first command may be what was lost)."""
    from rclpy.time import Time

    stamps = harness.stream(20, setpoint={"z": 2.0}, answered=True)
    answered = [s for s in stamps if s in harness.wrenches]
    assert answered and answered[-1] == stamps[-1]
    harness.spin(harness.executor, lambda: False, 0.3)  # any late answer in
    count, command = harness.wrench_count, harness.wrenches[stamps[-1]].copy()
    for _ in range(3):
        harness.pub_odom.publish(_odom(Time(nanoseconds=stamps[-1]).to_msg(), child=harness.body))
    harness.last_status(lambda s: s["repeated_state"] >= 1)
    harness.spin(harness.executor, lambda: False, 0.5)  # every copy and its answer in
    # A repeat publishes no status of its own: the one that counts every answer comes at 1 Hz.
    status = harness.last_status(lambda s: s["repeated_state"] == harness.wrench_count - count)
    assert 1 <= status["repeated_state"] <= 3  # one command per copy (best effort: some may be lost)
    np.testing.assert_array_equal(harness.wrenches[stamps[-1]], command)
    final = harness.last_status(lambda s: True)
    assert final["skipped_rate"] == 0 and not final["rejections"]


def test_a_future_stamped_state_does_not_stop_the_commands(harness):
    from rclpy.time import Time

    harness.stream(40, setpoint={"z": 2.0})
    now = harness.node.get_clock().now().nanoseconds
    sent = harness.send_until_counted(lambda ns: _odom(Time(nanoseconds=ns + 3600 * 10**9).to_msg()),
                                      "state_future", setpoint={"z": 2.0})
    stamps = harness.stream(100, setpoint={"z": 2.0})
    harness.spin(harness.executor, lambda: stamps[-1] in harness.wrenches, 5.0)
    assert sum(s in harness.wrenches for s in stamps) >= 50  # before: every later state was skipped
    assert not any(k > now + 10 * 10**9 for k in harness.wrenches)  # nothing stamped in the future
    harness.last_status(lambda s: 1 <= s["rejections"].get("state_future", 0) <= sent)


def test_a_future_stamped_setpoint_goes_stale_like_any_other(harness):
    from rclpy.time import Time

    harness.stream(40, setpoint={"z": 2.0})
    now = harness.node.get_clock().now().nanoseconds
    harness.pub_sp.publish(_setpoint(Time(nanoseconds=now + 3600 * 10**9).to_msg(), z=3.0))
    harness.stream(200)  # 1 s of states, no fresh setpoint: the hold must engage (timeout 0.5 s)
    status = harness.last_status(lambda s: s["mode"] == "hold")
    assert status["rejections"].get("setpoint_future", 0) == 1  # before: it stayed "fresh" for an hour
