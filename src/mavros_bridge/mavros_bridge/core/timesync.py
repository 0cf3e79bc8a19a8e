"""FCU boot time <-> ROS time.

MAVLink telemetry carries the FCU's time since boot (``time_boot_ms``, or
``time_usec`` on HIGHRES_IMU; some links put UNIX time there). We map it to ROS
time with an offset ``t_ros = t_fcu + offset``, estimated from the arrival
time of each message: ``offset_sample = t_arrival_ros - t_fcu`` is the true
offset plus the (non-negative) transport and scheduling delay, so the
smallest sample is the best estimate. To follow a slow relative drift of the
two clocks the estimate may rise by at most ``drift_allowance`` seconds per
second (a lower envelope); a sample below it pulls it down at once.

A jump of the FCU time backwards by more than ``reboot_threshold_s`` means the
FCU rebooted: the estimator restarts. No TIMESYNC handshake is used (see the
README): the one-way minimum is within the link latency of the truth, a
millisecond or two on a serial or loopback link.
"""

from __future__ import annotations

import math

# time_usec beyond this (~1 year since boot) is UNIX time, not time since boot.
EPOCH_THRESHOLD_S = 365.0 * 86400.0


class OffsetEstimator:
    """Lower-envelope offset between one FCU time base and ROS time."""

    def __init__(self, drift_allowance: float = 1e-4, reboot_threshold_s: float = 1.0):
        self._drift = drift_allowance
        self._reboot_s = reboot_threshold_s
        self.offset_s: float | None = None
        self._last_fcu_s: float | None = None
        self._last_arrival_s: float | None = None
        self.resets = 0

    def update(self, t_fcu_s: float, t_arrival_ros_s: float) -> float:
        """Feed one message's FCU time and ROS arrival time; returns the offset."""
        if not (math.isfinite(t_fcu_s) and math.isfinite(t_arrival_ros_s)):
            raise ValueError("non-finite time")
        if self._last_fcu_s is not None and t_fcu_s < self._last_fcu_s - self._reboot_s:
            self.offset_s = None
            self.resets += 1
        sample = t_arrival_ros_s - t_fcu_s
        if self.offset_s is None:
            self.offset_s = sample
        else:
            elapsed = max(0.0, t_arrival_ros_s - self._last_arrival_s)
            self.offset_s = min(sample, self.offset_s + self._drift * elapsed)
        self._last_fcu_s = t_fcu_s
        self._last_arrival_s = t_arrival_ros_s
        return self.offset_s


class FcuClock:
    """Converts FCU timestamps of both time bases (since boot, UNIX) to ROS time."""

    def __init__(self, drift_allowance: float = 1e-4):
        self._boot = OffsetEstimator(drift_allowance)
        self._epoch = OffsetEstimator(drift_allowance)

    def _estimator(self, t_fcu_s: float) -> OffsetEstimator:
        return self._epoch if t_fcu_s > EPOCH_THRESHOLD_S else self._boot

    def to_ros(self, t_fcu_s: float, t_arrival_ros_s: float) -> float:
        """ROS time of an FCU timestamp, updating the offset with this arrival."""
        est = self._estimator(t_fcu_s)
        return t_fcu_s + est.update(t_fcu_s, t_arrival_ros_s)

    def boot_time_of(self, t_ros_s: float) -> float | None:
        """FCU time since boot of a ROS time (None before the first boot-time message)."""
        offset = self._boot.offset_s
        return None if offset is None else t_ros_s - offset

    @property
    def boot_offset_s(self) -> float | None:
        return self._boot.offset_s
