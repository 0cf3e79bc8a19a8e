"""The installed landing_planner_node, driven from another node through its real services and topics."""

import json
import math
import time

import pytest
import rclpy
from geometry_msgs.msg import PointStamped, PoseStamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from precland_common.core.frames import PLAIN, FrameNames
from precland_common.core.rotations import euler_from_quat
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import stamp_to_ns
from precland_common.ros.diagnostics import find_status, status_level, status_values, subscribe
from precland_common.ros.services import call_service
from sensor_msgs.msg import Range
from std_msgs.msg import String
from std_srvs.srv import Trigger

from precland_interfaces.msg import TargetVisibility

TIMEOUT_S = 10.0


class Peer:
    """The test side: lifecycle/mission clients, vehicle + tracker publishers, output subscribers."""

    def __init__(self, context, executor, spin):
        self.node = rclpy.create_node("landing_planner_test_peer", context=context)
        executor.add_node(self.node)
        self.executor, self.spin = executor, spin
        n = self.node
        self.change = n.create_client(ChangeState, itf.PLANNER_CHANGE_STATE_SRV)
        self.get = n.create_client(GetState, itf.PLANNER_GET_STATE_SRV)
        self.start = n.create_client(Trigger, itf.START_LANDING_SRV)
        self.abort = n.create_client(Trigger, itf.ABORT_SRV)
        self.odom_pub = n.create_publisher(Odometry, itf.QUAD_ODOM, itf.SENSOR_QOS)
        self.range_pub = n.create_publisher(Range, itf.QUAD_RANGE, itf.SENSOR_QOS)
        self.target_pub = n.create_publisher(Odometry, itf.LANDING_TARGET_ODOM, itf.COMMAND_QOS)
        self.visible_pub = n.create_publisher(TargetVisibility, itf.LANDING_TARGET_VISIBLE, itf.COMMAND_QOS)
        self.gps_pub = n.create_publisher(PointStamped, itf.ROVER_GPS, itf.SENSOR_QOS)
        self.setpoints, self.states = [], []
        n.create_subscription(PoseStamped, itf.SETPOINT_ATT_ALT, self.setpoints.append, itf.COMMAND_QOS)
        n.create_subscription(String, itf.PLANNER_STATE, lambda m: self.states.append(json.loads(m.data)),
                              itf.STATE_QOS)
        self.diagnostics = []
        subscribe(n, self.diagnostics)
        self.z_m = 2.0
        self.target = None  # (rel xyz, stamp age s) or None
        self.target_nan = False
        self.frames = PLAIN  # the planner's frame_prefix: the frames the vehicle and tracker publish in
        self.target_frame = None  # the target estimate's frame_id if not frames.target_relative
        self.vehicle_timer = None

    def call(self, client, request, idempotent: bool = False):
        """One request (a state change must not be sent twice); an idempotent one is resent when
        DDS loses its answer."""
        return call_service(client, request, lambda done, t_s: self.spin(self.executor, done, t_s),
                            ready_timeout_s=TIMEOUT_S, answer_timeout_s=5.0 if idempotent else TIMEOUT_S,
                            attempts=6 if idempotent else 1)

    def transition(self, transition_id):
        """A lifecycle transition; sent again while the node's state shows it was not carried out
        (DDS may lose the answer, and a loaded CI machine lost one: configure got no answer in
        10 s). A failing transition leaves the state as it was, so it is resent and answered."""
        before = self.state_id()
        request = ChangeState.Request()
        request.transition.id = transition_id
        response = call_service(self.change, request, lambda done, t_s: self.spin(self.executor, done, t_s),
                                ready_timeout_s=TIMEOUT_S, answer_timeout_s=TIMEOUT_S, attempts=3,
                                took_effect=lambda: self.state_id() != before)
        return True if response is None else response.success  # None: carried out, answer lost

    def state_id(self):
        return self.call(self.get, GetState.Request(), idempotent=True).current_state.id

    def trigger(self, client):
        return self.call(client, Trigger.Request())

    def start_vehicle(self):
        """Publish odometry, range and (optionally) the tracker at 100 Hz from this node."""
        self.vehicle_timer = self.node.create_timer(0.01, self._publish_vehicle)

    def odom_msg(self, stamp, x_m=0.0, child=None):
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = self.frames.world
        odom.child_frame_id = child or self.frames.body
        odom.pose.pose.position.x = x_m
        odom.pose.pose.position.z = self.z_m
        odom.pose.pose.orientation.w = 1.0
        return odom

    def publish_odom(self, stamp, x_m=0.0):
        self.odom_pub.publish(self.odom_msg(stamp, x_m))

    def rejected(self):
        """The rejection counts of the newest /landing_planner/state."""
        return self.states[-1].get("rejected", {}) if self.states else {}

    def wait_rejected(self, reason, count=1):
        ok = self.spin(self.executor, lambda: self.rejected().get(reason, 0) >= count, TIMEOUT_S)
        assert ok, f"{reason} not counted {count} times: {self.rejected()}"

    def publish_clock_and_odom(self, clock_pub, t_ns):
        from rosgraph_msgs.msg import Clock

        stamp = rclpy.time.Time(nanoseconds=t_ns).to_msg()
        clock_pub.publish(Clock(clock=stamp))
        self.publish_odom(stamp)

    def _publish_vehicle(self):
        now = self.node.get_clock().now()
        self.publish_odom(now.to_msg())
        rng = Range()
        rng.header.stamp = now.to_msg()
        rng.min_range, rng.max_range, rng.range = 0.05, 40.0, self.z_m - 0.2
        self.range_pub.publish(rng)
        if self.target is not None:
            rel, age_s = self.target
            est = Odometry()
            est.header.stamp = (now - rclpy.duration.Duration(seconds=age_s)).to_msg()
            est.header.frame_id = self.target_frame or self.frames.target_relative
            est.pose.pose.position.x, est.pose.pose.position.y, est.pose.pose.position.z = rel
            if self.target_nan:
                est.twist.twist.linear.x = math.nan
            self.target_pub.publish(est)
        visible = TargetVisibility(visible=self.target is not None)
        visible.header.stamp = est.header.stamp if self.target is not None else now.to_msg()
        self.visible_pub.publish(visible)

    def wait_setpoints(self, count):
        start = len(self.setpoints)
        assert self.spin(self.executor, lambda: len(self.setpoints) >= start + count, TIMEOUT_S)
        return self.setpoints[start:]

    def wait_phase(self, phase):
        def reached():
            return bool(self.states) and self.states[-1]["phase"] == phase

        ok = self.spin(self.executor, reached, TIMEOUT_S)
        assert ok, f"no {phase}; states: {self.states[-5:]}"

    def diagnostic(self, item, predicate):
        """Spin until the newest /diagnostics status 'landing_planner: <item>' (1 Hz) matches it."""
        def match():
            status = find_status(self.diagnostics, f"landing_planner: {item}")
            return status if status is not None and predicate(status) else None

        assert self.spin(self.executor, lambda: match() is not None, TIMEOUT_S), \
            find_status(self.diagnostics, f"landing_planner: {item}")
        return match()

    def spin_for(self, seconds):
        deadline = time.monotonic() + seconds
        self.spin(self.executor, lambda: time.monotonic() > deadline, seconds + 1.0)


