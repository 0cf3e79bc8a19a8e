"""Whole landings of the planner core against the kinematic model of testing/kinematic_sim.py.

Noisy tracker (5 cm, 0.1 m/s white noise, 40 ms late) and metre-level GPS from
seeded generators. The platform is Table 4's 0.95 x 0.75 m: a landing counts
when the vehicle touches down on it.
"""

import math

import numpy as np
import pytest
from landing_planner.core.params import PlannerParams
from landing_planner.core.phases import Phase
from landing_planner.core.planner import LandingPlanner
from landing_planner.testing.kinematic_sim import SimConfig, run

NOISY = dict(noise_std_m=0.05, noise_std_mps=0.1, gps_noise_std_m=1.0)


@pytest.mark.parametrize("speed_mps", [0.0, 2.0, 5.0])
def test_improved_mode_lands_on_the_moving_platform_without_chatter(speed_mps):
    result = run(LandingPlanner(PlannerParams(schedule_mode="improved")),
                 SimConfig(rover_speed_mps=speed_mps, **NOISY), np.random.default_rng(3))
    assert result.on_platform
    assert result.touchdown_error_m < 0.15
    assert result.setpoint_rises == 0  # the altitude setpoint never jumps back up
    assert result.descend_entries == 1
    phases = [ph for _, ph in result.phases]
    assert phases[-3:] == [Phase.FINAL_APPROACH, Phase.LANDED, Phase.DONE]


def test_paper_mode_reproduces_the_threshold_chatter():
    """Section IV-C: near 0.3 m the planner flips between approach and descent, z_sp jumps to z_sp|0."""
    result = run(LandingPlanner(PlannerParams(schedule_mode="paper")),
                 SimConfig(rover_speed_mps=2.0, **NOISY), np.random.default_rng(3))
    assert result.descend_entries > 1
    assert result.setpoint_rises > 0
    assert max(result.setpoint_z_m) == pytest.approx(2.2)  # z_sp|0: the approach altitude
    assert result.on_platform  # it still lands, as in the paper


def test_ideal_tracking_lands_on_the_beacon():
    result = run(LandingPlanner(PlannerParams()), SimConfig(rover_speed_mps=2.0))
    assert result.touchdown_error_m < 0.05


def test_velocity_integral_removes_the_wind_offset():
    """Steady 0.5 m/s^2 wind along x: without k_i the offset is a / (k_p k_v) = 0.5 / 3.6 = 13.9 cm."""
    wind = SimConfig(rover_speed_mps=0.0, wind_accel_W_mps2=(0.5, 0.0))
    params = PlannerParams(velocity_integral_gain_per_s2=0.0)
    no_integral = run(LandingPlanner(params), wind)
    expected = 0.5 / (params.position_gain_per_s * params.velocity_gain_per_s)
    assert no_integral.touchdown_error_m == pytest.approx(expected, abs=0.01)
    with_integral = run(LandingPlanner(PlannerParams(velocity_integral_gain_per_s2=1.0)), wind)
    assert with_integral.touchdown_error_m < 0.04


def test_velocity_filter_keeps_noisy_velocity_from_blocking_the_descent():
    """0.3 m/s white velocity noise: the filtered lookahead still lets the improved mode land."""
    noisy = dict(NOISY, noise_std_mps=0.3)
    result = run(LandingPlanner(PlannerParams()), SimConfig(rover_speed_mps=2.0, **noisy),
                 np.random.default_rng(1))
    assert result.on_platform and result.touchdown_error_m < 0.25
    unfiltered = run(LandingPlanner(PlannerParams(target_velocity_filter_tau_s=0.0)),
                     SimConfig(rover_speed_mps=2.0, **noisy), np.random.default_rng(1))
    assert unfiltered.touchdown_t_s is None or unfiltered.touchdown_t_s > result.touchdown_t_s


def test_target_acceleration_feedforward_lands_on_a_turning_rover():
    """Rover at 2 m/s turning at 0.5 rad/s (1 m/s^2 lateral) after 2 s, four noise seeds."""
    turning = SimConfig(rover_speed_mps=2.0, rover_turn_rate_radps=0.5, rover_turn_after_s=2.0, **NOISY)
    # The softer position loop of the first tuning, where the acceleration not fed forward lags the
    # velocity loop by a / k_v = 0.33 m/s: the stiffer defaults hide most of what it removes. The
    # target's velocity, fed forward unfiltered, already turns with the rover.
    soft = dict(position_gain_per_s=1.2, velocity_gain_per_s=3.0)

    def errors_m(**overrides):
        runs = [run(LandingPlanner(PlannerParams(**soft, **overrides)), turning, np.random.default_rng(seed))
                for seed in range(4)]
        return [r.touchdown_error_m if r.on_platform else math.inf for r in runs]

    with_ff = errors_m()
    assert max(with_ff) < 0.15
    without = errors_m(target_accel_feedforward=False)
    assert np.mean(without) > 1.8 * np.mean(with_ff)  # 22 vs 9.5 cm: it lags in the turn
