"""The controller's health in words (no ROS): state watchdog, input rates, rejections.

:func:`controller_health` turns what the node tracks into precland_common HealthItems:

* ``watchdog``: OK while commanding; WARN before the first valid state, while idle (no
  setpoint yet: zero wrench) and while holding on a stale setpoint; ERROR once the state went
  stale and the node stopped commanding;
* ``inputs``: /quad/odom against rate_hz (one control step per state; below half of it the
  loop runs too slow) and the setpoint against 1 / setpoint_timeout_s (slower, every setpoint
  goes stale before the next: the controller holds; its absence is the watchdog's idle);
* ``rejections``: by reason; a non-finite value inside the controller is an internal fault.
"""

from __future__ import annotations

from precland_common.core import health as common
from precland_common.core.health import ERROR, OK, WARN, HealthItem

from dob_controller.core.supervisor import HOLD, IDLE

MIN_STATE_RATE_FRACTION = 0.5  # of rate_hz: below it the control loop runs too slow
INTERNAL_FAULTS = ("internal_nonfinite",)


def _watchdog(mode: str, state_seen: bool, state_stale: bool, setpoint_age_s: float, state_timeout_s: float,
              setpoint_timeout_s: float, odom_topic: str, setpoint_topic: str, counts: dict) -> HealthItem:
    values = {"mode": mode, "state_stale": state_stale, "setpoint_age_s": setpoint_age_s, **counts}
    if not state_seen:
        return HealthItem("watchdog", WARN, f"no valid state on {odom_topic} yet: not commanding; start the "
                          "simulator or the MAVLink bridge", values)
    if state_stale:
        return HealthItem("watchdog", ERROR, f"no valid state for more than {state_timeout_s:g} s: stopped "
                          f"commanding until one returns on {odom_topic} (the simulator or the flight "
                          "controller's own failsafe has the vehicle)", values)
    if mode == IDLE:
        return HealthItem("watchdog", WARN, f"idle, waiting for a setpoint on {setpoint_topic}: zero wrench "
                          "(motors idle); configure and activate the landing_planner", values)
    if mode == HOLD:
        return HealthItem("watchdog", WARN, f"setpoint {setpoint_age_s:.2f} s old (limit "
                          f"{setpoint_timeout_s:g} s): holding level attitude at the last altitude "
                          f"setpoint; is the landing_planner active and publishing on {setpoint_topic}?",
                          values)
    return HealthItem("watchdog", OK, "commanding: tracking the setpoints", values)


def controller_health(mode: str, state_seen: bool, state_stale: bool, setpoint_age_s: float,
                      rate_hz: float, state_timeout_s: float, setpoint_timeout_s: float, counts: dict,
                      odom: common.RateReading, setpoint: common.RateReading, rejected: dict,
                      rejected_recent: dict) -> list[HealthItem]:
    """``counts``: the node's step counters; ``rejected`` / ``rejected_recent``: rejection counts by
    reason since the start / since the last report."""
    inputs = common.input_rates({
        "odom": (odom, common.Expectation(MIN_STATE_RATE_FRACTION * rate_hz, rate_hz, consequence=(
            "the controller steps once per state: the loop runs too slow"))),
        "setpoint": (setpoint, common.Expectation(1.0 / setpoint_timeout_s, required=False, consequence=(
            f"each setpoint goes stale (setpoint_timeout_s {setpoint_timeout_s:g} s) before the next: "
            "the controller holds"))),
    })
    return [_watchdog(mode, state_seen, state_stale, setpoint_age_s, state_timeout_s, setpoint_timeout_s,
                      odom.topic, setpoint.topic, counts),
            inputs, common.rejections(rejected, rejected_recent, errors=INTERNAL_FAULTS)]
