"""The planner's health in words (no ROS): lifecycle, mission, input freshness, rejections.

:func:`planner_health` turns what the node tracks into precland_common HealthItems:

* ``lifecycle``: ERROR when configure failed (or will: invalid start-up parameters), WARN while
  unconfigured or inactive (no setpoints), OK while active;
* ``mission``: phase, attempt and the reason of the last transition; WARN once aborted or
  falling back to the alternative spot, else OK;
* ``inputs``: the age of the newest accepted odometry, lidar range, GPS fix and target
  estimate against their limits (odom_timeout_s, range_timeout_s, gps_timeout_s,
  target_stale_s); while active, stale odometry is an ERROR (no setpoint goes out) and a stale
  range a WARN; GPS and target come and go with the procedure and are only reported;
* ``rejections``: by reason; a non-finite mission state or setpoint and an implausible setpoint
  are internal faults, REP 117 ranges and the idle steps without odometry are not warned.
"""

from __future__ import annotations

from collections.abc import Mapping

from precland_common.core.health import ERROR, OK, WARN, HealthItem, rejections

from landing_planner.core.phases import Phase

INTERNAL_FAULTS = ("state_nonfinite", "setpoint_nonfinite", "setpoint_implausible")
QUIET = ("range_no_return", "range_too_close", "no_setpoint")  # no_setpoint: the inputs item says why
INPUT_KINDS = ("odom", "range", "gps", "target")


def _lifecycle(lifecycle: str, error: str, rate_hz: float | None, change_state_srv: str) -> HealthItem:
    values = {"lifecycle": lifecycle, "error": error}
    if error:
        return HealthItem("lifecycle", ERROR, f"{error}; set a valid value and configure again", values)
    if lifecycle == "active":
        return HealthItem("lifecycle", OK, f"active: stepping at {rate_hz:g} Hz", values)
    then = "activate it" if lifecycle == "inactive" else "configure and activate it"
    return HealthItem("lifecycle", WARN, f"{lifecycle}: no setpoints; {then} ({change_state_srv})", values)


def _mission(phase: Phase | None, attempt: int, reason: str) -> HealthItem:
    if phase is None:
        return HealthItem("mission", OK, "no mission while unconfigured", {"phase": "UNCONFIGURED"})
    values = {"phase": phase.value, "attempt": attempt, "reason": reason}
    text = f"{phase.value} (attempt {attempt}): {reason}"
    if phase is Phase.ABORTED:
        return HealthItem("mission", WARN, f"{text}; a new start request begins again", values)
    if phase is Phase.FALLBACK:
        return HealthItem("mission", WARN, f"{text}; landing at the alternative spot", values)
    return HealthItem("mission", OK, text, values)


def _age_text(kind: str, age_s: float | None) -> str:
    return f"{kind} none yet" if age_s is None else f"{kind} {age_s:.2f} s old"


def _inputs(active: bool, configured: bool, now_s: float, newest: Mapping[str, float | None],
            limits: Mapping[str, float], topics: Mapping[str, str]) -> HealthItem:
    if not configured:
        return HealthItem("inputs", OK, "not subscribed while unconfigured", {})
    ages = {k: (None if newest.get(k) is None else now_s - newest[k]) for k in INPUT_KINDS}
    values = {}
    for k in INPUT_KINDS:
        values[f"{k}.age_s"], values[f"{k}.limit_s"] = ages[k], limits[k]

    def stale(kind: str) -> str | None:
        age = ages[kind]
        if age is not None and age <= limits[kind]:
            return None
        return f"no fresh {kind} on {topics[kind]} ({_age_text('newest', age)}, limit {limits[kind]:g} s)"

    if active and stale("odom"):
        return HealthItem("inputs", ERROR, f"{stale('odom')}: no setpoint is published (the controller "
                          "holds); is the simulator or the MAVLink bridge running?", values)
    if active and stale("range"):
        return HealthItem("inputs", WARN, f"{stale('range')}: the height comes from the target estimate, "
                          "no landed or platform-edge detection; check the downward lidar", values)
    return HealthItem("inputs", OK, ", ".join(_age_text(k, ages[k]) for k in INPUT_KINDS), values)


def planner_health(lifecycle: str, error: str, phase: Phase | None, attempt: int, reason: str,
                   rate_hz: float | None, now_s: float, newest: Mapping[str, float | None],
                   limits: Mapping[str, float], topics: Mapping[str, str], change_state_srv: str,
                   rejected: dict, rejected_recent: dict) -> list[HealthItem]:
    """``lifecycle``: 'unconfigured' / 'inactive' / 'active'; ``error``: why configure failed (or
    will), '' if nothing; ``phase`` None while unconfigured; ``newest``, ``limits``, ``topics``:
    keyed by INPUT_KINDS (stamp of the newest accepted input, its age limit, its topic);
    ``rejected`` / ``rejected_recent``: counts by reason since the start / since the last report."""
    return [_lifecycle(lifecycle, error, rate_hz, change_state_srv), _mission(phase, attempt, reason),
            _inputs(lifecycle == "active", phase is not None, now_s, newest, limits, topics),
            rejections(rejected, rejected_recent, errors=INTERNAL_FAULTS, quiet=QUIET)]
