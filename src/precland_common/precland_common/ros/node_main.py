"""The start-up and shut-down tail every node's main() shares (Jazzy: rclpy.init() returns None)."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from precland_common.core.params import node_section_keys
from precland_common.core.validation import ParameterError

EXIT_BAD_PARAMETERS = 2  # a node that refuses its parameters exits with this code


EXECUTOR_ENV = "PRECLAND_EXECUTOR"  # 'events' (default) or 'single': rclpy's SingleThreadedExecutor


def make_executor(context=None, node=None):
    """The executor every node and the start script spin: rclpy's EventsExecutor where it can.

    rclpy's SingleThreadedExecutor rebuilds a wait set over all of a node's entities in Python
    for every callback: ~960 us of CPU per Odometry here (bench/executor_overhead.py), against
    ~225 us for the C++ EventsExecutor (rclpy >= 7.1, Jazzy; ``rclpy.experimental``). The
    controller alone takes ~900 messages per simulated second. ``PRECLAND_EXECUTOR=single``
    selects the SingleThreadedExecutor; it is also the fallback where EventsExecutor is missing
    and for a ``node`` with guard conditions (the bridge's MAVLink reader wakes it with one),
    which the EventsExecutor refuses ("Guard conditions not supported", rclpy 7.1.6).
    """
    import os

    from rclpy.executors import SingleThreadedExecutor

    choice = os.environ.get(EXECUTOR_ENV, "events")
    if choice not in ("events", "single"):
        raise ValueError(f"{EXECUTOR_ENV} must be 'events' or 'single', got {choice!r}")
    if choice == "events" and not (node is not None and list(node.guards)):
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin_until_shutdown(node) -> int:
    """Spin ``node`` until SIGINT/SIGTERM (:data:`STOP_REQUESTED`), then tear down; returns 0.

    The order matters: the executor lets go of the node's entities while the context is alive,
    then the node goes, then the context. rclpy's own signal handlers shut the context down from
    their thread at any moment, also while the EventsExecutor is registering its C++ callbacks
    on the entities (add_node); its shutdown then failed part-way and its destructor aborted the
    process ("Destroying callback manager with callbacks remaining", exit -6, seen in CI).
    """
    executor = make_executor(node=node)
    try:
        executor.add_node(node)
        # A bounded wait: the EventsExecutor's spin_once() without a timeout (rclpy.spin's
        # call) never returns and burns a core when the node has a timer (rclpy 7.1.6).
        while executor.context.ok() and not STOP_REQUESTED.is_set():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:  # another owner of the context shut it down
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def params_file_problems(argv: list[str], node_name: str) -> list[str]:
    """What is wrong with the ``--params-file`` files of a command line, for node ``node_name``.

    rclpy would give a traceback for a missing or malformed file and would silently ignore a
    file with no section for this node (the node would fly on its defaults).
    """
    import yaml

    problems = []
    in_ros_args = False
    files = []
    namespace = "/"
    for i, arg in enumerate(argv):
        nxt = argv[i + 1] if i + 1 < len(argv) else ""
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg == "--params-file":
            files.append(nxt)
        elif in_ros_args and arg in ("-r", "--remap") and nxt.startswith("__ns:="):
            namespace = nxt[len("__ns:="):]
    for path in files:
        try:
            with open(path) as f:
                data = yaml.safe_load(f)
        except OSError as exc:
            problems.append(f"cannot read the parameter file '{path}': {exc.strerror or exc}")
            continue
        except yaml.YAMLError as exc:
            problems.append(f"the parameter file '{path}' is not valid YAML: {str(exc).splitlines()[0]}")
            continue
        sections = list(data) if isinstance(data, dict) else []
        mine = node_section_keys(data, node_name, namespace)
        if not mine:
            hint = (f"; a '{node_name}:' key applies only in the root namespace, this node is in "
                    f"'{namespace}': use '/**/{node_name}:'" if node_name in sections else "")
            problems.append(f"the parameter file '{path}' has no section for node '{node_name}' "
                            f"(it has {sections or 'none'}): its values would be ignored{hint}")
        elif not all(isinstance(data[k], dict) and "ros__parameters" in data[k] for k in mine):
            problems.append(f"the parameter file '{path}': section '{mine[0]}' has no 'ros__parameters:'")
    return problems


STOP_REQUESTED = threading.Event()  # set by SIGINT/SIGTERM; each node's loop looks at it


def _request_stop(signum, frame) -> None:
    STOP_REQUESTED.set()


def run_node(make_node: Callable, name: str, args=None,
             spin: Callable[[object], int] = spin_until_shutdown,
             startup_errors: dict | None = None) -> int:
    """``rclpy.init``, build the node, ``spin(node)``; a refused start-up is logged and exits non-zero.

    A ParameterError (it names the parameter) or a parameter file that is missing, malformed
    or for another node exits with EXIT_BAD_PARAMETERS and one clear line; ``startup_errors``
    maps further exception types to (exit code, message prefix), e.g. a MAVLink link that
    cannot be opened.

    Signals: SIGINT and SIGTERM only set :data:`STOP_REQUESTED` (the handlers are installed even
    when the process inherited SIGINT ignored, as one started with ``&`` from a script does);
    ``spin`` looks at it between callbacks (or, the lockstep simulator, between steps) and shuts
    the context down itself after its last publish. rclpy's handlers would shut the context
    down under a running loop: a publish on a dead context raises, a half-registered executor
    aborts. A signal while the node is being built stops it as soon as it spins.
    """

    problems = params_file_problems(list(sys.argv if args is None else args), name)
    if problems:
        for problem in problems:
            print(f"[FATAL] [{name}]: refusing to start: {problem}", file=sys.stderr, flush=True)
        return EXIT_BAD_PARAMETERS
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _request_stop)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    refusals = {ParameterError: (EXIT_BAD_PARAMETERS, "refusing to start")}
    refusals.update(startup_errors or {})
    try:
        node = make_node()
    except tuple(refusals) as exc:
        code, prefix = next(v for t, v in refusals.items() if isinstance(exc, t))
        rclpy.logging.get_logger(name).fatal(f"{prefix}: {exc}")
        rclpy.try_shutdown()
        return code
    try:
        return spin(node)
    finally:
        # Done. A stop signal from here on (the start script stopping the group while this
        # process exits on its own, e.g. the simulator after its run) must not kill the teardown:
        # Python restores the default handlers while it finalizes, and the exit code was -2.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