@pytest.fixture
def peer(rclpy_context, executor, spin):
    p = Peer(rclpy_context, executor, spin)
    yield p
    p.node.destroy_node()


def test_lifecycle_and_mission_through_the_real_services(start_node, peer):
    proc = start_node("landing_planner", "landing_planner_node")
    assert peer.state_id() == State.PRIMARY_STATE_UNCONFIGURED
    refused = peer.trigger(peer.start)
    assert not refused.success and "unconfigured" in refused.message and "activate" in refused.message
    # /diagnostics in every lifecycle state: unconfigured says what to do.
    lifecycle = peer.diagnostic("lifecycle", lambda s: True)
    assert status_level(lifecycle) == 1 and lifecycle.message.startswith("unconfigured: no setpoints")
    assert lifecycle.message.endswith(f"{itf.PLANNER_CHANGE_STATE_SRV})")

    assert peer.transition(Transition.TRANSITION_CONFIGURE)
    assert peer.state_id() == State.PRIMARY_STATE_INACTIVE
    refused = peer.trigger(peer.start)
    assert not refused.success and "inactive" in refused.message
    peer.spin_for(0.3)
    assert peer.setpoints == []  # nothing while inactive

    peer.start_vehicle()
    assert peer.transition(Transition.TRANSITION_ACTIVATE)
    assert peer.state_id() == State.PRIMARY_STATE_ACTIVE
    peer.wait_phase("IDLE")
    first = peer.wait_setpoints(20)
    # The 100 Hz cadence is checked in sim time (test_sim_time_lockstep_gets_a_setpoint_at_every_
    # multiple_of_dt); here the node is on the wall clock, whose rate a busy machine decides.
    batch = peer.wait_setpoints(100)
    sp = batch[-1]
    assert sp.header.frame_id == "map"
    assert sp.pose.position.z == pytest.approx(2.0)  # idle: hold the current altitude
    q = [sp.pose.orientation.x, sp.pose.orientation.y, sp.pose.orientation.z, sp.pose.orientation.w]
    assert euler_from_quat(q) == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)
    stamps = [s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in first + batch]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))

    # No target, no GPS: start -> search at the search altitude (4 m default).
    reply = peer.trigger(peer.start)
    assert reply.success, reply.message
    peer.wait_phase("SEARCH")
    assert peer.states[-1]["attempt"] == 1 and "search attempt 1" in peer.states[-1]["reason"]
    assert set(peer.states[-1]) == {"phase", "attempt", "reacquired", "reason", "t", "mode",
                                      "lifecycle", "rejected"}
    assert peer.wait_setpoints(5)[-1].pose.position.z == pytest.approx(4.0)
    assert not peer.trigger(peer.start).success  # already landing
    mission = peer.diagnostic("mission", lambda s: status_values(s)["phase"] == "SEARCH")
    assert status_level(mission) == 0
    assert mission.message == f"SEARCH (attempt 1): {peer.states[-1]['reason']}"
    assert status_level(find_status(peer.diagnostics, "landing_planner: lifecycle")) == 0
    assert set(status_values(find_status(peer.diagnostics, "landing_planner: inputs"))) >= {
        "odom.age_s", "range.age_s", "gps.age_s", "target.age_s"}

    reply = peer.trigger(peer.abort)
    assert reply.success
    peer.wait_phase("ABORTED")

    assert peer.transition(Transition.TRANSITION_DEACTIVATE)
    peer.wait_phase("IDLE")
    peer.spin_for(0.1)
    count = len(peer.setpoints)
    peer.spin_for(0.3)
    assert len(peer.setpoints) == count  # deactivated: no more setpoints
    assert peer.transition(Transition.TRANSITION_CLEANUP)
    assert peer.state_id() == State.PRIMARY_STATE_UNCONFIGURED
    assert proc.poll() is None


