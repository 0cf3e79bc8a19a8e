"""Rover kinematics (eq. (5)) and the platform it carries."""

import math

import numpy as np
import pytest
from precland_common.core.validation import ParameterError
from rover_sim.core.rover import Rover, RoverParams, arc_step


def rover(**kw):
    return Rover(RoverParams(**kw), np.random.default_rng(3))


def test_straight_line_at_constant_speed():
    r = rover(straight_only=True, speed_variation_mps=0.0, speed_mps=2.0, initial_heading_deg=30.0)
    for _ in range(400):
        s = r.step(0.0025)
    th = math.radians(30.0)
    assert s.x_m == pytest.approx(2.0 * math.cos(th), abs=1e-9)
    assert s.y_m == pytest.approx(2.0 * math.sin(th), abs=1e-9)
    assert s.heading_rad == th and s.yaw_rate_radps == 0.0


def test_turning_radius_is_wheelbase_over_tan_delta():
    L, delta, v = 0.25, math.radians(10.0), 2.0
    radius = L / math.tan(delta)
    x, y, th = 0.0, 0.0, 0.0
    centre = np.array([0.0, radius])
    dt = 0.0025
    period = 2 * math.pi * radius / v
    for _ in range(int(round(period / dt))):
        x, y, th = arc_step(x, y, th, v, delta, L, dt)
        assert math.hypot(x - centre[0], y - centre[1]) == pytest.approx(radius, rel=1e-9)
    # a whole circle brings it back
    assert abs(x) < 1e-2 and abs(y) < 1e-2
    # the exact arc agrees with a fine Euler integration of eq. (5)
    xe, ye, the = 0.0, 0.0, 0.0
    h = 1e-5
    for _ in range(int(0.5 / h)):
        xe, ye, the = (xe + v * math.cos(the) * h, ye + v * math.sin(the) * h,
                       the + v / L * math.tan(delta) * h)
    xa, ya, tha = arc_step(0.0, 0.0, 0.0, v, delta, L, 0.5)
    assert (xa, ya, tha) == pytest.approx((xe, ye, the), abs=1e-4)


def test_path_is_straight_legs_joined_by_turns_of_bounded_angle():
    p = RoverParams(leg_length_min_m=5.0, leg_length_max_m=8.0, turn_angle_min_deg=20.0,
                    turn_angle_max_deg=60.0, speed_variation_mps=0.3)
    r = Rover(p, np.random.default_rng(11))
    max_rate = 0.0
    turns, prev_turning, heading_at_start = [], False, r.state.heading_rad
    speeds = []
    for _ in range(int(60 / 0.0025)):
        s = r.step(0.0025)
        speeds.append(s.speed_mps)
        turning = s.steering_rad != 0.0
        max_rate = max(max_rate, abs(s.yaw_rate_radps))
        if turning and not prev_turning:
            heading_at_start = s.heading_rad
        if prev_turning and not turning:
            turns.append(abs(s.heading_rad - heading_at_start))
        prev_turning = turning
    assert len(turns) >= 5
    # one step of the turn happens before steering shows; allow that much
    rate_max = (p.speed_mps + p.speed_variation_mps) * math.tan(math.radians(p.turn_steering_deg)) / 0.25
    step_turn = rate_max * 0.0025
    for turn in turns:
        assert math.radians(20.0) - step_turn - 1e-9 <= turn <= math.radians(60.0) + 1e-9
    assert max_rate <= rate_max
    assert min(speeds) >= 1.7 - 1e-9 and max(speeds) <= 2.3 + 1e-9 and max(speeds) - min(speeds) > 0.5


def test_platform_point_velocity_includes_rotation():
    r = rover(speed_variation_mps=0.0)
    from rover_sim.core.rover import RoverState
    r.state = RoverState(0.0, 0.0, 0.0, 0.0, 2.0, 0.1, 0.5)
    c = r.platform_center_W_m()
    assert c[:2] == pytest.approx([0.125, 0.0])
    corner = np.array([0.125 + 0.4, 0.3, 0.2])
    v = r.platform_velocity_W_mps(corner)
    assert v == pytest.approx([2.0 - 0.5 * 0.3, 0.5 * 0.525, 0.0])


def test_platform_footprint_and_surface():
    r = rover(initial_heading_deg=90.0)
    c = r.platform_center_W_m()
    # heading north: the 0.95 m length lies along y, the 0.75 m width along x
    inside = c + np.array([0.37, 0.47, 0.0])
    outside_width = c + np.array([0.38, 0.0, 0.0])
    outside_length = c + np.array([0.0, 0.48, 0.0])
    assert r.surface(0.0, inside).name == "platform" and r.surface(0.0, inside).height_m == 0.2
    assert r.surface(0.0, outside_width).name == "ground"
    assert r.surface(0.0, outside_length).height_m == 0.0
    assert r.to_platform_frame(inside) == pytest.approx([0.47, -0.37])


def test_rover_parameters_are_validated():
    with pytest.raises(ParameterError) as e:
        RoverParams(speed_mps=1.0, speed_variation_mps=2.0)
    assert e.value.name == "speed_variation_mps"
    with pytest.raises(ParameterError):
        RoverParams(leg_length_min_m=10.0, leg_length_max_m=5.0)
    RoverParams(speed_mps=8.0)  # fast rovers are allowed
