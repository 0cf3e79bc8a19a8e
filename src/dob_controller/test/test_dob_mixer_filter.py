"""The setpoint reference filter (the mixer is precland_common's, tested there)."""

import math

import numpy as np
import pytest
from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams, expm
from precland_common.core.vehicle import VehicleParams

VEHICLE = VehicleParams()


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