def test_bad_parameter_fails_configure_naming_it(start_node, peer, tmp_path):
    params = tmp_path / "bad.yaml"
    params.write_text("landing_planner:\n  ros__parameters:\n    search_timeout_s: -2.0\n")
    proc = start_node("landing_planner", "landing_planner_node", "--ros-args", "--params-file", str(params))
    assert not peer.transition(Transition.TRANSITION_CONFIGURE)
    assert peer.state_id() == State.PRIMARY_STATE_UNCONFIGURED
    assert peer.spin(peer.executor, lambda: "search_timeout_s" in proc.output(), TIMEOUT_S), proc.output()
    assert "search_timeout_s out of range Min: 0.0" in proc.output()  # the descriptor's range


def test_autostart_with_a_bad_parameter_exits_non_zero(start_node, tmp_path):
    params = tmp_path / "bad.yaml"
    params.write_text("landing_planner:\n  ros__parameters:\n    schedule_mode: fast\n    autostart: true\n")
    proc = start_node("landing_planner", "landing_planner_node", "--ros-args", "--params-file", str(params))
    deadline = time.monotonic() + TIMEOUT_S
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() == 1
    assert "schedule_mode" in proc.output()


@pytest.mark.parametrize("bad, prefix", [("nan", ""), ("stale", "uav1/")])
def test_nan_or_stale_target_never_produces_a_descent(start_node, peer, repo_root, bad, prefix):
    """With frame_prefix uav1/ (issue 18) the vehicle is map -> uav1/base_link and the target is in
    uav1/quad_enu: those are flown on; the plain names are wrong frames (never a descent either)."""
    proc = start_node("landing_planner", "landing_planner_node", "--ros-args", "--params-file",
                      str(repo_root / "config" / "landing_planner.yaml"), "-p", "autostart:=true",
                      "-p", "search_altitude_m:=2.0", *(["-p", f"frame_prefix:={prefix}"] if prefix else []))
    peer.frames = FrameNames.from_parameter(prefix)
    peer.start_vehicle()
    peer.wait_phase("IDLE")
    # Right above the target: a good estimate would start the descent within 0.3 s.
    peer.target = ([0.0, 0.0, -1.8], 0.04 if bad == "nan" else 0.5)
    peer.target_nan = bad == "nan"
    peer.wait_setpoints(10)
    assert peer.trigger(peer.start).success
    batch = peer.wait_setpoints(150)
    assert min(s.pose.position.z for s in batch) >= 2.0 - 1e-9
    assert {s["phase"] for s in peer.states} <= {"UNCONFIGURED", "IDLE", "START", "SEARCH"}
    reason = "target_nan" if bad == "nan" else "target_stale"
    assert peer.spin(peer.executor, lambda: f"rejected ({reason})" in proc.output(), TIMEOUT_S)
    peer.wait_rejected(reason)
    if prefix:
        # A good estimate in the plain quad_enu, and the vehicle's plain base_link: refused.
        peer.target, peer.target_nan, peer.target_frame = ([0.0, 0.0, -1.8], 0.04), False, "quad_enu"
        peer.wait_rejected("target_frame")
        for _ in range(5):  # best effort, between the good ones of the 100 Hz timer
            peer.odom_pub.publish(peer.odom_msg(peer.node.get_clock().now().to_msg(), child="base_link"))
            if peer.spin(peer.executor, lambda: peer.rejected().get("odom_frame", 0) >= 1, 1.0):
                break
        peer.wait_rejected("odom_frame")
        batch = peer.wait_setpoints(30)
        assert min(s.pose.position.z for s in batch) >= 2.0 - 1e-9
        assert {s.header.frame_id for s in peer.setpoints} == {"map"}  # shared: never prefixed
        peer.target_frame = None
    # The same geometry with a good estimate does descend (the check above can fail).
    peer.target, peer.target_nan = ([0.0, 0.0, -1.8], 0.04), False
    peer.wait_phase("DESCEND")
    assert peer.spin(peer.executor, lambda: peer.setpoints[-1].pose.position.z < 1.9, TIMEOUT_S)


