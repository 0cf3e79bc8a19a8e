"""Telemetry streams the bridge needs from the FCU: request, confirm, retry, notice loss.

Neither autopilot can be trusted to keep streaming what it was once asked
for: ArduCopter streams nothing on a serial link by default (every
``SRn_*`` rate is 0) and forgets run-time message intervals when it reboots
(a reboot after setting ``PLND_TYPE`` takes a second or two, shorter than
the link timeout); a SET_MESSAGE_INTERVAL can be lost on a radio link. So
each needed stream is a small state machine (:class:`StreamManager`):

* ``pending``: to be requested now (start, reconnect, FCU reboot).
* ``requested``: a MAV_CMD_SET_MESSAGE_INTERVAL is out; the node sends one at a
  time, because COMMAND_ACK names only the command, not the message id.
* ``accepted``: the FCU acknowledged it; waiting for the first message.
* ``ok``: messages arrive.
* ``silent``: accepted, but nothing for ``silence_s`` (``silence_periods``
  periods, at least ``silence_min_s``): requested again.
* ``refused``: the FCU answered DENIED / UNSUPPORTED / FAILED, or no
  COMMAND_ACK came: requested again after a back-off that doubles from
  ``retry_initial_s`` up to ``retry_max_s`` (the FCU may gain the stream after
  a parameter change or a reboot; a lost request is simply repeated).

A message of a stream in any state makes it ``ok`` (the FCU may already stream
it from its own ``SRn_*`` rates) and resets its back-off. ``observed_hz`` is
the arrival rate over the last ``RATE_WINDOW_S``. Time is passed in, never read.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

RATE_WINDOW_S = 2.0

PENDING, REQUESTED, ACCEPTED = "pending", "requested", "accepted"
OK, SILENT, REFUSED = "ok", "silent", "refused"


@dataclass
class Stream:
    name: str  # MAVLink message name, e.g. 'ATTITUDE_QUATERNION'
    msg_id: int
    rate_hz: float  # requested
    state: str = PENDING
    next_request_s: float = 0.0
    backoff_s: float = 0.0
    requests: int = 0  # SET_MESSAGE_INTERVAL sent
    last_result: str = ""  # the FCU's answer to the latest request
    last_arrival_s: float | None = None
    accepted_s: float | None = None
    received: int = 0
    arrivals: deque = field(default_factory=deque)

    def observed_hz(self, now_s: float) -> float:
        while self.arrivals and now_s - self.arrivals[0] > RATE_WINDOW_S:
            self.arrivals.popleft()
        return len(self.arrivals) / RATE_WINDOW_S

    @property
    def interval_us(self) -> float:
        return 1e6 / self.rate_hz


class StreamManager:
    def __init__(self, streams: dict[str, tuple[int, float]], retry_initial_s: float = 1.0,
                 retry_max_s: float = 10.0, silence_periods: float = 5.0, silence_min_s: float = 1.0):
        """``streams``: message name -> (message id, requested rate Hz); rate 0 = not requested."""
        self._retry_initial_s, self._retry_max_s = retry_initial_s, retry_max_s
        self._silence_periods, self._silence_min_s = silence_periods, silence_min_s
        self.streams = {name: Stream(name, msg_id, rate) for name, (msg_id, rate) in streams.items()
                        if rate > 0.0}
        self._by_id = {s.msg_id: s for s in self.streams.values()}
        self.re_requests = 0  # requests after a stream went silent or was refused

    def silence_s(self, stream: Stream) -> float:
        return max(self._silence_min_s, self._silence_periods / stream.rate_hz)

    def request_all(self, now_s: float) -> None:
        """(Re)connection or an FCU reboot: every stream is requested again, at once."""
        for s in self.streams.values():
            s.state, s.next_request_s, s.backoff_s = PENDING, now_s, 0.0
            s.accepted_s = None

    def next_request(self, now_s: float) -> Stream | None:
        """The stream whose SET_MESSAGE_INTERVAL is due (the node sends one at a time)."""
        due = [s for s in self.streams.values() if s.state in (PENDING, SILENT, REFUSED)
               and now_s >= s.next_request_s]
        if not due:
            return None
        stream = min(due, key=lambda s: s.next_request_s)
        if stream.state != PENDING:
            self.re_requests += 1
        stream.state, stream.requests = REQUESTED, stream.requests + 1
        return stream

    def on_result(self, name: str, accepted: bool, result_text: str, now_s: float) -> None:
        """The FCU's COMMAND_ACK (or a timeout) for the request of stream ``name``."""
        s = self.streams[name]
        s.last_result = result_text
        if s.state != REQUESTED:
            return  # already streaming (state ok), or a reconnect reset it meanwhile
        if accepted:
            s.state, s.accepted_s = ACCEPTED, now_s
            return
        s.backoff_s = self._retry_initial_s if s.backoff_s == 0.0 else min(2.0 * s.backoff_s,
                                                                           self._retry_max_s)
        s.state, s.next_request_s = REFUSED, now_s + s.backoff_s

    def on_message(self, msg_id: int, now_s: float) -> None:
        s = self._by_id.get(msg_id)
        if s is None:
            return
        s.arrivals.append(now_s)
        s.received += 1
        s.last_arrival_s = now_s
        s.state, s.backoff_s = OK, 0.0  # an ACK still outstanding is then only recorded

    def check(self, now_s: float) -> list[Stream]:
        """Streams that have just gone silent (they are requested again, with back-off)."""
        gone = []
        for s in self.streams.values():
            since = s.last_arrival_s if s.state == OK else s.accepted_s if s.state == ACCEPTED else None
            if since is None or now_s - since <= self.silence_s(s):
                continue
            s.backoff_s = 0.0 if s.backoff_s == 0.0 and s.state == OK else min(
                max(2.0 * s.backoff_s, self._retry_initial_s), self._retry_max_s)
            s.state, s.next_request_s = SILENT, now_s + s.backoff_s
            gone.append(s)
        return gone

    def unavailable(self) -> list[str]:
        """Names of the streams the FCU has not given (refused, silent, never acknowledged)."""
        return sorted(s.name for s in self.streams.values() if s.state in (REFUSED, SILENT))

    def report(self, now_s: float) -> dict:
        return {s.name: {"state": s.state, "requested_hz": s.rate_hz,
                         "observed_hz": round(s.observed_hz(now_s), 1), "requests": s.requests,
                         "last_result": s.last_result, "received": s.received}
                for s in self.streams.values()}
