"""Stamp arithmetic (no ROS): a stamp is (sec, nanosec), integer nanoseconds, or float seconds.

Integer nanoseconds are exact; the simulator counts time in them so stamps
never drift. Seconds (float) are what the cores compute with.
"""

from __future__ import annotations

NS_PER_S = 1_000_000_000
# An IMU stream covers an instant once its newest sample is at most this many sample periods
# before it (the tracker's ImuHistory.covers); the lockstep simulator waits for an image's answer
# only then (rover_sim node). One constant: if the two disagreed, lockstep would stall.
IMU_COVER_PERIODS = 1.5


def ns_from_sec_nanosec(sec: int, nanosec: int) -> int:
    return int(sec) * NS_PER_S + int(nanosec)


def nanosec_problem(nanosec: int) -> str | None:
    """Why a stamp's nanosec is not one (builtin_interfaces/Time: [0, 1e9)), or None. Summed,
    sec = now - 3 with nanosec = 3.5e9 would read as a fresh stamp."""
    return None if 0 <= nanosec < NS_PER_S else f"stamp nanosec {nanosec} is not in [0, 1e9)"


def sec_nanosec_from_ns(t_ns: int) -> tuple[int, int]:
    """(sec, nanosec) with 0 <= nanosec < 1e9 (floor division: also right for negative times)."""
    t_ns = int(t_ns)
    return t_ns // NS_PER_S, t_ns % NS_PER_S


def ns_from_s(t_s: float) -> int:
    """Nearest integer nanosecond of ``t_s`` seconds."""
    return int(round(t_s * 1e9))


def s_from_ns(t_ns: int) -> float:
    return t_ns * 1e-9


# A stamp this far ahead of the receiving node's clock is not a late clock but a wrong one:
# it would look fresh for ever (and, as the newest, hide every later good message).
FUTURE_TOLERANCE_S = 0.2


def age_violation(t_s: float, now_s: float, max_age_s: float,
                  future_tolerance_s: float = FUTURE_TOLERANCE_S) -> str | None:
    """'stale' if ``t_s`` is older than ``max_age_s`` at ``now_s``, 'future' if it is more than
    ``future_tolerance_s`` ahead of it, else None."""
    age_s = now_s - t_s
    if age_s > max_age_s:
        return "stale"
    if age_s < -future_tolerance_s:
        return "future"
    return None