def test_sim_time_lockstep_gets_a_setpoint_at_every_multiple_of_dt(start_node, peer):
    """Lockstep as rover_sim runs it: /clock in 2.5 ms steps from an odd phase; at every 10 ms the
    simulator waits for a setpoint stamped with exactly that time before it advances."""
    from rosgraph_msgs.msg import Clock

    start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", "use_sim_time:=true")
    clock_pub = peer.node.create_publisher(Clock, itf.CLOCK, 10)
    peer.z_m = 1.5
    assert peer.spin(peer.executor, lambda: clock_pub.get_subscription_count() > 0, TIMEOUT_S)
    step_ns = 2_500_000
    t_ns = 5_000_000_000 + 3 * step_ns
    waited = []

    def newest_ns():
        if not peer.setpoints:
            return -1
        return stamp_to_ns(peer.setpoints[-1].header.stamp)

    def publish(t):
        peer.publish_clock_and_odom(clock_pub, t)

    publish(t_ns)
    peer.spin_for(0.2)
    # Configured and activated while the clock stands at 5.0075 s: mid-period.
    assert peer.transition(Transition.TRANSITION_CONFIGURE)
    assert peer.transition(Transition.TRANSITION_ACTIVATE)
    assert peer.spin(peer.executor, lambda: peer.odom_pub.get_subscription_count() > 0, TIMEOUT_S)
    # Warm up until the planner answers at all (discovery, first odometry).
    for _ in range(400):
        t_ns += step_ns
        publish(t_ns)
        peer.spin_for(0.005)
        if t_ns % 10_000_000 == 0 and newest_ns() == t_ns:
            break
    assert newest_ns() == t_ns, "the planner never answered on a multiple of 10 ms"
    def barriers(n_steps):
        nonlocal t_ns
        for _ in range(n_steps):
            t_ns += step_ns
            publish(t_ns)
            if t_ns % 10_000_000 == 0:
                want = t_ns
                ok = peer.spin(peer.executor, lambda: newest_ns() >= want, 2.0)  # noqa: B023
                waited.append((want, ok, newest_ns()))

    barriers(80)
    # Reactivated while the clock stands mid-period: a plain timer would now fire 7.5 ms late.
    assert peer.transition(Transition.TRANSITION_DEACTIVATE)
    for _ in range(3):
        t_ns += step_ns
        publish(t_ns)
        peer.spin_for(0.05)
    assert peer.transition(Transition.TRANSITION_ACTIVATE)
    barriers(81)
    assert len(waited) >= 40
    assert all(ok and got == want for want, ok, got in waited), waited
    assert peer.setpoints[-1].pose.position.z == pytest.approx(1.5)


