"""Parameter validation: every bad value is refused with the parameter's name."""

import math

import pytest
from landing_planner.core.params import PlannerParams, make_params
from precland_common.core.validation import ParameterError


def test_defaults_are_valid_and_ints_are_accepted_for_floats():
    p = PlannerParams(search_altitude_m=5, approach_angles_deg=[30, 60])
    assert p.search_altitude_m == 5.0 and isinstance(p.search_altitude_m, float)
    assert p.approach_angles_deg == (30.0, 60.0)
    assert p.approach_angles_rad == pytest.approx((math.pi / 6, math.pi / 3))


@pytest.mark.parametrize(("overrides", "name"), [
    (dict(rate_hz=0.0), "rate_hz"),
    (dict(search_timeout_s=-1.0), "search_timeout_s"),
    (dict(target_stale_s=math.nan), "target_stale_s"),
    (dict(final_approach_height_m=math.inf), "final_approach_height_m"),
    (dict(horizontal_close_radius_m="0.3"), "horizontal_close_radius_m"),
    (dict(horizontal_close_radius_m=0.5, horizontal_close_exit_radius_m=0.4),
     "horizontal_close_exit_radius_m"),
    (dict(approach_angles_deg=()), "approach_angles_deg"),
    (dict(approach_angles_deg=(30.0, 90.0)), "approach_angles_deg[1]"),
    (dict(approach_angles_deg="30"), "approach_angles_deg"),
    (dict(max_search_attempts=2.5), "max_search_attempts"),
    (dict(max_search_attempts=True), "max_search_attempts"),
    (dict(max_search_attempts=-1), "max_search_attempts"),
    (dict(schedule_mode="fast"), "schedule_mode"),
    (dict(fallback_mode="home"), "fallback_mode"),
    (dict(yaw_mode="north"), "yaw_mode"),
    (dict(touchdown_miss_model="linear"), "touchdown_miss_model"),
    (dict(horizontal_close_exit_hold_s=-0.1), "horizontal_close_exit_hold_s"),
    (dict(turn_hold_max_target_speed_mps=-1.0), "turn_hold_max_target_speed_mps"),
    (dict(tilt_max_deg=80.0), "tilt_max_deg"),
    (dict(target_velocity_feedforward=1), "target_velocity_feedforward"),
    (dict(target_stale_s=0.5, target_lost_timeout_s=0.4), "target_lost_timeout_s"),
    (dict(final_approach_height_m=5.0, search_altitude_m=4.0), "final_approach_height_m"),
    (dict(landed_hold_s=0.01), "landed_hold_s"),
    (dict(range_min_m=50.0), "range_min_m"),
    (dict(landed_push_down_m=0.0), "landed_push_down_m"),
])
def test_bad_values_name_the_parameter(overrides, name):
    with pytest.raises(ParameterError) as err:
        PlannerParams(**overrides)
    assert err.value.name == name
    assert f"'{name}'" in str(err.value)


def test_make_params_rejects_unknown_names():
    with pytest.raises(ParameterError) as err:
        make_params({"serch_altitude_m": 3.0})
    assert err.value.name == "serch_altitude_m"
    assert make_params({"search_altitude_m": 3.0}).search_altitude_m == 3.0


def test_every_parameter_is_described_with_a_unit_where_it_has_one():
    from landing_planner.core.params import DOCS, parameter_specs

    assert set(DOCS) == set(PlannerParams.__dataclass_fields__)
    for spec in parameter_specs():
        if isinstance(spec.default, float):
            assert spec.unit, f"{spec.name} has no unit"
    static = sorted(s.name for s in parameter_specs() if not s.doc.runtime)
    assert static == ["rate_hz", "schedule_mode"]  # the rest applies while configured
