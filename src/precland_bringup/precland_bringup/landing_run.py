"""Start script: one simulated landing on the moving rover, every node in its own process.

    ros2 run precland_bringup landing_run --speed 2.0 --out out/landing      # or: ./dev land
    ros2 run precland_bringup landing_run --help

What it does, in order:

1. picks a free ROS domain (or ``--domain-id``), localhost discovery, sim time;
2. starts dob_controller_node, ir_beacon_tracker_node and landing_planner_node
   from the installed workspace as `ros2 run` finds them, each with its
   config/<node>.yaml and the scenario's ``-p`` overrides, then
   rover_sim_node in lockstep (it waits for the controller before stepping);
   the tracker and planner read the companion computer's stream
   (``-r /quad/odom:=/quad/odom_companion``), the controller /quad/odom;
   ``--profile`` sets the simulator's sensor profile (its overrides only);
3. records every topic of the topic table into a rosbag2 MCAP file;
4. configures and activates the planner through its lifecycle services
   (lifecycle_msgs/srv/ChangeState) and calls /landing_planner/start_landing;
5. waits for the planner's DONE/ABORTED, a crash, a node that dies, or the
   time limit (sim time, and a wall-clock guard);
6. stops every node with SIGINT to its process group (then SIGTERM, SIGKILL),
   closes the bag, and writes the report (Fig. 12-15 PNGs, Table-5 row).

Ctrl-C or SIGTERM at any point goes through the same stop-and-close path,
so no node outlives the script and the bag is always finished. A node that
dies is named in the result and on stderr; the simulator's lockstep
timeouts (commands that never came) are reported from /sim/events.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from precland_common.core.frames import prefix_for_namespace
from precland_common.core.validation import ParameterError
from precland_common.ros import interfaces as itf
from precland_common.ros.domains import lease_domain
from precland_common.ros.processes import NodeProcess
from precland_common.ros.services import call_service

from precland_bringup import scenario as scenario_mod
from precland_bringup.scenario import NODES, PROFILES, LandingScenario, load_overlay, params_file

EXECUTABLES = {
    "dob_controller": "dob_controller_node",
    "ir_beacon_tracker": "ir_beacon_tracker_node",
    "landing_planner": "landing_planner_node",
    "rover_sim": "rover_sim_node",
}
# On the companion computer: they get the state estimate as MAVLink delivers it. Remapped whatever
# the profile (the ideal one makes both streams the same), so the estimators' command lines never
# depend on the simulator's profile, and the in-process loop (precland_bringup.closed_loop) is
# wired the same way.
COMPANION_NODES = ("ir_beacon_tracker", "landing_planner")
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
FINISH_AFTER_REST_S = 5.0  # the simulator's finish_after_rest_s: the world ends this long after rest
# (the planner's DONE comes 1.5-2 s after rest: landed_hold_s 0.5 + done_delay_s 1 + detection)
FINISH_WAIT_WALL_S = 60.0  # after DONE, wait at most this long (wall) for that end


class Stop(Exception):
    """Raised by the SIGINT/SIGTERM handler to leave the run through the clean-up path."""


def ros_arg(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(ros_arg(v) for v in value) + "]"
    return str(value)


@dataclass
class RunResult:
    outcome: str  # 'landed', 'failed', 'node_died', 'time_limit', 'interrupted'
    success: bool
    row: dict = field(default_factory=dict)  # Table-5 row (precland_bringup.report.landing_row)
    died: dict = field(default_factory=dict)  # node -> exit code
    lockstep_timeouts: dict = field(default_factory=dict)
    lockstep_resends: int = 0  # barrier inputs the simulator published again (wall clock: load-dependent)
    phases: list = field(default_factory=list)
    bag: str | None = None
    bag_error: str | None = None  # the recording stopped early (e.g. a full disk)
    report_dir: str | None = None
    logs: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    sim_time_s: float = 0.0
    exit_codes: dict = field(default_factory=dict)  # node -> code after the stop

    def as_dict(self) -> dict:
        return dict(self.__dict__)


# What a run writes into its output folder; a new run replaces these, nothing else.
OUTPUTS = ("bag", "report", "logs", "scenario.json", "result.json")


def validate_namespace(namespace: str) -> str:
    """'/uav1' from '/uav1', 'uav1' or '/uav1/'; a name ROS would refuse is refused here, by name
    (rclpy's own namespace rules)."""
    from rclpy.exceptions import InvalidNamespaceException
    from rclpy.validate_namespace import validate_namespace as rclpy_validate

    ns = "/" + namespace.strip("/")
    try:
        rclpy_validate(ns)
    except InvalidNamespaceException as exc:
        raise ValueError(f"--namespace {namespace!r}: {str(exc).splitlines()[0]}") from None
    return ns


def prepare_output(out: Path, log=print) -> None:
    """Make ``out`` ready for a run: the previous run's bag, report and logs are replaced.

    (rosbags refuses to write into an existing bag folder: the second ``./dev land`` failed.)
    Anything else in the folder is left alone.
    """
    out.mkdir(parents=True, exist_ok=True)
    old = [name for name in OUTPUTS if (out / name).exists()]
    if old:
        log(f"landing_run: replacing the previous run's {', '.join(old)} in {out}")
    for name in old:
        path = out / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    (out / "logs").mkdir()


class LandingRun:
    """One landing. ``run()`` blocks; tests may reach ``procs`` (e.g. to kill a node)."""

    def __init__(self, scn: LandingScenario, out: Path, record: bool = True, domain_id: int | None = None,
                 wall_limit_s: float | None = None, log=print, extra_overrides: dict | None = None,
                 namespace: str = "/"):
        self.scn = scn
        self.namespace = validate_namespace(namespace)
        self.out = Path(out)
        self.record = record
        # A leased id: no other landing_run, test or benchmark on this machine holds it.
        self._lease = lease_domain() if domain_id is None else None
        self.domain_id = domain_id if domain_id is not None else self._lease.domain_id
        self.wall_limit_s = wall_limit_s if wall_limit_s is not None else 60.0 + 10.0 * scn.time_limit_s
        self.log = log
        self.procs: dict[str, NodeProcess] = {}
        self.states: list[dict] = []
        self.events: list[dict] = []
        self._sim_t_s = 0.0
        self.hooks = []  # callables(run, sim_t_s) called every loop turn (tests use them)
        self.extra_overrides = extra_overrides or {}  # node -> {parameter: value}, after the scenario's

    # -- processes -------------------------------------------------------------------
    def _env(self) -> dict:
        env = dict(os.environ)
        env.update(ROS_DOMAIN_ID=str(self.domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
        # One BLAS thread per node: OpenBLAS splits even the tracker's small products over its
        # threads in an order that varies from run to run, and the rounding made two landings of
        # one seed differ (issue 12); on two cores the extra threads only compete with the nodes.
        env.update({name: "1" for name in BLAS_THREAD_VARIABLES})
        env.pop("ROS_STATIC_PEERS", None)
        return env

    def _start(self, node: str) -> None:
        overrides = dict(self.scn.overrides()[node])
        overrides["use_sim_time"] = node != "rover_sim"
        if self.namespace != "/":  # one /tf for every vehicle of the domain: frames carry the vehicle
            overrides["frame_prefix"] = prefix_for_namespace(self.namespace)
        if node == "rover_sim":
            overrides["mode"] = "lockstep"
            overrides["duration_s"] = float(self.scn.time_limit_s)
            # Do not step before the planner and the tracker are there too: a vehicle
            # started in the air falls while nobody commands it.
            overrides["lockstep_wait_for"] = ["wrench", "setpoint", "visible"]
            # ... nor before every /clock reader we start has matched, or the bag misses the
            # flight's first steps: every node on sim time, this script's node and its recorder.
            on_sim_time = [n for n in NODES if n != "rover_sim"]
            overrides["lockstep_wait_for_clock_readers"] = len(on_sim_time) + 1 + int(self.record)
            # Hold the world before the step that reaches start_landing_at_s: the request is
            # answered while every clock stands still, so the landing starts at an exact sim time.
            overrides["lockstep_pause_at_s"] = float(self.scn.start_landing_at_s)
            # ... and end the run at a sim time of its own: after the planner's DONE (1 s after
            # its touchdown detection) the world stops FINISH_AFTER_REST_S after the vehicle came
            # to rest, not when this script gets round to stopping it, so two runs end alike.
            overrides["finish_after_rest_s"] = FINISH_AFTER_REST_S
            # /clock at the planner's rate (the simulator's setpoint_rate_hz, 100 Hz), not every
            # 400 Hz step: the planner steps on each tick and nothing else needs a finer node clock
            # (every message keeps its exact stamp); five readers take a quarter of the messages.
            overrides["clock_rate_hz"] = self._clock_rate_hz()
        if node == "ir_beacon_tracker":
            # Answer each image when the simulator waits for the answer, not earlier (issue 12).
            overrides["lockstep_answer_slack_s"] = itf.LOCKSTEP_IMAGE_ANSWER_SLACK_NS * 1e-9
        overrides.update(self.extra_overrides.get(node, {}))
        args = ["--ros-args", "--params-file", str(params_file(node)), *self._namespace_args()]
        if node in COMPANION_NODES:
            args += ["-r", f"{itf.QUAD_ODOM}:={itf.QUAD_ODOM_COMPANION}"]
        for name, value in overrides.items():
            args += ["-p", f"{name}:={ros_arg(value)}"]
        log_path = self.out / "logs" / f"{node}.log"
        # The nodes hold the domain's lock too: one that outlives this script keeps the id taken.
        fds = self._lease.fds if self._lease is not None else ()
        self.procs[node] = NodeProcess(node, EXECUTABLES[node], args, env=self._env(), pass_fds=fds,
                                       log_path=log_path, name=node)

    def _namespace_args(self) -> list[str]:
        """Every node of this vehicle in its namespace; its world's /clock with it (one simulator,
        one clock: two vehicles in one domain each fly in their own lockstep world)."""
        if self.namespace == "/":
            return []
        return ["-r", f"__ns:={self.namespace}", "-r", f"{itf.CLOCK}:={itf.CLOCK_IN_NAMESPACE}"]

    def stop_all(self) -> dict:
        codes = {}
        for node in reversed(list(self.procs)):
            codes[node] = self.procs[node].stop()
        return codes

    def _dead(self) -> dict:
        return {n: p.poll() for n, p in self.procs.items() if p.poll() is not None}

    # -- the run ---------------------------------------------------------------------
    def run(self) -> RunResult:
        prepare_output(self.out, self.log)
        (self.out / "scenario.json").write_text(json.dumps(self.scn.overrides(), indent=2))
        wall0 = time.monotonic()
        # Our own handlers, also when started with SIGINT ignored (``landing_run &`` in a script):
        # both signals leave through the clean-up below; rclpy's handlers would shut the context
        # down under the recorder's feet instead.
        previous = {sig: signal.signal(sig, self._on_stop_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        context = rclpy.Context()
        rclpy.init(context=context, domain_id=self.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        node = recorder = None
        result = RunResult("interrupted", False)
        try:
            for name in ("dob_controller", "ir_beacon_tracker", "landing_planner"):  # NODES but the simulator
                self._start(name)
            node = self._make_node(context)
            if self.record:
                from precland_bringup.recorder import BagRecorder

                recorder = BagRecorder(node, self.out / "bag")
                # The planner's first state (UNCONFIGURED) and the tracker's and the controller's
                # first status (sent at their start) in the bag before the world moves: all are
                # transient local with depth 1, so a recorder matched after the next one was sent
                # (the tracker's, at its first frame) would miss it, by the wall clock (a clean
                # clone's .ci/run under load). Having them also means the recorder has matched
                # those processes: the controller's commands were once recorded only from 1.4 s of
                # sim time on (its status was not waited for).
                first = (itf.PLANNER_STATE, itf.TRACKER_STATUS, itf.CONTROLLER_STATUS)
                if not self._spin_until(lambda: all(recorder.counts.get(t, 0) > 0 for t in first), 30.0):
                    self.log("landing_run: no landing_planner state, ir_beacon_tracker or dob_controller "
                             "status within 30 s; configuring anyway", file=sys.stderr)
            self._activate_planner(node)
            self._start("rover_sim")
            result = self._supervise(node)
        except (KeyboardInterrupt, Stop):
            self.log("landing_run: interrupted: stopping every node", file=sys.stderr)
            result = RunResult("interrupted", False)
        finally:
            codes = self.stop_all()
            if recorder is not None:
                recorder.close()
            if node is not None:
                self._executor.shutdown()  # detach first, as the nodes do (node_main)
                node.destroy_node()
            context.try_shutdown()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            if self._lease is not None:
                self._lease.release()
        result.logs = {n: str(p.log_path) for n, p in self.procs.items()}
        # From the first configured state on: whether this script also saw the planner unconfigured
        # depends on when its subscription matched (wall clock), not on the flight.
        first = next((i for i, s in enumerate(self.states) if s["phase"] != "UNCONFIGURED"), len(self.states))
        result.phases = [(s["t"], s["phase"], s["attempt"], s["reason"]) for s in self.states[first:]]
        final = self.events[-1] if self.events else {}
        result.lockstep_timeouts = final.get("lockstep_timeouts_by_barrier") or {}
        result.lockstep_resends = int(final.get("lockstep_resends") or 0)
        # The last simulated step: the newest /clock (the simulator's last event can be older,
        # e.g. its touchdown, when the run ends at the planner's DONE).
        result.sim_time_s = max(float(final.get("t_s") or 0.0), self._sim_t_s)
        result.wall_time_s = time.monotonic() - wall0
        if recorder is not None:
            result.bag, result.bag_error = str(recorder.path), recorder.error
        if recorder is not None and recorder.error is None:
            from precland_bringup.report import write_report

            try:
                row = write_report(recorder.path, self.out / "report", title=self._title())
                result.row, result.report_dir = row, str(self.out / "report")
                result.success = result.outcome == "landed" and row["success"]
            except OSError as exc:
                self.log(f"landing_run: the report could not be written: {exc}", file=sys.stderr)
                recorder = None  # the row from the events below
        if recorder is None or recorder.error is not None:
            # No bag: the Table-5 row from what the script saw on /sim/events and the planner state.
            from precland_bringup.report import landing_row

            result.row = landing_row({"events": self.events, "planner": self.states})
            result.success = result.outcome == "landed" and result.row["success"]
        result.exit_codes = codes
        try:
            (self.out / "result.json").write_text(json.dumps(result.as_dict(), indent=2, default=str))
        except OSError as exc:
            self.log(f"landing_run: result.json could not be written: {exc}", file=sys.stderr)
        return result

    def _title(self) -> str:
        s = self.scn
        return (f"(rover {s.rover_speed_mps:.1f} m/s, {s.planner_mode}, {s.controller}, seed {s.seed}, "
                f"{s.profile} profile)")

    def _on_stop_signal(self, signum, frame):
        raise Stop()

    def _make_node(self, context):
        from precland_common.ros.node_main import make_executor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from std_msgs.msg import String

        class CountingNode(Node):
            """Counts the subscription callbacks it has run (the recorder's too): the
            EventsExecutor's spin_once runs at most one event and does not say whether it ran one."""

            callbacks_run = 0

            def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
                def counted(msg):
                    self.callbacks_run += 1
                    callback(msg)
                return super().create_subscription(msg_type, topic, counted, qos_profile, **kwargs)

        node = CountingNode("landing_run", context=context, cli_args=["--ros-args", *self._namespace_args()],
                            parameter_overrides=[Parameter("use_sim_time", value=True)])
        self._node = node
        self._executor = make_executor(context=context)
        self._executor.add_node(node)
        node.create_subscription(String, itf.PLANNER_STATE, lambda m: self.states.append(json.loads(m.data)),
                                 itf.STATE_QOS)
        node.create_subscription(String, itf.SIM_EVENTS, lambda m: self.events.append(json.loads(m.data)),
                                 itf.STATE_QOS)
        return node

    def _spin_until(self, predicate, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            self._executor.spin_once(timeout_sec=0.02)
            if self._dead():
                return bool(predicate())
        return bool(predicate())

    def _call(self, client, request, took_effect=None, timeout_s: float = 30.0):
        """The reply, or None when the reply was lost but ``took_effect()`` (see
        precland_common.ros.services: DDS can lose an answer; a request is resent only when its
        effect is not there)."""
        return call_service(client, request, self._spin_until, ready_timeout_s=timeout_s,
                            took_effect=took_effect)

    def _activate_planner(self, node) -> None:
        from lifecycle_msgs.msg import State, Transition
        from lifecycle_msgs.srv import ChangeState, GetState

        change = node.create_client(ChangeState, itf.PLANNER_CHANGE_STATE_SRV)
        get = node.create_client(GetState, itf.PLANNER_GET_STATE_SRV)
        for transition, goal, label in (
                (Transition.TRANSITION_CONFIGURE, State.PRIMARY_STATE_INACTIVE, "configure"),
                (Transition.TRANSITION_ACTIVATE, State.PRIMARY_STATE_ACTIVE, "activate")):
            def reached(goal=goal):
                return self._call(get, GetState.Request()).current_state.id == goal

            reply = self._call(change, ChangeState.Request(transition=Transition(id=transition)),
                               took_effect=reached)
            if reply is not None and not reply.success:
                raise RuntimeError(f"landing_planner refused to {label}: "
                                   f"see {self.procs['landing_planner'].log_path}")
            self.log(f"landing_run: landing_planner {label}d")

    def _supervise(self, node) -> RunResult:
        from rosgraph_msgs.msg import Clock
        from std_srvs.srv import Trigger

        node.create_subscription(Clock, itf.CLOCK, self._on_clock, itf.SENSOR_QOS)
        start = node.create_client(Trigger, itf.START_LANDING_SRV)
        resume = node.create_client(Trigger, itf.SIM_RESUME_SRV)
        started = False
        last_phase, printed = "UNCONFIGURED", 0  # before configure: not a phase of the landing
        deadline = time.monotonic() + self.wall_limit_s
        while True:
            self._spin_batch()
            for hook in self.hooks:
                hook(self, self._sim_t_s)
            # Every new phase, also when one spin batch brought several (START and GPS_APPROACH
            # come 2.5 ms of sim time apart: printing only the newest lost START under load).
            for s in self.states[printed:]:
                if s["phase"] != last_phase:
                    last_phase = s["phase"]
                    self.log(f"t = {s['t']:7.2f} s  {last_phase:15s} attempt {s['attempt']}: {s['reason']}")
            printed = len(self.states)
            dead = self._dead()
            if dead.get("rover_sim") == 0:
                # The world may have ended by itself (finish_after_rest_s) and exited 0: not a
                # death once its last /sim/events (transient local) is in.
                if not (self.events and self.events[-1].get("finished")):
                    self._spin_briefly(1.0)
                if self.events and self.events[-1].get("finished"):
                    del dead["rover_sim"]
            if dead:
                for name, code in dead.items():
                    self.log(f"landing_run: {EXECUTABLES[name]} died (exit code {code}); "
                             f"log: {self.procs[name].log_path}", file=sys.stderr)
                # The simulator's report of the commands that never came: it declares the peer
                # dead after its dead-node limit (or at once when the peer leaves the graph). Up to
                # 10 s more: a loaded machine once took longer than the limit + 2 s to get there
                # (a slow step before the dead peer's), and the run ends here either way.
                end = time.monotonic() + float(self._sim_param("lockstep_timeout_s")) + 10.0
                while (not (self.events and self.events[-1].get("lockstep_timeouts", 0) > 0)
                       and "rover_sim" not in self._dead() and time.monotonic() < end):
                    self._spin_batch()
                self._spin_briefly(0.5)
                return RunResult("node_died", False, died=dead)
            if not started and self.events and self.events[-1].get("paused"):
                # The world stands at start_landing_at_s: start, then let it go on.
                # A started planner publishes its state at once; a resumed world's clock moves on.
                paused_at_s = self._sim_t_s
                reply = self._call(start, Trigger.Request(), took_effect=self._planner_started)
                if reply is not None and not reply.success:
                    raise RuntimeError(f"start_landing refused: {reply.message}")
                started = True
                self.log(f"landing_run: start_landing at t = {self._sim_t_s:.4f} s: "
                         f"{reply.message if reply is not None else '(answer lost; the planner started)'}")
                reply = self._call(resume, Trigger.Request(),
                                   took_effect=lambda t_s=paused_at_s: self._sim_t_s > t_s)
                if reply is not None and not reply.success:
                    raise RuntimeError(f"{itf.SIM_RESUME_SRV} refused: the simulator was not paused")
            final = self.events[-1] if self.events else {}
            if final.get("crash"):
                self.log(f"landing_run: crash: {final['crash']['reason']}", file=sys.stderr)
                return RunResult("failed", False)
            if last_phase == "ABORTED":
                self._spin_briefly(0.5)
                return RunResult("failed", False)
            finished = bool(final.get("finished"))
            if last_phase == "DONE" or (finished and last_phase == "LANDED"):
                # Wait for the world's own end (finish_after_rest_s), then for what is in flight.
                end = min(deadline, time.monotonic() + FINISH_WAIT_WALL_S)
                while not (self.events and self.events[-1].get("finished")) and time.monotonic() < end:
                    self._spin_batch()
                self._spin_briefly(0.5)
                return RunResult("landed", True)
            rested = final.get("touchdown")
            if finished and rested and float(final.get("t_s") or 0.0) < self.scn.time_limit_s - 1e-6:
                self.log(f"landing_run: the vehicle rested on the {rested['surface']} for "
                         f"{FINISH_AFTER_REST_S:g} s of sim time, the planner still in {last_phase} "
                         "(no LANDED): failed", file=sys.stderr)
                return RunResult("failed", False)
            if finished or self._sim_t_s >= self.scn.time_limit_s:
                self.log(f"landing_run: time limit {self.scn.time_limit_s} s (sim) reached", file=sys.stderr)
                return RunResult("time_limit", False)
            if time.monotonic() > deadline:
                self.log(f"landing_run: wall-clock guard {self.wall_limit_s:.0f} s reached", file=sys.stderr)
                return RunResult("time_limit", False)

    def _planner_started(self) -> bool:
        return bool(self.states) and self.states[-1]["phase"] != "IDLE"

    def _sim_overrides(self) -> dict:
        return {**self.scn.overrides()["rover_sim"], **self.extra_overrides.get("rover_sim", {})}

    def _sim_param(self, name: str):
        """A simulator node parameter as this run sets it (its default where the run does not)."""
        from rover_sim.params import NodeParams

        return self._sim_overrides().get(name, getattr(NodeParams(), name))

    def _clock_rate_hz(self) -> float:
        """The simulator's setpoint_rate_hz, or every step (0) where the simulator's own check
        (rover_sim.params.clock_period_steps) refuses it for this run's parameters."""
        from rover_sim.params import build_all

        rate_hz = float(self._sim_param("setpoint_rate_hz"))
        try:
            build_all({**self._sim_overrides(), "clock_rate_hz": rate_hz})
        except ParameterError:
            return 0.0
        return rate_hz

    def _spin_batch(self, max_callbacks: int = 500) -> None:
        """Wait up to 20 ms for work, then run what is ready, until nothing is (the recorder sees
        ~2,000 messages per second of sim time). Stopping at the first empty wait matters: 500
        unconditional spin_once(0) calls a batch made this process the busiest of the run
        (1.4 CPU s per sim s, on a 2-core machine shared with four nodes). The EventsExecutor's
        spin_once runs at most one event (an empty spin_once(0) costs ~70 us): it is called again
        while the last call ran a subscription callback."""
        from rclpy.executors import ShutdownException, TimeoutException

        before = self._node.callbacks_run
        self._executor.spin_once(timeout_sec=0.02)
        if not hasattr(self._executor, "wait_for_ready_callbacks"):  # the EventsExecutor
            for _ in range(max_callbacks):
                if self._node.callbacks_run == before:
                    return
                before = self._node.callbacks_run
                self._executor.spin_once(timeout_sec=0.0)
            return
        for _ in range(max_callbacks):
            try:
                handler, _, _ = self._executor.wait_for_ready_callbacks(timeout_sec=0.0)
            except (TimeoutException, ShutdownException):
                return
            handler()
            if handler.exception() is not None:
                raise handler.exception()

    def _spin_briefly(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._spin_batch()

    def _on_clock(self, msg) -> None:
        self._sim_t_s = msg.clock.sec + msg.clock.nanosec * 1e-9


def parse_args(argv=None):
    p = argparse.ArgumentParser(description="one simulated landing on the moving rover (every node "
                                "in its own process), with a rosbag2 recording and a report")
    d = LandingScenario()
    p.add_argument("--speed", type=float, default=d.rover_speed_mps, help="rover speed (m/s)")
    p.add_argument("--straight", action="store_true", help="one straight leg instead of legs and turns")
    p.add_argument("--no-wind", action="store_true")
    p.add_argument("--wind-speed", type=float, default=d.wind_mean_mps, help="mean wind (m/s)")
    p.add_argument("--wind-direction", type=float, default=d.wind_direction_deg, help="deg, ENU")
    p.add_argument("--noise-scale", type=float, default=d.noise_scale, help="x sensor noise")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--profile", choices=PROFILES, default=d.profile,
                   help="the simulator's sensor profile (rover_sim config/profiles/<profile>.yaml)")
    p.add_argument("--planner-mode", choices=("paper", "improved"), default=d.planner_mode)
    p.add_argument("--controller", choices=("dob", "pid"), default=d.controller)
    p.add_argument("--start", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   default=(d.initial_x_m, d.initial_y_m, d.initial_z_m), help="vehicle start in map (m)")
    p.add_argument("--time-limit", type=float, default=d.time_limit_s, help="sim seconds")
    scenario_mod.add_condition_arguments(p)
    p.add_argument("--occlude", type=float, nargs=2, default=None, metavar=("T0", "SECONDS"),
                   help="hide the beacon from sim time T0 for SECONDS")
    p.add_argument("--no-beacon", action="store_true", help="the camera never sees the beacon")
    p.add_argument("--params-file", type=Path, default=None,
                   help="a parameter overlay on top of config/*.yaml (e.g. tune's output; "
                        "`/**/<node>:` keys)")
    p.add_argument("--out", type=Path, default=Path("out/landing"), help="folder for bag, logs, report")
    p.add_argument("--no-record", action="store_true", help="no bag and no report")
    p.add_argument("--domain-id", type=int, default=None)
    p.add_argument("--namespace", default="/",
                   help="put every node, topic and service of this vehicle under it (e.g. /uav1); "
                        "its /clock becomes <namespace>/clock, so two runs can share --domain-id")
    return p.parse_args(argv)


# LandingScenario's validated fields -> the option that sets them (for the error message)
OPTION_OF = {"rover_speed_mps": "--speed", "noise_scale": "--noise-scale", "profile": "--profile",
             **scenario_mod.CONDITION_OPTIONS}


def scenario_from_args(a) -> LandingScenario:
    return LandingScenario(
        rover_speed_mps=a.speed, straight_only=a.straight, wind=not a.no_wind, wind_mean_mps=a.wind_speed,
        wind_direction_deg=a.wind_direction, noise_scale=a.noise_scale, seed=a.seed,
        initial_x_m=a.start[0], initial_y_m=a.start[1], initial_z_m=a.start[2],
        planner_mode=a.planner_mode, controller=a.controller, time_limit_s=a.time_limit,
        beacon_visible=not a.no_beacon, occlusion_s=tuple(a.occlude or ()), profile=a.profile,
        extra=load_overlay(a.params_file) if a.params_file else {}, **scenario_mod.conditions_from_args(a))


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        scn = scenario_from_args(args)
    except ParameterError as exc:  # a speed or condition out of range
        print(f"landing_run: {OPTION_OF.get(exc.name, exc.name)}: {exc.message}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:  # an unreadable or empty --params-file
        print(f"landing_run: --params-file: {exc}", file=sys.stderr)
        return 2
    try:
        namespace = validate_namespace(args.namespace)
    except ValueError as exc:
        print(f"landing_run: {exc}", file=sys.stderr)
        return 2
    run = LandingRun(scn, args.out, record=not args.no_record, domain_id=args.domain_id, namespace=namespace)
    wind = f"{scn.wind_mean_mps} m/s" if scn.wind else "off"
    print(f"landing_run: rover {scn.rover_speed_mps} m/s, wind {wind}, planner {scn.planner_mode}, "
          f"controller {scn.controller}, seed {scn.seed}, {scn.profile} profile, ROS domain {run.domain_id}")
    try:
        run.out.mkdir(parents=True, exist_ok=True)
        probe = run.out / ".landing_run_write_test"
        probe.write_text("")  # fail here, before any node starts, if the folder is not writable
        probe.unlink()
    except OSError as exc:
        print(f"landing_run: cannot write the outputs to {run.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    result = run.run()
    row = result.row
    if row.get("planar_error_m") is not None:
        print(f"landing: {'SUCCESS' if result.success else 'FAILED'} on the {row['surface']}, "
              f"planar error {100 * row['planar_error_m']:.1f} cm "
              f"(x {100 * row['x_error_m']:.1f} cm, y {100 * row['y_error_m']:.1f} cm in platform axes), "
              f"{row['time_to_land_s'] or float('nan'):.1f} s from descent start to touchdown"
              + ("" if row.get("touchdown_speed_mps") is None else
                 f", first contact at {row['touchdown_speed_mps']:.2f} m/s "
                 f"({row.get('contacts', 0)} contacts)"))
    else:
        print(f"landing: FAILED ({result.outcome}); no touchdown")
    effort = row.get("effort") or {}
    if effort.get("u1_hf_rms_n") is not None:
        print(f"commands: u1 {effort['u1_hf_rms_n']:.2f} N RMS above 5 Hz, attitude setpoint largest step "
              f"{effort['att_sp_max_step_deg']:.1f} deg per 10 ms, "
              f"peak tilt {effort['peak_tilt_deg']:.1f} deg "
              f"(report: landing_table.md)")
    if result.died:
        print(f"nodes that died: {result.died}")
    if any(result.lockstep_timeouts.values()):
        print(f"simulator lockstep timeouts (commands that never came): {result.lockstep_timeouts}")
    if result.lockstep_resends:
        print(f"simulator lockstep resends (a barrier's inputs unanswered for lockstep_resend_s, published "
              f"again; the peers take them as repeats): {result.lockstep_resends}")
    print(f"sim time {result.sim_time_s:.1f} s in {result.wall_time_s:.1f} s wall")
    if result.bag:
        print(f"bag: {result.bag}  (ros2 bag info {result.bag}; Foxglove opens it)")
        if result.bag_error:
            print(f"bag: {result.bag_error}; no report", file=sys.stderr)
        else:
            print(f"report: {result.report_dir}/  (landing_table.md, fig12-16 PNGs)")
    print(f"logs: {args.out / 'logs'}")
    return 0 if result.success else 1


if __name__ == "__main__":
    sys.exit(main())