def test_a_copy_of_a_steps_clock_steps_again_or_sends_its_setpoint_again(start_node, peer):
    """The lockstep simulator resends the clock (and the newest odometry) of a step it has no
    setpoint for. A step without a vehicle state (its odometry lost) changed nothing: its clock
    again steps again, now with the odometry; a step that had a setpoint sends the same one again
    (the setpoint may be what was lost). A later clock within the same period opens no step."""
    from rosgraph_msgs.msg import Clock

    start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", "use_sim_time:=true")
    clock_pub = peer.node.create_publisher(Clock, itf.CLOCK, 10)
    peer.z_m = 1.5
    assert peer.spin(peer.executor, lambda: clock_pub.get_subscription_count() > 0, TIMEOUT_S)

    def clock(t_ns, copies=1):
        for _ in range(copies):
            clock_pub.publish(Clock(clock=rclpy.time.Time(nanoseconds=t_ns).to_msg()))
        peer.spin_for(0.3)

    t0 = 7_000_000_000
    clock(t0 - 2_500_000)
    assert peer.transition(Transition.TRANSITION_CONFIGURE)
    assert peer.transition(Transition.TRANSITION_ACTIVATE)
    assert peer.spin(peer.executor, lambda: peer.odom_pub.get_subscription_count() > 0, TIMEOUT_S)
    # the time source's /clock reader and the planner's own (created at configure)
    assert peer.spin(peer.executor, lambda: clock_pub.get_subscription_count() >= 2, TIMEOUT_S)
    clock(t0, copies=3)  # a step with no odometry at all: no setpoint, nothing changed
    assert not peer.setpoints
    stamp = rclpy.time.Time(nanoseconds=t0).to_msg()
    for _ in range(3):  # best effort: the odometry the simulator resends
        peer.publish_odom(stamp)
    peer.spin_for(0.3)
    clock(t0)  # the resent clock: the step again, now with a vehicle state
    assert peer.spin(peer.executor, lambda: len(peer.setpoints) >= 1, TIMEOUT_S)
    first = peer.setpoints[-1]
    assert stamp_to_ns(first.header.stamp) == t0 and first.pose.position.z == pytest.approx(1.5)
    clock(t0)  # once more: the same setpoint again, no new step
    assert peer.spin(peer.executor, lambda: len(peer.setpoints) >= 2, TIMEOUT_S)
    assert peer.setpoints[-1] == first
    sent = len(peer.setpoints)
    clock(t0 + 2_500_000)  # within the period: no step
    assert len(peer.setpoints) == sent
    peer.publish_odom(rclpy.time.Time(nanoseconds=t0 + 7_500_000).to_msg())
    clock(t0 + 10_000_000)  # the next period: a step
    assert peer.spin(peer.executor, lambda: len(peer.setpoints) > sent, TIMEOUT_S)
    assert stamp_to_ns(peer.setpoints[-1].header.stamp) == t0 + 10_000_000


