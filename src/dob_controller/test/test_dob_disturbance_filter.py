"""dob.disturbance_filter_hz: the low-pass on the d_hat the control law cancels (core/dob.py docstring)."""

import math

import numpy as np
import pytest
from dob_controller.core.dob import DobController, DobGains, model_terms, sliding_terms, tracking_error
from dob_controller.core.types import AltAttState, Reference
from dob_controller.settings import build_settings
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import VehicleParams

UNSATURATED = VehicleParams(mass_kg=20.0, motor_force_max_n=1e6)
HOVER = AltAttState(np.array([2.0, 0.0, 0.0, 0.0]), np.zeros(4))


def _fly(ctrl, state, ref, d_fn, t_end_s):
    """The controller's own model eq. (4), 20 substeps per control step; (t, output) per step."""
    xi, xi_dot = state.xi.copy(), state.xi_dot.copy()
    hist = []
    for i in range(int(round(t_end_s / ctrl.dt_s))):
        t = i * ctrl.dt_s
        out = ctrl.update(AltAttState(xi, xi_dot), ref)
        hist.append((t, out))
        h = ctrl.dt_s / 20
        for j in range(20):
            f, b = model_terms(AltAttState(xi, xi_dot), ctrl.vehicle, "paper")
            acc = f + b @ out.u + d_fn(t + j * h)
            xi = xi + h * xi_dot
            xi_dot = xi_dot + h * acc
    return hist


def test_off_is_the_paper_law_bit_for_bit():
    """A channel whose cutoff is 0 cancels d_hat itself: eq. (15) exactly as without the filter."""
    rng = np.random.default_rng(4)
    gains = DobGains(disturbance_filter_hz=(0.0, 0.0, 0.0, 0.0), attitude_model="paper", actuator_lag_s=0.0)
    ctrl = DobController(UNSATURATED, gains)
    lam, k = np.array(gains.lambda_per_s), np.array(gains.k_per_s)
    for _ in range(200):
        state = AltAttState(HOVER.xi + rng.normal(0, 0.05, 4), rng.normal(0, 0.1, 4))
        ref = Reference.constant(HOVER.xi)
        out = ctrl.update(state, ref)
        assert np.array_equal(out.disturbance_compensation, out.disturbance_estimate)
        e = tracking_error(state.xi, ref.xi)
        sigma, zeta = sliding_terms(e, state.xi_dot - ref.xi_dot, lam, gains.normalisation)
        f, b = model_terms(state, UNSATURATED, "paper")
        paper = np.diag(1.0 / np.diag(b)) @ (-k * sigma - zeta - f + ref.xi_ddot - out.disturbance_estimate)
        np.testing.assert_allclose(out.u_requested, paper, rtol=1e-12, atol=1e-12)


def test_a_disturbance_step_reaches_the_control_through_two_first_order_lags():
    """d_c of a step d: d (1 - (Gamma e^-wt - w e^-Gamma t) / (Gamma - w)), w = 2 pi f_c; mean delay
    1/Gamma + 1/w; the observer's own d_hat is not slowed."""
    fc, gamma = 2.0, 60.0
    gains = DobGains(gamma_per_s=(gamma, 120.0, 120.0, 120.0), disturbance_filter_hz=(fc, 0.0, 0.0, 0.0),
                     attitude_model="paper", actuator_lag_s=0.0)
    d = np.array([1.5, 0.0, 0.0, 0.0])
    hist = _fly(DobController(UNSATURATED, gains), HOVER, Reference.constant(HOVER.xi), lambda t: d, 1.5)
    w = 2 * math.pi * fc
    for t, out in hist[20::20]:
        expected = d[0] * (1 - (gamma * math.exp(-w * t) - w * math.exp(-gamma * t)) / (gamma - w))
        assert out.disturbance_compensation[0] == pytest.approx(expected, abs=0.03 * d[0])
        assert out.disturbance_estimate[0] == pytest.approx(d[0] * (1 - math.exp(-gamma * t)), abs=0.03)
    # The mean delay: the area between the step and the response, over the step.
    dt = hist[1][0] - hist[0][0]
    area = sum(d[0] - out.disturbance_compensation[0] for _, out in hist) * dt / d[0]
    assert area == pytest.approx(1 / gamma + 1 / w, rel=0.05)


def test_the_closed_loop_keeps_zero_steady_state_error_with_the_filter():
    gains = DobGains(disturbance_filter_hz=(2.0, 5.0, 5.0, 5.0), attitude_model="paper", actuator_lag_s=0.0)
    d = np.array([0.7, 0.3, -0.4, 0.2])
    start = AltAttState(np.array([1.0, 0.1, -0.1, 0.3]), np.zeros(4))
    ref = Reference.constant([2.0, 0.0, 0.05, -0.2])
    hist = _fly(DobController(UNSATURATED, gains), start, ref, lambda t: d, 8.0)
    assert np.max(np.abs(hist[-1][1].tracking_error)) < 2e-3


