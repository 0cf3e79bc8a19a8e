"""FCU boot time <-> ROS time.

MAVLink telemetry carries the FCU's time since boot (``time_boot_ms``, or
``time_usec`` on HIGHRES_IMU; some links put UNIX time there). We map it to ROS
time with an offset ``t_ros = t_fcu + offset``, estimated from the arrival
time of each message: ``offset_sample = t_arrival_ros - t_fcu`` is the true
offset plus the (non-negative) transport and scheduling delay, so the
smallest sample is the best estimate. To follow a slow relative drift of the
two clocks the estimate may rise by at most ``drift_allowance`` seconds per
second (a lower envelope).

One sample must not be able to poison it (issue 16: one message stamped 0.9 s
ahead pulled the envelope down 0.9 s, and at 1e-4 s/s it took hours to rise
back). With ``r = sample - estimate``:

* ``-outlier_s <= r <= max_delay_s``: a normal sample; it pulls the estimate
  down by at most ``outlier_s`` (the bound on what one sample can do).
* ``r < -outlier_s`` (FCU time further ahead than any delay explains) or
  ``r > max_delay_s`` (older than any plausible delay): an outlier. It does
  not change the estimate and its message must not be stamped: the caller
  drops it.
* Every ``confirm_s`` the window's samples (outliers included) vote: the
  densest cluster (samples within ``outlier_s``: one clock seen through
  different delays) is the FCU clock if it is a clear winner (at least
  ``confirm_samples``, more than twice the next cluster). If the estimate
  disagrees with it (the
  cluster's least-delayed samples, its 5 % quantile but at least the
  ``confirm_samples``-th lowest, are more than ``outlier_s`` below, or more
  than ``rise_threshold_s`` above), the estimate becomes that value
  (``corrections`` + 1). This follows a genuine FCU clock step (reboot, clock
  correction) within one to two windows, and undoes what hostile samples did
  (held the estimate low, or were the first sample); interleaved hostile times
  are a minority or spread out, so they never win.
* There is no estimate before the first vote has found a clear winner (about
  ``confirm_s`` after the first message): until then every sample is refused
  (``update`` returns False, ``offset_s`` is None), so neither the first
  message nor an attack from the start can set the offset.

No TIMESYNC handshake is used (see the README): the one-way minimum is within
the link latency of the truth, a millisecond or two on a serial or loopback
link.
"""

from __future__ import annotations

import math

# time_usec beyond this (~1 year since boot) is UNIX time, not time since boot.
EPOCH_THRESHOLD_S = 365.0 * 86400.0
MAX_DELAY_S = 1.0  # a message this much older than the estimate says is not a delay but a clock step
MAX_WINDOW_SAMPLES = 5000  # a vote is held early when a window fills up (a flood)


def densest_cluster(samples: list[float], width: float) -> list[float]:
    """The samples (sorted) of the interval of ``width`` that holds the most of them."""
    values = sorted(samples)
    best_i, best_j, j = 0, 0, 0  # values[best_i:best_j]
    for i, lo in enumerate(values):
        while j < len(values) and values[j] - lo <= width:
            j += 1
        if j - i > best_j - best_i:
            best_i, best_j = i, j
    return values[best_i:best_j]