def test_sim_time_drives_the_timer_and_the_stamps(start_node, peer):
    """With use_sim_time the 100 Hz timer runs on /clock and every setpoint carries that time."""
    from rosgraph_msgs.msg import Clock

    start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", "use_sim_time:=true",
               "-p", "autostart:=true")
    clock_pub = peer.node.create_publisher(Clock, itf.CLOCK, 10)
    peer.z_m = 1.5
    sim = {"t_ns": 5_000_000_000}  # 5 s of sim time; the wall clock is decades later

    def tick():
        sim["t_ns"] += 10_000_000
        peer.publish_clock_and_odom(clock_pub, sim["t_ns"])

    peer.node.create_timer(0.01, tick)
    batch = peer.wait_setpoints(30)
    stamps = [s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in batch]
    assert all(5.0 < t < sim["t_ns"] * 1e-9 + 1e-9 for t in stamps)
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert batch[-1].pose.position.z == pytest.approx(1.5)
    # /diagnostics at 1 Hz of sim time, stamped with it: two within a few simulated seconds (the
    # clock runs 5x faster from here on; each odometry is at most 50 ms old, under odom_timeout_s).
    n_before = len(peer.diagnostics)
    for _ in range(60):
        sim["t_ns"] += 40_000_000
        tick()
        peer.spin_for(0.01)
    assert peer.spin(peer.executor, lambda: len(peer.diagnostics) >= n_before + 2, TIMEOUT_S)
    diag_s = [stamp_to_ns(a.header.stamp) * 1e-9 for a in peer.diagnostics]
    assert all(5.0 <= t <= sim["t_ns"] * 1e-9 for t in diag_s) and diag_s == sorted(diag_s)
    inputs = [s for a in peer.diagnostics for s in a.status if s.name == "landing_planner: inputs"]
    assert any(status_level(s) == 1 and "no fresh range" in s.message for s in inputs)  # no lidar here


def _tilt_deg(sp) -> float:
    o = sp.pose.orientation
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (o.x * o.x + o.y * o.y)))))


def _finite(sp) -> bool:
    o, p = sp.pose.orientation, sp.pose.position
    return all(math.isfinite(v) for v in (o.x, o.y, o.z, o.w, p.x, p.y, p.z))


def test_invalid_lifecycle_transitions_are_refused_and_the_node_stays_up(start_node, peer):
    """Issue 16: ChangeState activate while unconfigured raised 'Transition is not registered'
    in the service handler and took the node down."""
    proc = start_node("landing_planner", "landing_planner_node")
    assert peer.state_id() == State.PRIMARY_STATE_UNCONFIGURED
    assert not peer.transition(Transition.TRANSITION_ACTIVATE)  # not from unconfigured
    assert not peer.transition(Transition.TRANSITION_DEACTIVATE)
    assert not peer.transition(99)  # no such transition at all
    request = ChangeState.Request()
    request.transition.label = "take_off"
    assert not peer.call(peer.change, request).success
    assert peer.state_id() == State.PRIMARY_STATE_UNCONFIGURED and proc.poll() is None
    assert peer.transition(Transition.TRANSITION_CONFIGURE)
    assert not peer.transition(Transition.TRANSITION_CONFIGURE)  # configured already (a second landing_run)
    assert peer.transition(Transition.TRANSITION_ACTIVATE)
    assert peer.state_id() == State.PRIMARY_STATE_ACTIVE
    peer.wait_rejected("lifecycle_transition_refused", 4)
    assert "rejected (lifecycle_transition_refused)" in proc.output()
    assert proc.poll() is None


