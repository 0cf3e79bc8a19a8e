"""The shared defences: envelope, future stamps, rejection log, guarded callbacks, parameter files, fuzz."""

import math

import numpy as np
import pytest
from precland_common.core.envelope import Envelope
from precland_common.core.stamps import FUTURE_TOLERANCE_S, age_violation
from precland_common.core.validation import ParameterError
from precland_common.ros.guard import RejectionLog, guarded, guarded_async_service, guarded_service, log_at
from precland_common.ros.node_main import params_file_problems
from precland_common.testing.fuzz import all_finite_numbers, mutate


def test_the_envelope_refuses_what_no_vehicle_can_be():
    env = Envelope()
    ok = env.state_violation([1.0, 2.0, 3.0], [5.0, 0.0, -1.0], [0.1, 0.2, 0.3])
    assert ok is None
    assert "position" in env.state_violation([1e30, 0, 0], [0, 0, 0], [0, 0, 0])
    assert "speed" in env.state_violation([0, 0, 0], [0, 0, 1e308], [0, 0, 0])
    assert "body rates" in env.state_violation([0, 0, 0], [0, 0, 0], [1e308, 0, 0])
    assert env.altitude_violation(2.0) is None and "altitude" in env.altitude_violation(1e6)
    assert env.target_violation([1.0, 0.5, -2.0], [0.5, 0, 0]) is None
    assert "away" in env.target_violation([1e39, 0, 0], [0, 0, 0])
    with pytest.raises(ParameterError, match="min_altitude_m"):
        Envelope(min_altitude_m=10.0, max_altitude_m=5.0)


def test_age_violation_says_stale_future_or_nothing():
    assert age_violation(10.0, 10.05, 0.1) is None
    assert age_violation(10.0, 10.2, 0.1) == "stale"
    assert age_violation(10.0 + FUTURE_TOLERANCE_S + 0.01, 10.0, 0.1) == "future"
    assert age_violation(10.0 + FUTURE_TOLERANCE_S - 0.01, 10.0, 0.1) is None  # a clock a little behind
    assert age_violation(3610.0, 10.0, math.inf) == "future"


class _Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(("warn", text))

    def error(self, text):
        self.lines.append(("error", text))


def test_the_first_of_each_reason_is_logged_at_once_then_a_summary_at_most_every_period():
    logger, now = _Logger(), [0.0]
    log = RejectionLog(logger, summary_period_s=5.0, clock=lambda: now[0])
    for _ in range(100):
        log.reject("odom_nonfinite")
    log.reject("odom_frame")  # a rare reason behind a frequent one: still logged at once
    assert [t for t in logger.lines if "first of its kind" in t[1]] == [
        ("warn", logger.lines[0][1]), ("warn", logger.lines[1][1])]
    assert "odom_frame" in logger.lines[1][1] and len(logger.lines) == 2
    now[0] = 6.0
    log.reject("odom_nonfinite")
    assert len(logger.lines) == 3 and "'odom_nonfinite': 101" in logger.lines[2][1]
    assert log.as_dict() == {"odom_frame": 1, "odom_nonfinite": 101}


def test_warnings_and_errors_go_through_a_real_rclpy_logger():
    """rclpy raises ValueError when one logging call site changes severity: a warning then an
    error (first-of-kind and summary lines alike) must both be logged, nothing raised."""
    from rclpy.logging import get_logger

    t = [0.0]
    log = RejectionLog(get_logger("test_rejection_log_severities"), 5.0, clock=lambda: t[0])
    log.reject("stale", "a warning")
    log.reject("callback_error", "an error", error=True)
    t[0] = 10.0
    log.reject("stale", "a warning summary")
    t[0] = 20.0
    log.reject("callback_error", "an error summary", error=True)
    assert log.as_dict() == {"callback_error": 2, "stale": 2}


def test_log_at_takes_any_severity_in_any_order_on_a_real_rclpy_logger():
    from rclpy.logging import get_logger

    logger = get_logger("test_log_at_severities")
    for level in (20, 40, 30, 10, 40, 20, 50):
        log_at(logger, level, f"level {level}")  # one line at two severities would raise ValueError


class _Levels:
    def __init__(self):
        self.calls = []

    def __getattr__(self, name):
        return lambda text: self.calls.append((name, text))


def test_log_at_maps_python_levels_to_the_logger_methods():
    logger = _Levels()
    for level in (50, 40, 30, 20, 10, 0):
        log_at(logger, level, str(level))
    assert [name for name, _ in logger.calls] == ["error", "error", "warning", "info", "debug", "debug"]


