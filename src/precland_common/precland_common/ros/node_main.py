"""The start-up and shut-down tail every node's main() shares (Jazzy: rclpy.init() returns None)."""

from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from precland_common.core.validation import ParameterError

EXIT_BAD_PARAMETERS = 2  # a node that refuses its parameters exits with this code


def spin_until_shutdown(node) -> int:
    """Spin ``node`` until Ctrl-C or an external shutdown, then clean up; returns 0."""
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_node(make_node: Callable, name: str, args=None,
             spin: Callable[[object], int] = spin_until_shutdown,
             startup_errors: dict | None = None) -> int:
    """``rclpy.init``, build the node, ``spin(node)``; a refused start-up is logged and exits non-zero.

    A ParameterError (it names the parameter) exits with EXIT_BAD_PARAMETERS; ``startup_errors``
    maps further exception types to (exit code, message prefix), e.g. a MAVLink link that
    cannot be opened.
    """
    rclpy.init(args=args)
    refusals = {ParameterError: (EXIT_BAD_PARAMETERS, "refusing to start")}
    refusals.update(startup_errors or {})
    try:
        node = make_node()
    except tuple(refusals) as exc:
        code, prefix = next(v for t, v in refusals.items() if isinstance(exc, t))
        rclpy.logging.get_logger(name).fatal(f"{prefix}: {exc}")
        rclpy.try_shutdown()
        return code
    return spin(node)
