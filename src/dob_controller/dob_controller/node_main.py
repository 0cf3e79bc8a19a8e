"""The Jazzy spin-and-shut-down tail every node's main() shares."""

import rclpy
from rclpy.executors import ExternalShutdownException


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