def test_a_guarded_callback_counts_instead_of_raising_and_a_service_still_answers():
    log = RejectionLog(_Logger())

    def boom(_msg):
        raise OverflowError("float too large to pack")

    assert guarded(boom, log, "target")(object()) is None
    assert log.counts["target_error"] == 1

    class Response:
        success, message = True, ""

    def handler(_req, res):
        raise RuntimeError("Transition is not registered")

    res = guarded_service(handler, log, "change_state")(None, Response())
    assert res.success is False and "Transition is not registered" in res.message

    async def awaiting(_req, res):  # a coroutine handler (the bridge's, awaiting the FCU)
        raise TimeoutError("no COMMAND_ACK")

    import asyncio

    res = asyncio.run(guarded_async_service(awaiting, log, "arm")(None, Response()))
    assert res.success is False and "no COMMAND_ACK" in res.message and log.counts["arm_error"] == 1


def _section_file(tmp_path, key: str, body: str = "a: 1"):
    """A parameter file with one section ``key`` holding ``body``."""
    path = tmp_path / f"{key.replace('/', '_').replace('*', 'w')}.yaml"
    path.write_text(f"{key}:\n  ros__parameters:\n    {body}\n")
    return path


def test_parameter_files_are_checked_before_the_node_starts(tmp_path):
    good = _section_file(tmp_path, "node")
    wild = _section_file(tmp_path, "/**", "use_sim_time: true")
    other = _section_file(tmp_path, "someone_else")
    bad = tmp_path / "bad.yaml"
    bad.write_text("node: [\n")
    argv = ["exe", "--ros-args", "--params-file"]
    assert params_file_problems([*argv, str(good)], "node") == []
    assert params_file_problems([*argv, str(wild)], "node") == []
    assert "has no section for node 'node'" in params_file_problems([*argv, str(other)], "node")[0]
    assert "not valid YAML" in params_file_problems([*argv, str(bad)], "node")[0]
    assert "cannot read" in params_file_problems([*argv, str(tmp_path / "nope.yaml")], "node")[0]
    assert params_file_problems(["exe", "--params-file", str(bad)], "node") == []  # not a ROS argument


def test_mutate_makes_every_kind_of_hostile_message_reproducibly():
    from nav_msgs.msg import Odometry

    good = Odometry()
    good.header.frame_id, good.child_frame_id = "map", "base_link"
    good.pose.pose.orientation.w = 1.0
    first = [mutate(good, np.random.default_rng(5))[1] for _ in range(1)]
    again = [mutate(good, np.random.default_rng(5))[1] for _ in range(1)]
    assert first == again  # seeded
    rng = np.random.default_rng(1)
    kinds = {kind: mutate(good, rng, kind)[1] for kind in ("number", "quaternion", "stamp", "frame")}
    assert all(text != "unchanged" for text in kinds.values()), kinds
    hostile, _ = mutate(good, np.random.default_rng(2), "quaternion")
    q = hostile.pose.pose.orientation
    assert abs(math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2) - 1.0) > 1e-3
    assert good.pose.pose.orientation.w == 1.0  # the good message is untouched
    nan_msg = Odometry()
    nan_msg.twist.twist.linear.x = math.nan
    assert all_finite_numbers(good) and not all_finite_numbers(nan_msg)


def test_a_bare_node_key_in_a_namespace_is_refused_with_the_key_that_works(tmp_path):
    """rclpy applies 'node:' only to /node: under -r __ns:=/uav1 the file would be ignored
    silently; '/**/node:' applies in any namespace."""
    bare = _section_file(tmp_path, "node")
    anywhere = _section_file(tmp_path, "/**/node")
    mine = _section_file(tmp_path, "/uav1/node")
    argv = ["exe", "--ros-args", "-r", "__ns:=/uav1", "--params-file"]
    problem = params_file_problems([*argv, str(bare)], "node")
    assert len(problem) == 1 and "use '/**/node:'" in problem[0] and "'/uav1'" in problem[0]
    assert params_file_problems([*argv, str(anywhere)], "node") == []
    assert params_file_problems([*argv, str(mine)], "node") == []
    assert params_file_problems(["exe", "--ros-args", "--params-file", str(anywhere)], "node") == []
    root = params_file_problems(["exe", "--ros-args", "--params-file", str(mine)], "node")
    assert "has no section" in root[0]


def test_the_in_process_reader_applies_the_sections_rclpy_applies(tmp_path):
    from precland_common.core.params import load_params_file, node_section_keys

    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    a: 1\n    b: 1\n/**/node:\n  ros__parameters:\n    b: 2\n")
    assert load_params_file(path, "node") == {"a": 1, "b": 2}
    data = {"/**": {}, "/**/node": {}, "node": {}, "/uav1/node": {}}
    assert node_section_keys(data, "node") == ["/**", "/**/node", "node"]
    assert node_section_keys(data, "node", "/uav1") == ["/**", "/**/node", "/uav1/node"]