class OffsetEstimator:
    """Lower-envelope offset between one FCU time base and ROS time, robust to outliers."""

    def __init__(self, drift_allowance: float = 1e-4, outlier_s: float = 0.05, confirm_s: float = 1.0,
                 confirm_samples: int = 5, max_delay_s: float = MAX_DELAY_S,
                 rise_threshold_s: float = 0.005):
        self._drift = drift_allowance
        self._outlier_s = outlier_s
        self._confirm_s = confirm_s
        self._confirm_n = confirm_samples
        self._max_delay_s = max_delay_s
        self._rise_s = rise_threshold_s
        self.offset_s: float | None = None
        self._last_arrival_s = -math.inf
        self._window_start_s = -math.inf
        self._window: list[float] = []
        self.outliers = 0  # refused samples once the estimate exists
        self.corrections = 0

    def update(self, t_fcu_s: float, t_arrival_ros_s: float) -> bool:
        """Feed one message's FCU time and ROS arrival time.

        Returns True if the sample agrees with the (possibly corrected) estimate, so the
        message may be stamped ``t_fcu_s + offset_s``; False for an outlier (drop the message).
        """
        if not (math.isfinite(t_fcu_s) and math.isfinite(t_arrival_ros_s)):
            self.outliers += 1
            return False
        sample = t_arrival_ros_s - t_fcu_s
        if not self._window:
            self._window_start_s = t_arrival_ros_s
        if self.offset_s is not None:
            self.offset_s += self._drift * max(0.0, t_arrival_ros_s - self._last_arrival_s)
        self._last_arrival_s = max(self._last_arrival_s, t_arrival_ros_s)
        self._window.append(sample)
        window_done = t_arrival_ros_s - self._window_start_s >= self._confirm_s
        if window_done or len(self._window) >= MAX_WINDOW_SAMPLES:
            self._vote(t_arrival_ros_s)
        if self.offset_s is None:
            return False  # the FCU clock is not confirmed yet
        r = sample - self.offset_s
        if r < -self._outlier_s or r > self._max_delay_s:
            self.outliers += 1
            return False
        self.offset_s = min(sample, self.offset_s)
        return True

    def _vote(self, t_arrival_s: float) -> None:
        width = self._outlier_s
        cluster = densest_cluster(self._window, width)
        rest = [v for v in self._window if v < cluster[0] - width or v > cluster[-1] + width]
        runner_up = len(densest_cluster(rest, width))
        if len(cluster) >= self._confirm_n and len(cluster) > 2 * runner_up:
            # Its least-delayed samples, but never one alone: the k-th lowest (5 %, at least
            # confirm_samples), so a few hostile samples just ahead of the cluster cannot set it.
            k = max(self._confirm_n, math.ceil(0.05 * len(cluster)))
            lowest = cluster[k - 1]
            if self.offset_s is None:
                self.offset_s = lowest  # the first estimate
            elif not -self._outlier_s <= lowest - self.offset_s <= self._rise_s:
                self.offset_s = lowest  # the majority's clock: a step, or the estimate was poisoned
                self.corrections += 1
        self._window = []
        self._window_start_s = t_arrival_s


class FcuClock:
    """Converts FCU timestamps of both time bases (since boot, UNIX) to ROS time."""

    def __init__(self, drift_allowance: float = 1e-4, outlier_s: float = 0.05, confirm_s: float = 1.0):
        self._boot = OffsetEstimator(drift_allowance, outlier_s, confirm_s)
        self._epoch = OffsetEstimator(drift_allowance, outlier_s, confirm_s)

    def _estimator(self, t_fcu_s: float) -> OffsetEstimator:
        return self._epoch if t_fcu_s > EPOCH_THRESHOLD_S else self._boot

    def observe(self, t_fcu_s: float, t_arrival_ros_s: float) -> bool:
        """Feed a message's FCU time and arrival; False: do not use the message (an outlier, or
        its time base is not confirmed yet: :meth:`confirmed`)."""
        return self._estimator(t_fcu_s).update(t_fcu_s, t_arrival_ros_s)

    def confirmed(self, t_fcu_s: float) -> bool:
        """Whether the time base of ``t_fcu_s`` has an estimate."""
        return self._estimator(t_fcu_s).offset_s is not None

    def to_ros(self, t_fcu_s: float) -> float | None:
        """ROS time of an FCU timestamp (None before the first sample of its time base)."""
        offset = self._estimator(t_fcu_s).offset_s
        return None if offset is None else t_fcu_s + offset

    def boot_time_of(self, t_ros_s: float) -> float | None:
        """FCU time since boot of a ROS time (None before the first boot-time message)."""
        offset = self._boot.offset_s
        return None if offset is None else t_ros_s - offset

    @property
    def boot_offset_s(self) -> float | None:
        return self._boot.offset_s

    @property
    def stats(self) -> dict[str, int]:
        return {"outliers": self._boot.outliers + self._epoch.outliers,
                "corrections": self._boot.corrections + self._epoch.corrections}
