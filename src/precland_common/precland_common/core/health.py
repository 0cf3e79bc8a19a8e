"""A node's health in words, ROS-free: levels, items, input rates, rejection counts.

Every node turns what it tracks into :class:`HealthItem` s, one per concern, each with a
level (OK / WARN / ERROR, the diagnostic_msgs/DiagnosticStatus levels), a sentence saying
what is wrong and what to do, and key values; ``precland_common.ros.diagnostics`` publishes
them on /diagnostics. The pieces every node needs are here:

* :class:`RateMeter`: messages per second of the node's clock (sim time under use_sim_time),
  counted by the caller with the time it passes in: no clock is read here;
* :func:`input_rates`: the measured rates against what the node needs (:class:`Expectation`);
* :class:`CountDelta` and :func:`rejections`: rejection counts by reason, the ones that grew
  since the last report (1 s) raise the level, old ones are only listed.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}
# precland_common.ros.guard counts an exception a callback raised as '<name>_error'.
ERROR_SUFFIX = "_error"
EDGE_S = 1e-9  # RateMeter: a message this close to the window's start is still in it


@dataclass(frozen=True)
class HealthItem:
    name: str
    level: int
    message: str
    values: dict = field(default_factory=dict)


def worst(items: Iterable[HealthItem]) -> int:
    return max((item.level for item in items), default=OK)


# --- input rates ------------------------------------------------------------------------------
@dataclass(frozen=True)
class RateReading:
    topic: str
    rate_hz: float | None  # messages in the last window; None until a whole window since the first
    count: int  # messages since the start
    silent_s: float | None  # since the last message; None before the first


class RateMeter:
    """Messages per second on the caller's clock: ``tick(t)`` per message, ``read(now)`` at will.

    The rate is the number of messages in the last ``window_s``, [now - window, now) (to a
    nanosecond: float seconds of integer-nanosecond clocks), so it is exact in lockstep (sim
    time: a step of 2.5 ms gives 400 in any whole second, whether or not the message of the
    step at ``now`` came first) and needs no wall clock. A clock that jumps back (a simulator
    restarted, a bag looped) starts the count again.
    """

    def __init__(self, topic: str, window_s: float = 1.0):
        self.topic = topic
        self.window_s = float(window_s)
        self.count = 0
        self._times: deque[float] = deque()
        self._first_s: float | None = None
        self._last_s: float | None = None

    def _trim(self, now_s: float) -> None:
        while self._times and self._times[0] < now_s - self.window_s - EDGE_S:
            self._times.popleft()

    def tick(self, t_s: float) -> None:
        if self._last_s is not None and t_s < self._last_s:
            self._times.clear()
            self._first_s = None
        if self._first_s is None:
            self._first_s = t_s
        self._last_s = t_s
        self._times.append(t_s)
        self._trim(t_s)
        self.count += 1

    def read(self, now_s: float) -> RateReading:
        if self._first_s is None or self._last_s is None:
            return RateReading(self.topic, None, self.count, None)
        self._trim(now_s)
        n = len(self._times)
        while n and self._times[n - 1] >= now_s - EDGE_S:  # at (or after) now: the next window's
            n -= 1
        full = now_s - self._first_s >= self.window_s - EDGE_S
        rate = float(n) / self.window_s if full else None
        return RateReading(self.topic, rate, self.count, max(0.0, now_s - self._last_s))


@dataclass(frozen=True)
class Expectation:
    """What a node needs of one input: below ``min_hz`` (0: no minimum) the item warns with
    ``consequence``; ``expected_hz`` is shown beside the rate; a ``required`` input never
    received warns."""

    min_hz: float = 0.0
    expected_hz: float | None = None
    required: bool = True
    consequence: str = ""


def _hz(value: float) -> str:
    return f"{value:.0f} Hz" if value >= 10.0 else f"{value:.3g} Hz"


def input_rates(inputs: Mapping[str, tuple[RateReading, Expectation]], name: str = "inputs") -> HealthItem:
    """One item for a node's inputs: WARN when a required one never came, one fell silent for a
    window or more, or one is slower than its minimum; the sentence names the topic and what the
    node then does."""
    problems, parts, values = [], [], {}
    for label, (r, e) in inputs.items():
        values.update({f"{label}.topic": r.topic, f"{label}.rate_hz": r.rate_hz, f"{label}.count": r.count,
                       f"{label}.silent_s": r.silent_s})
        if e.expected_hz is not None:
            values[f"{label}.expected_hz"] = e.expected_hz
        if e.min_hz > 0.0:
            values[f"{label}.min_hz"] = e.min_hz
        need = (f" (expected {_hz(e.expected_hz)})" if e.expected_hz is not None
                else f" (at least {_hz(e.min_hz)})" if e.min_hz > 0.0 else "")
        then = f": {e.consequence}" if e.consequence else ""
        if r.count == 0:
            parts.append(f"{label} none yet")
            if e.required:
                problems.append(f"nothing on {r.topic} yet{need}{then}")
            continue
        if r.rate_hz is None:
            parts.append(f"{label} measuring")
            continue
        parts.append(f"{label} {_hz(r.rate_hz)}{need}")
        if r.rate_hz == 0.0 and r.silent_s is not None:
            if e.required:
                problems.append(f"{r.topic} silent for {r.silent_s:.1f} s{then}")
        elif r.rate_hz < e.min_hz:
            problems.append(f"{r.topic} at {_hz(r.rate_hz)}, below the {_hz(e.min_hz)} needed{then}")
    if problems:
        return HealthItem(name, WARN, "; ".join(problems), values)
    return HealthItem(name, OK, ", ".join(parts) if parts else "no inputs", values)


# --- status topics ------------------------------------------------------------------------------
class StatusSchedule:
    """When a status message is due: at least every ``period_s`` and, after a change, at most
    every ``min_interval_s``, on whatever clock the caller passes (ns; one that went back makes it
    due). The tracker's status and the planner's state go out on this schedule from their data
    path (image stamps, planner steps), so in lockstep every run sends the same messages."""

    def __init__(self, period_s: float, min_interval_s: float):
        self._period_ns = round(period_s * 1e9)
        self._min_interval_ns = round(min_interval_s * 1e9)
        self.last_ns: int | None = None  # when the last one went out

    def due(self, now_ns: int, changed: bool) -> bool:
        if self.last_ns is None:
            return True
        elapsed_ns = now_ns - self.last_ns
        if elapsed_ns < 0 or elapsed_ns >= self._period_ns:
            return True
        return changed and elapsed_ns >= self._min_interval_ns

    def sent(self, now_ns: int) -> None:
        self.last_ns = int(now_ns)


# --- rejection counts ---------------------------------------------------------------------------
class CountDelta:
    """What grew in a dict of counts since the previous call (the node calls it once per report)."""

    def __init__(self):
        self._last: dict[str, int] = {}

    def update(self, counts: Mapping[str, int]) -> dict[str, int]:
        grown = {k: int(v) - self._last.get(k, 0) for k, v in counts.items() if int(v) > self._last.get(k, 0)}
        self._last = {k: int(v) for k, v in counts.items()}
        return dict(sorted(grown.items()))


def _counts_text(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))


def rejections(total: Mapping[str, int], recent: Mapping[str, int], errors: Iterable[str] = (),
               quiet: Iterable[str] = (), name: str = "rejections") -> HealthItem:
    """Rejected inputs by reason: ERROR when an internal fault (one of ``errors``, or an exception
    a guarded callback raised: '<name>_error') grew since the last report, WARN when another
    reason did (``quiet`` ones, valid messages with nothing usable, never warn), else OK."""
    errors, quiet = frozenset(errors), frozenset(quiet)
    values = {k: int(v) for k, v in sorted(total.items())}
    faults = {k: v for k, v in recent.items() if k in errors or k.endswith(ERROR_SUFFIX)}
    refused = {k: v for k, v in recent.items() if k not in faults and k not in quiet}
    if faults:
        return HealthItem(name, ERROR, f"internal fault in the last second: {_counts_text(faults)}: the node "
                          "reset what broke and goes on; the log has the first of each with its detail "
                          "(a bug: report it)", values)
    if refused:
        return HealthItem(name, WARN, f"rejected in the last second: {_counts_text(refused)}: a sender "
                          "publishes messages the node cannot use; the log has the first of each with "
                          "its detail", values)
    since = f" ({_counts_text(total)} since the start)" if total else ""
    return HealthItem(name, OK, f"nothing rejected in the last second{since}", values)
