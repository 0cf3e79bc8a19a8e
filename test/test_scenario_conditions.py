"""Issue 17's scenario range: gusts, latencies, noise and speed reach the simulator, and only it.

The conditions are LandingScenario fields that the campaign's rows and the start script's options
set; these tests check the values rover_sim is built with, the wind it then blows, the names the
rows carry, and that a value out of range is refused naming the option.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from precland_bringup.closed_loop import build_simulation
from precland_bringup.scenario import NOISE_PARAMS, STATE_LATENCY_PARAMS, LandingScenario, params_file
from precland_common.core.params import load_params_file
from precland_common.core.validation import ParameterError

from precland_bringup import campaign, landing_run


def test_conditions_override_the_profile_for_the_simulator_only():
    plain = LandingScenario(profile="reality")
    harsh = dataclasses.replace(plain, gust_peak_mps=8.0, gust_rate_per_s=0.2, camera_latency_s=0.06,
                                state_latency_s=0.03)
    sim = harsh.overrides()["rover_sim"]
    assert sim["wind.gust_peak_mps"] == 8.0 and sim["wind.gust_rate_per_s"] == 0.2
    assert sim["camera.latency_s"] == 0.06  # the reality profile says 0.04: the condition wins
    assert plain.overrides()["rover_sim"]["camera.latency_s"] == 0.04
    assert all(sim[name] == 0.03 for name in STATE_LATENCY_PARAMS)
    for node in ("ir_beacon_tracker", "landing_planner", "dob_controller"):  # never told
        assert harsh.overrides()[node] == plain.overrides()[node]


def test_noise_scale_multiplies_the_profiles_noise_not_only_the_base_files():
    base = {**load_params_file(params_file("rover_sim"), "rover_sim"),
            **load_params_file(params_file("rover_sim", "reality"), "rover_sim")}
    sim = LandingScenario(profile="reality", noise_scale=2.0).overrides()["rover_sim"]
    for name in NOISE_PARAMS:
        assert sim[name] == pytest.approx(2.0 * float(base[name])), name
    # the companion's velocity error is the reality profile's value (0 in config/rover_sim.yaml)
    assert sim["companion_estimate.velocity_error_std_mps"] == pytest.approx(0.4)
    assert "rover_gps.drift_std_m" not in sim  # a drift, not noise: the file's value stays


def test_gusts_of_the_scenario_blow_at_their_peak():
    scn = LandingScenario(gust_peak_mps=8.0, gust_rate_per_s=2.0, wind_mean_mps=0.0)
    sim = build_simulation(dataclasses.replace(scn, extra={"rover_sim": {"wind.turbulence_std_mps": 0.0}}))
    wind = sim.wind
    dt = 0.0025
    speeds = [float(np.linalg.norm(wind.sample(k * dt, dt))) for k in range(int(20.0 / dt))]
    assert max(speeds) == pytest.approx(8.0, abs=0.05)  # (1 - cos) gusts of peak 8, no mean wind
    assert min(speeds) < 0.1


def test_rows_name_and_hash_their_conditions():
    plain = campaign.Row(speed_mps=10.0)
    gusty = dataclasses.replace(plain, gust_peak_mps=8.0, gust_rate_per_s=0.2)
    late = dataclasses.replace(plain, camera_latency_s=0.06, state_latency_s=0.02)
    assert plain.name == "10 m/s improved/dob/reality"
    assert gusty.name == "10 m/s improved/dob/reality gusts 8 m/s at 0.2/s"
    assert late.name == "10 m/s improved/dob/reality camera 60 ms, state 20 ms"
    hashes = {campaign.params_hash(r) for r in (plain, gusty, late)}
    assert len(hashes) == 3
    assert late.scenario(5001).camera_latency_s == 0.06
    assert campaign.Row.from_dict(gusty.as_dict()) == gusty


@pytest.mark.parametrize("field,value", [("rover_speed_mps", 12.5), ("rover_speed_mps", -1.0),
                                         ("gust_peak_mps", float("nan")), ("camera_latency_s", 0.5),
                                         ("state_latency_s", -0.01), ("noise_scale", 0.0 - 1.0)])
def test_a_condition_out_of_range_is_refused_naming_it(field, value):
    with pytest.raises(ParameterError) as err:
        LandingScenario(**{field: value})
    assert err.value.name == field


def test_the_command_lines_refuse_a_condition_out_of_range_naming_the_option(tmp_path, capsys):
    assert campaign.main(["--json", str(tmp_path / "x.json"), "--speeds", "10", "--gust-peak", "20"]) == 2
    assert "gust_peak_mps" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()
    assert landing_run.main(["--camera-latency", "0.5", "--out", str(tmp_path / "land")]) == 2
    assert "--camera-latency" in capsys.readouterr().err
    assert not (tmp_path / "land").exists()


def test_gusts_without_wind_are_refused_not_silently_dropped(tmp_path, capsys):
    with pytest.raises(ParameterError) as err:
        LandingScenario(wind=False, gust_peak_mps=8.0)
    assert err.value.name == "gust_peak_mps"
    assert landing_run.main(["--no-wind", "--gust-rate", "0.2", "--out", str(tmp_path / "land")]) == 2
    assert "--gust-rate" in capsys.readouterr().err
