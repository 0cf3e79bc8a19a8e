"""The FCU's words: STATUSTEXT reassembled, with its severity.

STATUSTEXT carries at most 50 characters. MAVLink 2 adds ``id`` and
``chunk_seq``: ``id`` 0 is a message of its own; a longer text is sent as
chunks 0, 1, ... sharing one non-zero ``id``, every chunk but the last full
(50 characters) and the last one shorter (null terminated). The
:class:`StatusTextAssembler` joins them per (system, component, id); a text
whose last chunk never comes (a lost packet) is delivered incomplete after
``CHUNK_TIMEOUT_S``, ending in "...", so nothing the FCU said is lost.

PreArm reasons, "PrecLand: Target Found", EKF and failsafe messages arrive
this way; :meth:`StatusTextAssembler.since` gives the texts since a time, so
an arm or mode service can answer with the FCU's reason for a refusal (the
autopilot sends it next to the COMMAND_ACK: ArduCopter before it).
Time is passed in, never read.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

STATUSTEXT_LEN = 50
CHUNK_TIMEOUT_S = 1.0
HISTORY = 64  # texts kept for since()
MAX_OPEN_CHUNKED = 16  # chunked texts being assembled at once (a flood cannot grow memory)

# MAV_SEVERITY -> (name, rcl_interfaces/Log level). Log: DEBUG 10, INFO 20, WARN 30, ERROR 40, FATAL 50.
SEVERITIES = {0: ("EMERGENCY", 50), 1: ("ALERT", 50), 2: ("CRITICAL", 40), 3: ("ERROR", 40),
              4: ("WARNING", 30), 5: ("NOTICE", 20), 6: ("INFO", 20), 7: ("DEBUG", 10)}
MAV_SEVERITY_WARNING = 4


@dataclass(frozen=True)
class FcuText:
    t_s: float  # when it was complete (the caller's clock)
    severity: int  # MAV_SEVERITY, 0 (emergency) .. 7 (debug)
    text: str
    system_id: int
    component_id: int

    @property
    def severity_name(self) -> str:
        return SEVERITIES.get(self.severity, (f"SEVERITY({self.severity})", 40))[0]

    @property
    def log_level(self) -> int:
        return SEVERITIES.get(self.severity, ("", 40))[1]


def _clean(text) -> str:
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    return "".join(c if c.isprintable() else "?" for c in str(text).split("\x00", 1)[0])


class StatusTextAssembler:
    def __init__(self):
        self._open: dict[tuple[int, int, int], tuple[float, int, list[str]]] = {}
        self._history: deque[FcuText] = deque(maxlen=HISTORY)
        self.incomplete = 0  # chunked texts delivered without their last chunk

    def feed(self, msg, now_s: float) -> list[FcuText]:
        """One STATUSTEXT; returns the texts it completes (0, 1, or 2 if it cut off another)."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        severity = int(msg.severity)
        chunk = _clean(msg.text)
        text_id = int(getattr(msg, "id", 0) or 0)
        if text_id == 0:
            return [self._done(now_s, severity, chunk, src)]
        key = (*src, text_id)
        out = []
        seq = int(getattr(msg, "chunk_seq", 0) or 0)
        if seq == 0 or key not in self._open:
            if key in self._open:  # a new text with a reused id: the old one lost its end
                out.append(self._flush(key, now_s))
            if len(self._open) >= MAX_OPEN_CHUNKED:
                out.append(self._flush(min(self._open, key=lambda k: self._open[k][0]), now_s))
            self._open[key] = (now_s, severity, [])
        self._open[key][2].append(chunk)
        if len(chunk) < STATUSTEXT_LEN:
            _, severity, parts = self._open.pop(key)
            out.append(self._done(now_s, severity, "".join(parts), src))
        return out

    def expire(self, now_s: float) -> list[FcuText]:
        """Chunked texts whose end did not come within CHUNK_TIMEOUT_S, delivered incomplete."""
        return [self._flush(k, now_s) for k, (t0, _, _) in list(self._open.items())
                if now_s - t0 > CHUNK_TIMEOUT_S]

    def _flush(self, key, now_s: float) -> FcuText:
        _, severity, parts = self._open.pop(key)
        self.incomplete += 1
        return self._done(now_s, severity, "".join(parts) + "...", key[:2])

    def _done(self, now_s: float, severity: int, text: str, src) -> FcuText:
        item = FcuText(now_s, severity, text, *src)
        self._history.append(item)
        return item

    def since(self, t_s: float, max_severity: int = MAV_SEVERITY_WARNING) -> list[FcuText]:
        """Texts completed at or after ``t_s`` with severity at least as grave as ``max_severity``."""
        return [m for m in self._history if m.t_s >= t_s and m.severity <= max_severity]
