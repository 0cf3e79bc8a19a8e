"""/diagnostics for every node: HealthItems -> diagnostic_msgs/DiagnosticArray.

Each status is named ``'<node>: <item>'`` with the node's fully qualified name without the
leading slash (``mavros_bridge: link`` in the root namespace, ``uav1/mavros_bridge: link``
under /uav1), so the diagnostics of two vehicles on one domain can be told apart.
:class:`Diagnostics` owns the publisher (``DIAGNOSTICS``, ``DIAGNOSTICS_QOS``), logs a change
of an item's level with its sentence and, with :meth:`Diagnostics.every_second`, publishes at
1 Hz on the node's clock (sim time under use_sim_time: the timer then fires as /clock
advances). A node with its own main loop (the lockstep simulator) calls
:meth:`Diagnostics.publish` itself. :func:`subscribe`, :func:`find_status` and
:func:`status_values` read them back (tests, tools).
"""

from __future__ import annotations

from collections.abc import Callable

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from precland_common.core.health import ERROR, OK, WARN, HealthItem
from precland_common.ros.guard import RejectionLog, guarded, log_at
from precland_common.ros.interfaces import DIAGNOSTICS, DIAGNOSTICS_QOS

LOG_LEVELS = {OK: 20, WARN: 30, ERROR: 40}  # item level -> Python logging level of its change


def value_text(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return "" if value is None else str(value)


def diagnostic_array(items: list[HealthItem], stamp: Time, node_name: str,
                     hardware_id: str = "") -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray, one status per item, named '<node_name>: <item>'."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    for item in items:
        status = DiagnosticStatus(level=bytes([item.level]), name=f"{node_name}: {item.name}",
                                  message=item.message, hardware_id=hardware_id)
        status.values = [KeyValue(key=str(k), value=value_text(v)) for k, v in item.values.items()]
        msg.status.append(status)
    return msg


class Diagnostics:
    """One node's /diagnostics publisher; ``hardware_id`` is a string or a function giving one."""

    def __init__(self, node, hardware_id: str | Callable[[], str] = ""):
        self._node = node
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self.name = node.get_fully_qualified_name().lstrip("/")
        self._hardware_id = hardware_id
        self._levels: dict[str, int] = {}

    def publish(self, items: list[HealthItem], stamp: Time) -> None:
        logger = self._node.get_logger()
        for item in items:
            if self._levels.get(item.name, OK) != item.level:
                log_at(logger, LOG_LEVELS.get(item.level, 40), f"{item.name}: {item.message}")
            self._levels[item.name] = item.level
        hardware_id = self._hardware_id() if callable(self._hardware_id) else self._hardware_id
        self._pub.publish(diagnostic_array(items, stamp, self.name, hardware_id))

    def every_second(self, health: Callable[[], list[HealthItem]], log: RejectionLog, clock=None):
        """A 1 Hz timer (the node's clock unless ``clock``) publishing ``health()``, stamped with the
        node's clock; an exception is counted as 'diagnostics_error' in ``log``."""
        def tick() -> None:
            self.publish(health(), self._node.get_clock().now().to_msg())

        return self._node.create_timer(1.0, guarded(tick, log, "diagnostics"), clock=clock)


# --- reading /diagnostics (tests, tools) ---------------------------------------------------------
def subscribe(node, received: list):
    """Append every DiagnosticArray on ``DIAGNOSTICS`` to ``received``; returns the subscription."""
    return node.create_subscription(DiagnosticArray, DIAGNOSTICS, received.append, DIAGNOSTICS_QOS)


def find_status(arrays: list[DiagnosticArray], name: str) -> DiagnosticStatus | None:
    """The newest status named ``name`` ('<node>: <item>') in ``arrays``, None before one."""
    for array in reversed(arrays):
        for status in array.status:
            if status.name == name:
                return status
    return None


def status_level(status: DiagnosticStatus) -> int:
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


def status_values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}
