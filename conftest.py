"""Fixtures shared by every package's tests and the integration tests in test/.

Isolation: each test that touches ROS gets its own ROS_DOMAIN_ID, leased from
precland_common.ros.domains (a lock file per id, shared with the start script
and the benchmarks, so concurrent runs on one machine never share a domain;
never 0) and discovery stays on localhost, so tests never see each other's
nodes, nor nodes of another test run on the same machine. In-process
nodes use a private rclpy Context; nodes in other processes get the same
domain through their environment.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest


@pytest.fixture
def ros_domain_lease():
    from precland_common.ros.domains import lease_domain

    with lease_domain() as lease:
        yield lease


@pytest.fixture
def ros_domain_id(ros_domain_lease) -> int:
    return ros_domain_lease.domain_id


@pytest.fixture
def ros_env(ros_domain_id) -> dict:
    """Environment for node processes of this test."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    return env


@pytest.fixture
def rclpy_context(ros_domain_id):
    """A private, initialised rclpy Context on this test's domain."""
    import rclpy

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(rclpy_context):
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=rclpy_context)
    try:
        yield ex
    finally:
        ex.shutdown()


def spin_until(executor, predicate, timeout_s: float, step_s: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or the deadline passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step_s)
    return bool(predicate())


@pytest.fixture
def spin():
    return spin_until


@pytest.fixture
def start_node(ros_env, ros_domain_lease, tmp_path: Path):
    """Factory: start_node(package, executable, *args) -> NodeProcess, stopped at teardown."""
    from precland_common.ros.processes import NodeProcess

    started = []

    def _start(package: str, executable: str, *args: str, env_extra: dict | None = None,
               sigint_ignored: bool = False):
        env = dict(ros_env)
        env.update(env_extra or {})
        log = tmp_path / f"{executable}-{len(started)}.log"
        proc = NodeProcess(package, executable, args=list(args), env=env, log_path=log,
                           sigint_ignored=sigint_ignored, pass_fds=ros_domain_lease.fds)
        started.append(proc)
        return proc

    yield _start
    for proc in started:
        proc.stop()


class ParamClient:
    """What `ros2 param set/get` do, for one node: its set_parameters and get_parameters services."""

    def __init__(self, rclpy_context, executor, spin, node_name):
        import rclpy
        from rcl_interfaces.srv import GetParameters, SetParameters

        self.node = rclpy.create_node(f"param_client_{node_name.replace('/', '_')}", context=rclpy_context)
        executor.add_node(self.node)
        self.executor, self.spin = executor, spin
        self.set_client = self.node.create_client(SetParameters, f"/{node_name}/set_parameters")
        self.get_client = self.node.create_client(GetParameters, f"/{node_name}/get_parameters")

    def call(self, client, request):
        # Parameter gets and sets may be sent twice: resent when DDS loses an answer.
        from precland_common.ros.services import call_service

        return call_service(client, request, lambda done, t_s: self.spin(self.executor, done, t_s))

    def set(self, name: str, value: str):
        """``ros2 param set NODE name value``: (successful, reason)."""
        from rcl_interfaces.msg import Parameter as ParameterMsg
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import get_parameter_value

        msg = ParameterMsg(name=name, value=get_parameter_value(value))
        result = self.call(self.set_client, SetParameters.Request(parameters=[msg])).results[0]
        return result.successful, result.reason

    def get(self, name: str):
        from rcl_interfaces.srv import GetParameters

        return self.call(self.get_client, GetParameters.Request(names=[name])).values[0]


@pytest.fixture
def param_client(rclpy_context, executor):
    """Factory: param_client(node_name) -> ParamClient on this test's domain."""
    return lambda node_name: ParamClient(rclpy_context, executor, spin_until, node_name)


def workspace_root() -> Path:
    return Path(__file__).resolve().parent


@pytest.fixture
def repo_root() -> Path:
    return workspace_root()
