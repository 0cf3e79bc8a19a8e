"""Horizontal position control: eq. (2) inverse, limits, feedforward, yaw."""

import math

import numpy as np
import pytest
from landing_planner.core.control import (
    acceleration_from_attitude,
    attitude_from_acceleration,
    horizontal_command,
    step_yaw,
)
from landing_planner.core.params import PlannerParams
from precland_common.core.rotations import rotation_from_euler
from precland_common.core.vehicle import GRAVITY_MPS2


def thrust_acceleration(roll, pitch, yaw, a_z):
    """R e3 u1/m - g e3 with u1 = m (g + a_z) / (cos(phi) cos(theta)), from the shared rotation."""
    u1_over_m = (GRAVITY_MPS2 + a_z) / (math.cos(roll) * math.cos(pitch))
    return rotation_from_euler(roll, pitch, yaw) @ np.array([0.0, 0.0, u1_over_m]) - [0.0, 0.0, GRAVITY_MPS2]


def test_inverse_of_eq_2_for_random_accelerations_and_yaws():
    rng = np.random.default_rng(7)
    for _ in range(200):
        a_x, a_y = rng.uniform(-6.0, 6.0, 2)
        a_z = rng.uniform(-3.0, 3.0)
        yaw = rng.uniform(-math.pi, math.pi)
        roll, pitch = attitude_from_acceleration(a_x, a_y, yaw, a_z)
        assert thrust_acceleration(roll, pitch, yaw, a_z) == pytest.approx([a_x, a_y, a_z], abs=1e-9)
        assert acceleration_from_attitude(roll, pitch, yaw, a_z) == pytest.approx((a_x, a_y), abs=1e-9)


@pytest.mark.parametrize(("a_x", "a_y", "yaw_deg", "roll_deg", "pitch_deg"), [
    (GRAVITY_MPS2 * math.tan(math.radians(10)), 0.0, 0.0, 0.0, 10.0),  # +x ahead at yaw 0: nose down
    (0.0, GRAVITY_MPS2 * math.tan(math.radians(10)), 0.0, -10.0, 0.0),  # +y (left): roll left = negative
    (GRAVITY_MPS2 * math.tan(math.radians(10)), 0.0, 90.0, 10.0, 0.0),  # facing +y, +x is to the right
    (0.0, 0.0, 45.0, 0.0, 0.0),
])
def test_known_attitudes(a_x, a_y, yaw_deg, roll_deg, pitch_deg):
    roll, pitch = attitude_from_acceleration(a_x, a_y, math.radians(yaw_deg))
    assert math.degrees(roll) == pytest.approx(roll_deg, abs=1e-9)
    assert math.degrees(pitch) == pytest.approx(pitch_deg, abs=1e-9)


def test_thrust_must_point_up():
    with pytest.raises(ValueError):
        attitude_from_acceleration(1.0, 0.0, 0.0, -GRAVITY_MPS2)


