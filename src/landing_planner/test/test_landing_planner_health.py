"""The planner's health items (no ROS): lifecycle, mission, input freshness, rejections."""

import numpy as np
from landing_planner.core.health import planner_health
from landing_planner.core.inputs import PlannerInputs
from landing_planner.core.params import PlannerParams
from landing_planner.core.phases import Phase
from landing_planner.core.types import RangeSample, VehicleState
from precland_common.core.health import ERROR, OK, WARN
from precland_common.ros import interfaces as itf

SRV = itf.PLANNER_CHANGE_STATE_SRV
LIMITS = {"odom": 0.1, "range": 0.2, "gps": 2.0, "target": 0.3}
TOPICS = {"odom": itf.QUAD_ODOM, "range": itf.QUAD_RANGE, "gps": itf.ROVER_GPS,
          "target": itf.LANDING_TARGET_ODOM}
FRESH = {"odom": 9.99, "range": 9.95, "gps": None, "target": None}


def _items(lifecycle="active", error="", phase=Phase.SEARCH, attempt=1, reason="search attempt 1",
           newest=None, rejected=None, recent=None):
    configured = phase is not None
    items = planner_health(lifecycle, error, phase, attempt, reason, 100.0 if configured else None, 10.0,
                           FRESH if newest is None else newest, LIMITS if configured else {},
                           TOPICS if configured else {}, SRV, rejected or {}, recent or {})
    return {item.name: item for item in items}


def test_active_with_fresh_inputs_is_ok_and_says_the_phase():
    items = _items()
    assert [items[n].level for n in ("lifecycle", "mission", "inputs", "rejections")] == [OK, OK, OK, OK]
    assert items["lifecycle"].message == "active: stepping at 100 Hz"
    assert items["mission"].message == "SEARCH (attempt 1): search attempt 1"
    assert items["inputs"].message == "odom 0.01 s old, range 0.05 s old, gps none yet, target none yet"
    assert items["inputs"].values["range.limit_s"] == 0.2


def test_lifecycle_states_and_a_failed_configure():
    unconfigured = _items("unconfigured", phase=None)
    assert unconfigured["lifecycle"].level == WARN
    assert unconfigured["lifecycle"].message == (
        f"unconfigured: no setpoints; configure and activate it ({SRV})")
    assert unconfigured["mission"].level == OK and unconfigured["inputs"].level == OK
    inactive = _items("inactive", phase=Phase.IDLE, newest={k: None for k in LIMITS})
    assert inactive["lifecycle"].message == f"inactive: no setpoints; activate it ({SRV})"
    assert inactive["inputs"].level == OK  # nothing is expected of the inputs before activate
    failed = _items("unconfigured", error="configure failed: search_timeout_s must be >= 0", phase=None)
    assert failed["lifecycle"].level == ERROR
    assert failed["lifecycle"].message.endswith("must be >= 0; set a valid value and configure again")


def test_stale_odometry_is_an_error_and_a_stale_range_a_warning_while_active():
    no_odom = _items(newest={**FRESH, "odom": 9.5})["inputs"]
    assert no_odom.level == ERROR and no_odom.message.startswith(
        f"no fresh odom on {itf.QUAD_ODOM} (newest 0.50 s old, limit 0.1 s): no setpoint is published")
    never = _items(newest={**FRESH, "odom": None})["inputs"]
    assert never.level == ERROR and "(newest none yet, limit 0.1 s)" in never.message
    no_range = _items(newest={**FRESH, "range": 9.0})["inputs"]
    assert no_range.level == WARN and "the height comes from the target estimate" in no_range.message


def test_aborted_and_fallback_warn():
    aborted = _items(phase=Phase.ABORTED, reason="landing aborted")["mission"]
    assert aborted.level == WARN and aborted.message.startswith("ABORTED (attempt 1): landing aborted")
    fallback = _items(phase=Phase.FALLBACK, attempt=3, reason="attempts used up")["mission"]
    assert fallback.level == WARN and fallback.message.endswith("landing at the alternative spot")


def test_rejections_not_warned_for_idle_steps_and_errors_for_faults():
    quiet = _items(rejected={"no_setpoint": 400}, recent={"no_setpoint": 100})["rejections"]
    assert quiet.level == OK
    warn = _items(rejected={"odom_frame": 1}, recent={"odom_frame": 1})["rejections"]
    assert warn.level == WARN
    fault = _items(rejected={"setpoint_implausible": 1}, recent={"setpoint_implausible": 1})["rejections"]
    assert fault.level == ERROR


def test_the_inputs_report_the_newest_accepted_stamps():
    inputs = PlannerInputs(PlannerParams())
    assert inputs.newest_stamps() == {"odom": None, "range": None, "gps": None, "target": None}
    inputs.update_vehicle(VehicleState(1.5, np.array([0.0, 0.0, 2.0]), np.zeros(3),
                                       np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3)))
    inputs.update_range(RangeSample(1.25, 1.8))
    assert inputs.newest_stamps() == {"odom": 1.5, "range": 1.25, "gps": None, "target": None}
