"""The stock-FCU model (precland_bringup.fcu_attitude) on the simulator's plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from precland_bringup.fcu_attitude import (
    FcuAltitudeHold,
    FcuAltitudeParams,
    FcuAttitudeController,
    FcuAttitudeParams,
    FcuPathParams,
    FcuVehiclePath,
    RatePidGains,
    max_torques_nm,
    sqrt_controller,
    vertical_accel_W,
)
from precland_bringup.scenario import LandingScenario
from precland_common.core.rotations import euler_from_quat, quat_from_euler, rotation_from_quat
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2, Mixer, VehicleParams
from rover_sim.core.quadrotor import Disturbance, PlantParams, QuadrotorPlant, QuadState
from rover_sim.core.sensors import specific_force_B

VEHICLE = VehicleParams()
HOVER_N = VEHICLE.hover_thrust_n


def hovering_plant() -> QuadrotorPlant:
    pp = PlantParams(linear_drag_per_s=0.0)
    return QuadrotorPlant(pp, QuadState(p_W_m=np.array([0.0, 0.0, 100.0]),
                                        motor_forces_n=np.full(4, HOVER_N / 4.0)))


def fly_attitude(sp_euler_rad, seconds, params=None, ang_accel_B=(0.0, 0.0, 0.0)):
    """Euler angles (deg) per step of the plant flown by the FCU towards a constant setpoint."""
    params = FcuAttitudeParams() if params is None else params
    plant = hovering_plant()
    fcu = FcuAttitudeController(params, VEHICLE)
    q_sp = quat_from_euler(*sp_euler_rad)
    dist = Disturbance(ang_accel_B_radps2=np.array(ang_accel_B, dtype=float))
    tilt = math.cos(sp_euler_rad[0]) * math.cos(sp_euler_rad[1])
    out, us = [], []
    for _ in range(int(seconds * params.rate_hz)):
        s = plant.state
        u = fcu.update(q_sp, s.q_WB_xyzw, s.w_B_radps, HOVER_N / tilt)
        plant.step(u, dist)
        us.append(u)
        out.append(np.degrees(euler_from_quat(plant.state.q_WB_xyzw)))
    return np.array(out), np.array(us), fcu


def test_max_torques_follow_the_motor_factors():
    # '+' frame, factors +-0.5 of F_max: roll/pitch L F_max, yaw 2 c_d F_max.
    np.testing.assert_allclose(max_torques_nm(VEHICLE), [0.225 * 14.0, 0.225 * 14.0, 2 * 0.016 * 14.0])


def test_sqrt_controller_is_linear_then_square_root_and_never_overshoots_a_step():
    p, accel, dt = 4.5, 10.0, 0.0025
    linear = accel / p**2
    assert sqrt_controller(0.5 * linear, p, accel, dt) == pytest.approx(0.5 * linear * p)
    # Continuous at the boundary, square root beyond.
    assert sqrt_controller(linear * (1 + 1e-9), p, accel, dt) == pytest.approx(linear * p, rel=1e-6)
    big = 10 * linear
    assert sqrt_controller(big, p, accel, dt) == pytest.approx(math.sqrt(2 * accel * (big - linear / 2)))
    assert sqrt_controller(-big, p, accel, dt) == pytest.approx(-sqrt_controller(big, p, accel, dt))
    # A tiny error is closed within one step, not overshot.
    assert abs(sqrt_controller(1e-6, 1e6, accel, dt)) * dt <= 1e-6 + 1e-15


def _angle_between_deg(q_a, q_b) -> float:
    return math.degrees(2.0 * math.acos(min(1.0, abs(float(np.dot(q_a, q_b))))))


@pytest.mark.parametrize("shaping", [True, False])
def test_step_settles_thrust_axis_first_then_heading(shaping):
    sp = (math.radians(10.0), math.radians(-8.0), math.radians(20.0))
    euler, _, _ = fly_attitude(sp, 5.0, FcuAttitudeParams(input_shaping=shaping))
    q_sp = quat_from_euler(*sp)
    z_sp = rotation_from_quat(q_sp)[:, 2]
    t = np.arange(len(euler)) / 400.0
    qs = [quat_from_euler(*np.radians(e)) for e in euler]
    tilt_err = np.array([math.degrees(math.acos(min(1.0, float(rotation_from_quat(q)[:, 2] @ z_sp))))
                         for q in qs])
    full_err = np.array([_angle_between_deg(q, q_sp) for q in qs])
    assert np.all(tilt_err[t >= 1.0] < 0.5)  # tilt priority: the thrust axis first
    assert np.all(full_err[t >= 4.0] < 0.5)  # heading: ArduCopter's slow default yaw loop


@pytest.mark.parametrize("shaping", [True, False])
def test_roll_step_settles_without_large_overshoot(shaping):
    euler, _, _ = fly_attitude((math.radians(10.0), 0.0, 0.0), 3.0, FcuAttitudeParams(input_shaping=shaping))
    t = np.arange(len(euler)) / 400.0
    assert np.all(np.abs(euler[t >= 0.8, 0] - 10.0) < 0.2)
    assert euler[:, 0].max() < 10.5
    assert np.all(np.abs(euler[:, 1:]) < 0.2)


def test_integrator_removes_the_steady_state_error_of_a_constant_disturbance_torque():
    dist = (8.0, -6.0, 0.5)  # rad/s^2: 0.14 N m roll, 0.084 N m pitch, 0.011 N m yaw
    euler, _, _ = fly_attitude((0.0, 0.0, 0.0), 10.0, ang_accel_B=dist)
    assert np.all(np.abs(euler[-400:, :2]) < 0.02)  # last second, deg
    # Yaw: ATC_RAT_YAW_I 0.018 integrates slowly: with e the yaw error and i the integrator,
    # di/dt = I P_ang e and e = (d - i) / (P_rate P_ang) give a time constant P_rate / I = 10 s.
    assert abs(euler[-1, 2]) < 0.6 * abs(euler[1200, 2])
    # Without the integrators the same torque leaves an error: the test measures the I term.
    no_i = FcuAttitudeParams(roll_rate=RatePidGains(0.135, 0.0, 0.0036, 0.5),
                             pitch_rate=RatePidGains(0.135, 0.0, 0.0036, 0.5))
    euler_p, _, _ = fly_attitude((0.0, 0.0, 0.0), 10.0, params=no_i, ang_accel_B=dist)
    assert np.all(np.abs(euler_p[-400:, :2]) > 0.2)


def test_torque_and_motor_limits_hold_for_violent_setpoints():
    tau_max = max_torques_nm(VEHICLE)
    mixer = Mixer(VEHICLE)
    for sp in ((math.radians(80.0), 0.0, 0.0), (0.0, math.radians(-80.0), math.radians(170.0))):
        _, us, fcu = fly_attitude(sp, 2.0)
        assert np.all(np.abs(us[:, 1:]) <= tau_max + 1e-9)
        for u in us[::20]:
            assert not mixer.allocate(u).saturated  # what it returns is what the motors can make
        assert fcu.saturated_steps > 0  # the integrators were told


def test_never_a_nan_out_whatever_comes_in():
    fcu = FcuAttitudeController(FcuAttitudeParams(), VEHICLE)
    rng = np.random.default_rng(3)
    level = np.array([0.0, 0.0, 0.0, 1.0])
    bad = (np.nan, np.inf, -np.inf, 1e30, -1e30)
    for k in range(3000):
        q_sp = rng.normal(size=4)
        q = rng.normal(size=4)
        w = rng.normal(scale=20.0, size=3)
        collective = float(rng.uniform(-100.0, 200.0))
        if k % 7 == 0:
            w[rng.integers(3)] = bad[k % len(bad)]
        if k % 11 == 0:
            q_sp[rng.integers(4)] = bad[k % len(bad)]
        if k % 13 == 0:
            collective = bad[k % len(bad)]
        if k % 17 == 0:
            q = np.full(4, bad[k % len(bad)])
        with np.errstate(all="ignore"):
            u = fcu.update(q_sp / np.linalg.norm(q_sp), q / np.linalg.norm(q), w, collective)
        assert np.all(np.isfinite(u)), (k, u)
    fcu.reset()  # relaxed (a mode change), level input gives level hover thrust
    u = fcu.update(level, level, np.zeros(3), HOVER_N)
    np.testing.assert_allclose(u, [HOVER_N, 0.0, 0.0, 0.0], atol=1e-9)


def test_normalized_path_gives_the_dob_thrust_and_tracks_the_setpoint():
    path = FcuVehiclePath(FcuPathParams(mode="fcu_normalized"), VEHICLE, HOVER_N)
    level = np.array([0.0, 0.0, 0.0, 1.0])
    for u1 in (0.0, 10.0, HOVER_N, 50.0):  # the bridge's hover_throttle = the FCU's: u1 arrives as is
        path = FcuVehiclePath(FcuPathParams(mode="fcu_normalized"), VEHICLE, HOVER_N)
        u = path.step(np.array([u1, 0.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0, 0.0]), level, np.zeros(3),
                      np.array([0.0, 0.0, 3.0]), np.zeros(3), 0.0)
        assert u[0] == pytest.approx(u1)
    assert np.all(path.step(np.ones(4), None, level, np.zeros(3), np.zeros(3), np.zeros(3), 0.0) == 0.0)


def test_climb_rate_path_climbs_to_the_altitude_setpoint_without_steady_state_error():
    plant = hovering_plant()
    path = FcuVehiclePath(FcuPathParams(mode="fcu_climb_rate"), VEHICLE, HOVER_N)
    z_sp = 101.0
    dist = Disturbance(accel_z_mps2=-0.5)  # a constant push down: the acceleration integrator's job
    zs = []
    for _ in range(int(12.0 * 400)):
        s = plant.state
        accel_z = vertical_accel_W(s.q_WB_xyzw, specific_force_B(s.q_WB_xyzw, plant.last_accel_W_mps2))
        u = path.step(np.zeros(4), np.array([z_sp, 0.0, 0.0, 0.0]), s.q_WB_xyzw, s.w_B_radps, s.p_W_m,
                      s.v_W_mps, accel_z)
        plant.step(u, dist)
        zs.append(plant.state.p_W_m[2])
    zs = np.array(zs)
    assert np.all(zs <= z_sp + 0.1)
    assert np.all(np.abs(zs[-400:] - z_sp) < 0.02)


def test_altitude_hold_throttle_stays_in_range_and_hovers_at_zero_rate():
    hold = FcuAltitudeHold(FcuAltitudeParams(), hover_throttle=0.47, rate_hz=400.0)
    assert hold.update(0.0, 10.0, 0.0, 0.0, 1.0) == pytest.approx(0.47)
    for v in (-100.0, 100.0):
        assert 0.0 <= hold.update(v, 10.0, -v, -GRAVITY_MPS2, 0.2) <= 1.0


def test_scenario_vehicle_path_default_and_checked():
    assert LandingScenario().vehicle_path == "dob"
    assert LandingScenario(vehicle_path="fcu_climb_rate").vehicle_path == "fcu_climb_rate"
    with pytest.raises(ParameterError):
        LandingScenario(vehicle_path="torque")
    with pytest.raises(ParameterError):
        FcuPathParams(mode="dob")