def test_velocity_noise_no_longer_reaches_u1_through_gamma():
    """White noise (sigma_n) on the measured z_dot at hover. Off: u1 = m (K + Gamma + Lambda) n, the
    Gamma sigma of d_hat passed straight on. On: m (K + Lambda) n plus Gamma n through the
    filter, whose output variance for white input is alpha / (2 - alpha) of it (alpha its step gain)."""
    vehicle = VehicleParams()
    rng = np.random.default_rng(1)
    sigma_n = 0.02
    noise = rng.normal(0.0, sigma_n, 8000)

    def u1_std(hz):
        ctrl = DobController(vehicle, DobGains(disturbance_filter_hz=(hz, 0.0, 0.0, 0.0)))
        u1 = [ctrl.update(AltAttState(HOVER.xi, np.array([n, 0.0, 0.0, 0.0])),
                          Reference.constant(HOVER.xi)).u[0] for n in noise]
        return float(np.std(u1[400:]))

    g = DobGains()
    k, gamma, lam = g.k_per_s[0], g.gamma_per_s[0], g.lambda_per_s[0]
    alpha = 1.0 - math.exp(-2.0 * math.pi * 2.0 / g.rate_hz)
    off, on = u1_std(0.0), u1_std(2.0)
    assert off == pytest.approx(vehicle.mass_kg * (k + gamma + lam) * sigma_n, rel=0.1)
    expected_on = vehicle.mass_kg * sigma_n * math.sqrt((k + lam) ** 2 + gamma ** 2 * alpha / (2 - alpha))
    assert on == pytest.approx(expected_on, rel=0.1)
    assert on < off / 4


def test_a_live_cutoff_change_keeps_the_compensation_continuous():
    d = np.array([1.0, 0.0, 0.0, 0.0])
    ref = Reference.constant(HOVER.xi)
    ctrl = DobController(UNSATURATED, DobGains(disturbance_filter_hz=(2.0, 0.0, 0.0, 0.0)))
    hist = _fly(ctrl, HOVER, ref, lambda t: d, 0.1)
    ctrl_same = DobController(UNSATURATED, DobGains(disturbance_filter_hz=(2.0, 0.0, 0.0, 0.0)))
    _fly(ctrl_same, HOVER, ref, lambda t: d, 0.1)
    before = hist[-1][1].disturbance_compensation[0]
    ctrl.set_gains(DobGains(disturbance_filter_hz=(8.0, 0.0, 0.0, 0.0)))
    state = AltAttState(HOVER.xi + np.array([0.01, 0, 0, 0]), np.zeros(4))
    changed, same = ctrl.update(state, ref), ctrl_same.update(state, ref)
    np.testing.assert_array_equal(changed.disturbance_estimate, same.disturbance_estimate)  # d_hat kept
    # The filter moves on from where it was, at its new rate: no jump.
    step = changed.disturbance_estimate[0] - before
    alpha_new = 1.0 - math.exp(-2.0 * math.pi * 8.0 / 400.0)
    assert changed.disturbance_compensation[0] == pytest.approx(before + alpha_new * step, rel=1e-12)


@pytest.mark.parametrize(("value", "name"), [
    ((2.0, -1.0, 0.0, 0.0), "disturbance_filter_hz[1]"),
    ((2.0, 0.0, 0.0), "disturbance_filter_hz"),
    ((200.0, 0.0, 0.0, 0.0), "disturbance_filter_hz[0]"),  # the Nyquist rate of 400 Hz
    ((math.nan, 0.0, 0.0, 0.0), "disturbance_filter_hz[0]"),
])
def test_bad_cutoffs_name_the_parameter(value, name):
    with pytest.raises(ParameterError) as err:
        DobGains(disturbance_filter_hz=value)
    assert err.value.name == name
    assert name in str(err.value)


def test_the_ros_parameter_is_validated_and_checked_against_the_rate():
    settings = build_settings({"dob.disturbance_filter_hz": [5.0, 0.0, 0.0, 0.0]})
    assert settings.dob.disturbance_filter_hz == (5.0, 0.0, 0.0, 0.0)
    with pytest.raises(ParameterError) as err:
        build_settings({"rate_hz": 100.0, "dob.gamma_per_s": [60.0, 60.0, 60.0, 60.0],
                        "dob.disturbance_filter_hz": [60.0, 0.0, 0.0, 0.0]})
    assert err.value.name.endswith("disturbance_filter_hz[0]")