@pytest.mark.parametrize("what, value", [("odom_x", 1e308), ("odom_x", 1e30), ("target_x", 1e30)])
def test_implausible_vehicle_or_target_never_reaches_the_setpoint(start_node, peer, what, value):
    """Issue 16: one odometry with x = 1e308 gave NaN roll/pitch, x = 1e30 a full tilt; a target
    1e30 m away the same."""
    proc = start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", "autostart:=true")
    peer.start_vehicle()
    peer.wait_phase("IDLE")
    peer.wait_setpoints(10)
    start = len(peer.setpoints)
    if what == "target_x":
        peer.target = ([value, 0.0, -1.8], 0.04)
        assert peer.trigger(peer.start).success
    for _ in range(30):
        if what == "odom_x":
            peer.publish_odom(peer.node.get_clock().now().to_msg(), x_m=value)
        peer.spin_for(0.02)
    batch = peer.wait_setpoints(20)
    batch = peer.setpoints[start:]
    assert all(_finite(sp) for sp in batch), "non-finite setpoint"
    assert max(_tilt_deg(sp) for sp in batch) < 1.0  # hovering over a still target: level
    peer.wait_rejected("odom_implausible" if what == "odom_x" else "target_implausible")
    assert proc.poll() is None


def test_every_rejection_reason_is_counted_on_the_state_topic_and_logged_once(start_node, peer):
    """Issue 16: the reasons shared one warning throttled to 2 s (7 of ~30 kinds ever appeared)
    and the counts were published nowhere; +inf range ('no return') was logged as range_nan."""
    proc = start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", "autostart:=true")
    peer.start_vehicle()
    peer.wait_phase("IDLE")
    # Every input matched before its first message (best effort: one sent earlier is lost; under
    # load the range subscription matched after its first message was sent).
    pubs = (peer.range_pub, peer.gps_pub, peer.odom_pub, peer.target_pub)
    assert peer.spin(peer.executor, lambda: all(p.get_subscription_count() > 0 for p in pubs), TIMEOUT_S)

    def stamp(dt_s=0.0):
        # Stamped when sent: a stamp taken once at the start would go stale on a slow machine.
        return (peer.node.get_clock().now() + rclpy.duration.Duration(seconds=dt_s)).to_msg()

    expected = {}

    def send(pub, msg, reason):
        # One at a time: the tracker topics keep only the last message (COMMAND_QOS, depth 1).
        # The sensors are best effort: a receiver starved on a loaded machine may drop one (a clean
        # clone lost the first +inf range so), so it is sent again until counted.
        expected[reason] = peer.rejected().get(reason, 0) + 1
        for _ in range(5):
            pub.publish(msg)
            if peer.spin(peer.executor, lambda: peer.rejected().get(reason, 0) >= expected[reason], 2.0):
                return
        peer.wait_rejected(reason, expected[reason])

    for _ in range(3):
        rng = Range(min_range=0.05, max_range=40.0, range=math.inf)
        rng.header.stamp = stamp()
        send(peer.range_pub, rng, "range_no_return")
    rng = Range(min_range=0.05, max_range=40.0, range=math.nan)
    rng.header.stamp = stamp()
    send(peer.range_pub, rng, "range_nan")
    gps = PointStamped()
    gps.header.stamp, gps.header.frame_id = stamp(), "wgs84"
    send(peer.gps_pub, gps, "gps_frame")
    gps = PointStamped()
    gps.header.stamp, gps.header.frame_id = stamp(), itf.WORLD_FRAME
    gps.point.x = 1e30
    send(peer.gps_pub, gps, "gps_implausible")
    odom = peer.odom_msg(stamp())
    odom.pose.pose.orientation.w = 0.0
    send(peer.odom_pub, odom, "odom_quaternion")
    odom = peer.odom_msg(stamp())
    odom.header.frame_id = "odom"
    send(peer.odom_pub, odom, "odom_frame")
    send(peer.odom_pub, peer.odom_msg(stamp(3600.0)), "odom_future")
    target = Odometry()
    target.header.stamp, target.header.frame_id = stamp(), itf.TARGET_RELATIVE_FRAME
    target.pose.pose.position.y = math.inf
    send(peer.target_pub, target, "target_nan")
    target = Odometry()
    target.header.stamp, target.header.frame_id = stamp(3600.0), itf.TARGET_RELATIVE_FRAME
    send(peer.target_pub, target, "target_future")
    for offset_s, reason in ((3600.0, "visible_future"), (-3600.0, "visible_stale")):
        visible = TargetVisibility(visible=True)
        visible.header.stamp = stamp(offset_s)
        send(peer.visible_pub, visible, reason)
    # An answer older than one already taken: a publisher of its own with a deep queue, so the
    # peer's own visibility messages (keep-last-1) cannot overwrite either before it is sent.
    queue_pub = peer.node.create_publisher(TargetVisibility, itf.LANDING_TARGET_VISIBLE,
                                           itf.COMMAND_QUEUE_QOS)
    assert peer.spin(peer.executor, lambda: queue_pub.get_subscription_count() > 0, TIMEOUT_S)
    newer, older = TargetVisibility(visible=True), TargetVisibility(visible=True)
    newer.header.stamp, older.header.stamp = stamp(0.1), stamp(-0.1)
    expected["visible_out_of_order"] = peer.rejected().get("visible_out_of_order", 0) + 1
    queue_pub.publish(newer)
    queue_pub.publish(older)
    for reason, count in expected.items():
        peer.wait_rejected(reason, count)
    out = proc.output()
    for reason in expected:
        if reason != "range_no_return":
            assert f"rejected ({reason})" in out, reason  # the first of each kind at once
    # A no-return range is counted, never warned (the OK health line may list it among the counts
    # since the start: CI's slower machine logged one).
    warnings = [line for line in out.splitlines() if line.startswith("[WARN]") or line.startswith("[ERROR]")]
    assert not [line for line in warnings if "range_no_return" in line], warnings
    assert "rejected (range_nan)" in out
    assert proc.poll() is None