def test_tilt_and_acceleration_limits():
    params = PlannerParams(tilt_max_deg=20.0, accel_max_mps2=50.0, approach_speed_max_mps=50.0,
                           horizontal_speed_max_mps=50.0)
    far = np.array([100.0, 100.0, 0.0])
    cmd = horizontal_command(far, np.zeros(3), np.zeros(3), np.zeros(3), 0.3, params)
    tilt = math.acos(math.cos(cmd.roll_rad) * math.cos(cmd.pitch_rad))
    assert math.degrees(tilt) == pytest.approx(20.0, abs=1e-9)
    assert cmd.a_sp_W_mps2[0] == pytest.approx(cmd.a_sp_W_mps2[1])  # direction kept
    params = PlannerParams(accel_max_mps2=2.0)
    cmd = horizontal_command(np.array([100.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.zeros(3), 0.0, params)
    assert np.linalg.norm(cmd.a_sp_W_mps2) == pytest.approx(2.0)
    assert math.tan(cmd.pitch_rad) == pytest.approx(2.0 / GRAVITY_MPS2)


def test_cascade_gains_and_speed_limits():
    params = PlannerParams(position_gain_per_s=1.5, velocity_gain_per_s=2.0, approach_speed_max_mps=3.0,
                           accel_max_mps2=100.0, tilt_max_deg=60.0)
    # Small error: v_sp = k_p e, a = k_v (v_sp - v).
    cmd = horizontal_command(np.array([0.4, 0.0, 0.0]), np.zeros(3), np.zeros(3), np.array([0.1, 0.0, 0.0]),
                             0.0, params)
    assert cmd.v_sp_W_mps == pytest.approx([0.6, 0.0])
    assert cmd.a_sp_W_mps2 == pytest.approx([2.0 * (0.6 - 0.1), 0.0])
    # Far away: the approach speed (relative to the feedforward) is capped.
    cmd = horizontal_command(np.array([0.0, 50.0, 0.0]), np.array([4.0, 0.0, 0.0]), np.zeros(3), np.zeros(3),
                             0.0, params)
    assert cmd.v_sp_W_mps == pytest.approx([4.0, 3.0])


def test_target_velocity_feedforward_gives_zero_command_when_matched():
    on = PlannerParams(target_velocity_feedforward=True)
    v = np.array([5.0, -1.0, 0.0])
    cmd = horizontal_command(np.array([1.0, 2.0, 0.0]), v, np.array([1.0, 2.0, 3.0]), v, 0.7, on)
    assert (cmd.roll_rad, cmd.pitch_rad) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_step_yaw_is_rate_limited_and_takes_the_short_way():
    params = PlannerParams(yaw_rate_max_degps=45.0)
    yaw = step_yaw(math.radians(170.0), math.radians(-170.0), 0.1, params)
    assert math.degrees(yaw) == pytest.approx(174.5)
    yaw = step_yaw(math.radians(179.0), math.radians(-179.0), 1.0, params)
    assert math.degrees(yaw) == pytest.approx(-179.0)


def test_velocity_integral_accumulates_clamps_and_freezes_when_saturated():
    params = PlannerParams(velocity_gain_per_s=2.0, velocity_integral_gain_per_s2=1.0,
                           velocity_integral_max_mps2=0.05, rate_hz=100.0, accel_max_mps2=5.0)
    here = np.zeros(3)
    slow = np.array([-0.5, 0.0, 0.0])  # 0.5 m/s slower than the (zero) setpoint
    cmd = horizontal_command(here, np.zeros(3), here, slow, 0.0, params, np.zeros(2))
    assert cmd.a_sp_W_mps2 == pytest.approx([1.0, 0.0])  # the integral acts from the next step
    assert cmd.integral_W_mps2 == pytest.approx([0.005, 0.0])  # k_i e_v dt
    cmd = horizontal_command(here, np.zeros(3), here, slow, 0.0, params, cmd.integral_W_mps2)
    assert cmd.a_sp_W_mps2 == pytest.approx([1.005, 0.0])
    integral = cmd.integral_W_mps2
    for _ in range(100):
        integral = horizontal_command(here, np.zeros(3), here, slow, 0.0, params, integral).integral_W_mps2
    assert np.linalg.norm(integral) == pytest.approx(0.05)  # clamped
    fast = np.array([-10.0, 0.0, 0.0])  # the command saturates: no integration (anti-windup)
    cmd = horizontal_command(here, np.zeros(3), here, fast, 0.0, params, np.zeros(2))
    assert np.linalg.norm(cmd.a_sp_W_mps2) == pytest.approx(5.0)
    assert cmd.integral_W_mps2 == pytest.approx([0.0, 0.0])


def test_acceleration_feedforward_passes_through_when_matched():
    params = PlannerParams()
    v = np.array([2.0, 0.0, 0.0])
    a_ff = np.array([0.0, 1.5, 0.0])
    cmd = horizontal_command(np.zeros(3), v, np.zeros(3), v, 0.0, params, np.zeros(2), a_ff_W_mps2=a_ff)
    assert cmd.a_sp_W_mps2 == pytest.approx([0.0, 1.5])
    assert (cmd.roll_rad, cmd.pitch_rad) == pytest.approx(attitude_from_acceleration(0.0, 1.5, 0.0))
