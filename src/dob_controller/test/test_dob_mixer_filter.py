"""Mixer (eq. (1) and its inverse with saturation) and the reference filter."""

import math

import numpy as np
import pytest
from dob_controller.core.model import Mixer, VehicleParams, mixing_matrix
from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams, expm
from dob_controller.core.rotations import (
    body_rates_from_euler_rates,
    euler_from_quat,
    euler_rates_from_body_rates,
    quat_from_euler,
    rotation_from_euler,
)

VEHICLE = VehicleParams()


def test_mixing_matrix_is_eq1():
    L, cd = VEHICLE.arm_length_m, VEHICLE.force_to_torque_m
    forces = np.array([1.0, 2.0, 3.0, 4.0])
    u = mixing_matrix(L, cd) @ forces
    np.testing.assert_allclose(u, [10.0, L * (2 - 4), L * (3 - 1), cd * (-1 + 2 - 3 + 4)])


def test_allocation_round_trip_when_feasible():
    mixer = Mixer(VEHICLE)
    rng = np.random.default_rng(0)
    for _ in range(50):
        forces = rng.uniform(1.0, 12.0, 4)
        u = mixer.forces_to_wrench(forces)
        alloc = mixer.allocate(u)
        assert not alloc.saturated
        np.testing.assert_allclose(alloc.motor_forces_n, forces, atol=1e-9)
        np.testing.assert_allclose(alloc.u_achieved, u, atol=1e-9)


def test_saturation_keeps_motors_in_limits_and_sacrifices_yaw_first():
    mixer = Mixer(VEHICLE)
    u = np.array([30.0, 0.5, -0.4, 2.0])  # yaw far beyond what the motors can give
    alloc = mixer.allocate(u)
    assert alloc.saturated
    assert np.all(alloc.motor_forces_n >= VEHICLE.motor_force_min_n - 1e-12)
    assert np.all(alloc.motor_forces_n <= VEHICLE.motor_force_max_n + 1e-12)
    np.testing.assert_allclose(alloc.u_achieved[:3], u[:3], atol=1e-9)  # thrust, roll, pitch kept
    assert 0.0 < alloc.u_achieved[3] < u[3]  # yaw reduced, same sign


def test_roll_pitch_before_thrust_at_full_throttle():
    mixer = Mixer(VEHICLE)
    u = np.array([4 * VEHICLE.motor_force_max_n, 0.8, 0.0, 0.0])
    alloc = mixer.allocate(u)
    assert alloc.u_achieved[1] == pytest.approx(0.8)  # roll torque fully kept
    assert alloc.u_achieved[0] < u[0]  # collective gives way
    assert np.all(alloc.motor_forces_n <= VEHICLE.motor_force_max_n + 1e-12)


def test_infeasible_roll_is_scaled_within_limits():
    mixer = Mixer(VEHICLE)
    u = np.array([26.0, 10.0, 0.0, 0.0])  # needs a 89 N spread; the motors give 14 N
    alloc = mixer.allocate(u)
    span = VEHICLE.motor_force_max_n - VEHICLE.motor_force_min_n
    assert alloc.u_achieved[1] == pytest.approx(VEHICLE.arm_length_m * span)
    assert np.all(alloc.motor_forces_n >= -1e-12)


def test_thrust_beyond_max_saturates_every_motor():
    alloc = Mixer(VEHICLE).allocate(np.array([100.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(alloc.motor_forces_n, VEHICLE.motor_force_max_n)


def test_expm_matches_closed_form_rotation():
    a = np.array([[0.0, -2.0], [2.0, 0.0]])
    np.testing.assert_allclose(expm(a), [[math.cos(2), -math.sin(2)], [math.sin(2), math.cos(2)]],
                               atol=1e-12)


def test_reference_filter_derivatives_are_consistent_and_step_has_no_overshoot():
    params = ReferenceFilterParams(bandwidth_radps=(4.0, 30.0, 30.0, 10.0), rate_hz=400.0)
    filt = ReferenceFilter(params)
    filt.update([0.0, 0.0, 0.0, 0.0])
    refs = [filt.update([3.0, 0.2, -0.1, 1.0]) for _ in range(2000)]
    r = np.array([x.xi for x in refs])
    rd = np.array([x.xi_dot for x in refs])
    rdd = np.array([x.xi_ddot for x in refs])
    dt = 1.0 / 400.0
    np.testing.assert_allclose(np.gradient(r, dt, axis=0)[5:-5], rd[5:-5], atol=2e-3)
    np.testing.assert_allclose(np.gradient(rd, dt, axis=0)[5:-5], rdd[5:-5], rtol=1e-2, atol=5e-2)
    np.testing.assert_allclose(r[-1], [3.0, 0.2, -0.1, 1.0], atol=1e-4)
    assert np.all(np.diff(r[:, 0]) >= -1e-12) and r[:, 0].max() <= 3.0 + 1e-9  # monotone, critically damped
    # Acceleration starts from zero: a step setpoint puts no step into u.
    assert abs(rdd[0, 0]) < 0.05 * rdd[:, 0].max()
    # Lag of a ramp is 3 / w for a triple pole at -w.
    ramp = ReferenceFilter(params)
    for k in range(4000):
        out = ramp.update([0.5 * k * dt, 0.0, 0.0, 0.0])
    assert 0.5 * 3999 * dt - out.xi[0] == pytest.approx(0.5 * 3.0 / 4.0, rel=0.01)


def test_reference_filter_turns_yaw_the_short_way():
    filt = ReferenceFilter(ReferenceFilterParams())
    filt.update([0.0, 0.0, 0.0, math.radians(179.0)])
    for _ in range(2000):
        out = filt.update([0.0, 0.0, 0.0, math.radians(-179.0)])
        assert abs(out.xi[3]) > math.radians(178.0) - 1e-9  # never swings through zero
    assert abs(abs(out.xi[3]) - math.radians(179.0)) < 1e-3


def test_rotation_conventions():
    rng = np.random.default_rng(1)
    for _ in range(20):
        euler = rng.uniform([-1.2, -1.2, -3.1], [1.2, 1.2, 3.1])
        q = quat_from_euler(*euler)
        np.testing.assert_allclose(euler_from_quat(q), euler, atol=1e-12)
        rates = rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(
            body_rates_from_euler_rates(euler, euler_rates_from_body_rates(euler, rates)), rates, atol=1e-12)
    # Eq. (2): body z axis in the world for R = Rz Ry Rx.
    phi, theta, psi = 0.2, -0.3, 0.7
    z_B = rotation_from_euler(phi, theta, psi)[:, 2]
    np.testing.assert_allclose(z_B, [
        math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
        math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
        math.cos(phi) * math.cos(theta)], atol=1e-12)