def test_sixty_concurrent_start_and_abort_calls_are_all_answered(start_node, peer):
    """Issue 16: of 60 concurrent start/abort calls 40 were never answered (service queue of 10).

    Two callers, 30 calls each in one burst (each client's own queue holds them). Each client
    is first answered once: a response to a client the server has not discovered yet is lost
    in any ROS 2 service (the server waits 100 ms for it), which is not what this tests.
    """
    from rclpy.qos import QoSProfile

    proc = start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", "autostart:=true")
    peer.start_vehicle()
    peer.wait_phase("IDLE")
    deep = QoSProfile(depth=100)
    clients = {srv: peer.node.create_client(Trigger, srv, qos_profile=deep)
               for srv in (itf.ABORT_SRV, itf.START_LANDING_SRV)}
    for client in clients.values():
        peer.trigger(client)  # the first: abort refused (idle), start accepted
    calls = [clients[itf.START_LANDING_SRV if i % 2 == 0 else itf.ABORT_SRV].call_async(Trigger.Request())
             for i in range(60)]
    assert peer.spin(peer.executor, lambda: all(f.done() for f in calls), 30.0), \
        f"{sum(not f.done() for f in calls)} of 60 calls never answered"
    replies = [f.result() for f in calls]
    assert all(r.message for r in replies)
    assert any(r.success for r in replies[1::2])  # an abort went through; the rest were refused, with why
    assert proc.poll() is None


def test_envelope_parameters_apply_while_configured(start_node, peer, param_client):
    proc = start_node("landing_planner", "landing_planner_node", "--ros-args", "-p", "autostart:=true")
    peer.start_vehicle()
    peer.wait_phase("IDLE")
    client = param_client("landing_planner")
    assert client.get("envelope.max_target_distance_m").double_value == 100.0
    ok, reason = client.set("envelope.max_target_distance_m", "1")  # the target below is 1.8 m away
    assert ok, reason
    peer.target = ([0.0, 0.0, -1.8], 0.04)
    peer.wait_rejected("target_implausible", 5)
    ok, reason = client.set("envelope.min_altitude_m", "600.0")  # above max_altitude_m
    assert not ok and "envelope.min_altitude_m" in reason
    assert proc.poll() is None
