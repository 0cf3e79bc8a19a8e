"""Physics of the quadrotor plant against analytic results."""

import math

import numpy as np
import pytest
from precland_common.core.rotations import quat_from_euler
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2, VehicleParams
from rover_sim.core.quadrotor import Disturbance, PlantParams, QuadrotorPlant, QuadState, tilt_deg

VEH = VehicleParams()
HOVER = VEH.mass_kg * GRAVITY_MPS2


def airborne(params=None, **state):
    params = params or PlantParams(linear_drag_per_s=0.0)
    s = QuadState(p_W_m=np.array([0.0, 0.0, 100.0]))
    for k, v in state.items():
        setattr(s, k, np.asarray(v, dtype=float))
    return QuadrotorPlant(params, s)


def test_hover_equilibrium_at_u1_equal_mg():
    plant = airborne(motor_forces_n=[HOVER / 4] * 4)
    for _ in range(800):  # 2 s
        s = plant.step([HOVER, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(s.p_W_m, [0.0, 0.0, 100.0], atol=1e-9)
    np.testing.assert_allclose(s.v_W_mps, 0.0, atol=1e-9)
    np.testing.assert_allclose(s.q_WB_xyzw, [0, 0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(plant.last_accel_W_mps2, 0.0, atol=1e-9)


def test_free_fall_follows_half_g_t_squared():
    plant = airborne(v_W_mps=[1.0, -2.0, 3.0])
    n = 400
    for _ in range(n):
        s = plant.step([0.0, 0.0, 0.0, 0.0])
    t = n / 400.0
    np.testing.assert_allclose(s.p_W_m, [t, -2 * t, 100.0 + 3 * t - 0.5 * GRAVITY_MPS2 * t * t], atol=1e-9)
    np.testing.assert_allclose(s.v_W_mps, [1.0, -2.0, 3.0 - GRAVITY_MPS2 * t], atol=1e-9)
    np.testing.assert_allclose(plant.last_accel_W_mps2, [0, 0, -GRAVITY_MPS2], atol=1e-9)


def test_linear_drag_relaxes_to_wind_speed():
    params = PlantParams(linear_drag_per_s=0.5)
    plant = airborne(params, motor_forces_n=[HOVER / 4] * 4)
    wind = Disturbance(wind_W_mps=np.array([3.0, 0.0, 0.0]))
    for _ in range(400):
        s = plant.step([HOVER, 0, 0, 0], wind)
    assert s.v_W_mps[0] == pytest.approx(3.0 * (1 - math.exp(-0.5 * 1.0)), rel=1e-8)


def test_motor_lag_is_first_order_with_time_constant():
    params = PlantParams(linear_drag_per_s=0.0, motor_time_constant_s=0.03)
    plant = airborne(params)
    f_cmd = 5.0
    for k in range(1, 41):
        s = plant.step([4 * f_cmd, 0, 0, 0])
        expected = f_cmd * (1.0 - math.exp(-k / 400.0 / 0.03))
        np.testing.assert_allclose(s.motor_forces_n, expected, rtol=1e-12)
    # 63 % after one time constant (12 steps = 0.03 s)
    plant = airborne(params)
    for _ in range(12):
        s = plant.step([4 * f_cmd, 0, 0, 0])
    assert s.motor_forces_n[0] / f_cmd == pytest.approx(1 - math.exp(-1), rel=1e-9)


def test_motor_forces_are_clipped_to_limits():
    plant = airborne()
    forces = plant.motor_commands([1000.0, 0, 0, 0])
    np.testing.assert_allclose(forces, VEH.motor_force_max_n)
    assert np.all(plant.motor_commands([-50.0, 0, 0, 0]) == VEH.motor_force_min_n)


def test_pure_torque_gives_inverse_inertia_times_torque():
    tau = np.array([0.05, -0.03, 0.01])
    u = np.array([HOVER, *tau])
    plant = airborne()
    f = plant.motor_commands(u)
    plant = airborne(motor_forces_n=f)
    dt = 1.0 / 400.0
    s = plant.step(u)
    # w(dt) = J^-1 tau dt + O(dt^2) gyroscopic terms (w starts at zero).
    np.testing.assert_allclose(s.w_B_radps, tau / VEH.inertia_kgm2 * dt, rtol=1e-4)
    # yaw torque is produced through c_d from the motor forces (eq. (1)).
    arm, cd = VEH.arm_length_m, VEH.force_to_torque_m
    np.testing.assert_allclose([arm * (f[1] - f[3]), arm * (f[2] - f[0]), cd * (-f[0] + f[1] - f[2] + f[3])],
                               tau, atol=1e-12)


def test_gyroscopic_coupling_of_eulers_equations():
    p, q, r = 2.0, -1.5, 0.7
    plant = airborne(w_B_radps=[p, q, r], motor_forces_n=[HOVER / 4] * 4)
    jx, jy, jz = VEH.inertia_kgm2
    expected = np.array([(jy - jz) / jx * q * r, (jz - jx) / jy * r * p, (jx - jy) / jz * p * q])
    s = plant.step([HOVER, 0, 0, 0])
    w_dot = (s.w_B_radps - [p, q, r]) * 400.0
    np.testing.assert_allclose(w_dot, expected, rtol=2e-2)
    # torque-free motion conserves |J w| and the rotational energy
    L0 = np.linalg.norm(VEH.inertia_kgm2 * [p, q, r])
    E0 = 0.5 * np.sum(VEH.inertia_kgm2 * np.square([p, q, r]))
    for _ in range(800):
        s = plant.step([HOVER, 0, 0, 0])
    w = s.w_B_radps
    assert np.linalg.norm(VEH.inertia_kgm2 * w) == pytest.approx(L0, rel=1e-8)
    assert 0.5 * np.sum(VEH.inertia_kgm2 * w * w) == pytest.approx(E0, rel=1e-8)
    assert np.linalg.norm(s.q_WB_xyzw) == pytest.approx(1.0, abs=1e-12)


def test_angular_acceleration_disturbance_adds_to_body_rates():
    plant = airborne(motor_forces_n=[HOVER / 4] * 4)
    d = Disturbance(ang_accel_B_radps2=np.array([0.2, -0.1, 0.3]), accel_z_mps2=0.5)
    for _ in range(40):
        s = plant.step([HOVER, 0, 0, 0], d)
    t = 0.1
    np.testing.assert_allclose(s.w_B_radps, np.array([0.2, -0.1, 0.3]) * t, rtol=1e-3)
    assert s.v_W_mps[2] == pytest.approx(0.5 * t, rel=1e-3)


def test_rk4_substeps_converge():
    u = np.array([HOVER * 1.05, 0.02, -0.01, 0.005])
    out = []
    for rate in (400.0, 800.0, 1600.0):
        plant = airborne(PlantParams(physics_rate_hz=rate, linear_drag_per_s=0.1))
        for _ in range(400):
            s = plant.step(u)
        out.append(s.p_W_m)
    assert np.max(np.abs(out[1] - out[2])) < 1e-6
    assert np.max(np.abs(out[0] - out[2])) < 1e-5


def test_physics_rate_must_be_whole_multiple_of_control_rate():
    with pytest.raises(ParameterError) as e:
        PlantParams(physics_rate_hz=1000.0, control_rate_hz=400.0)
    assert e.value.name == "physics_rate_hz"
    assert PlantParams(physics_rate_hz=1200.0).substeps == 3


def test_non_finite_wrench_is_refused():
    plant = airborne()
    with pytest.raises(ValueError):
        plant.step([math.nan, 0, 0, 0])


def test_rests_on_ground_and_lifts_off_only_above_weight():
    plant = QuadrotorPlant(PlantParams())
    assert plant.on_surface == "ground"
    for _ in range(400):
        s = plant.step([0.9 * HOVER, 0, 0, 0])
    assert plant.on_surface == "ground" and s.p_W_m[2] == 0.0
    for _ in range(400):
        s = plant.step([1.2 * HOVER, 0, 0, 0])
    assert plant.on_surface is None and s.p_W_m[2] > 0.1


def test_gentle_touchdown_rests_and_fast_one_crashes_and_freezes():
    plant = airborne(motor_forces_n=[HOVER / 4] * 4)
    plant.state = QuadState(p_W_m=np.array([0.0, 0.0, 0.05]), v_W_mps=np.array([0.0, 0.0, -0.5]),
                            motor_forces_n=np.full(4, HOVER / 4))
    for _ in range(100):
        plant.step([0.95 * HOVER, 0, 0, 0])
    assert plant.crash is None and plant.on_surface == "ground"
    ev = plant.contacts[0]
    # 0.05 m at ~0.5 m/s with a net downward acceleration of at most 0.05 g
    assert -0.55 < ev.vertical_speed_mps < -0.5

    plant = airborne(v_W_mps=[0.0, 0.0, -4.0])
    plant.state = QuadState(p_W_m=np.array([0.0, 0.0, 0.5]), v_W_mps=np.array([0.0, 0.0, -4.0]))
    for _ in range(100):
        plant.step([0.0, 0, 0, 0])
    assert plant.crash is not None and "touchdown at" in plant.crash.reason
    frozen = plant.state.p_W_m.copy()
    plant.step([2 * HOVER, 0, 0, 0])
    np.testing.assert_array_equal(plant.state.p_W_m, frozen)


def test_tilted_touchdown_is_a_tip_over():
    q = quat_from_euler(math.radians(40.0), 0.0, 0.0)
    plant = QuadrotorPlant(PlantParams(), QuadState(p_W_m=np.array([0.0, 0.0, 0.02]),
                                                   v_W_mps=np.array([0.0, 0.0, -0.3]), q_WB_xyzw=q))
    for _ in range(40):
        plant.step([0.0, 0, 0, 0])
    assert plant.crash is not None and "tip-over" in plant.crash.reason
    assert tilt_deg(q) == pytest.approx(40.0)
