"""Unit tests of the controller core against analytic results (no ROS)."""

import math

import numpy as np
import pytest
from dob_controller.core.dob import DobController, DobGains, model_terms, sliding_terms
from dob_controller.core.pid import PidController, PidGains
from dob_controller.core.types import AltAttState, Reference
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2, VehicleParams

# Heavy, with unlimited motors: the collective dominates and no rotor hits its floor.
UNSATURATED = VehicleParams(mass_kg=20.0, motor_force_max_n=1e6)


def _random_case(rng):
    # Altitude terms kept small enough that the requested thrust stays positive.
    span = np.array([0.2, 0.6, 0.6, 0.6])
    xi = np.array([1.5, *rng.uniform(-0.4, 0.4, 3)])
    xi_dot = rng.uniform(-1, 1, 4) * span
    ref = Reference(xi + rng.uniform(-1, 1, 4) * span, rng.uniform(-1, 1, 4) * span,
                    rng.uniform(-1, 1, 4) * span)
    return AltAttState(xi, xi_dot), ref


def _sigma(e, e_dot, lam, normalisation):
    return sliding_terms(e, e_dot, lam, normalisation)[0]


@pytest.mark.parametrize("normalisation", ["per_channel", "vector"])
@pytest.mark.parametrize("attitude_model", ["paper", "rigid_body"])
def test_sigma_dot_equals_minus_k_sigma_plus_d_tilde(normalisation, attitude_model):
    """Along eq. (4) under control law (15): sigma_dot = -K sigma + d - d_hat, eq. (19)."""
    rng = np.random.default_rng(3)
    gains = DobGains(lambda_per_s=(1.1, 0.9, 1.2, 1.0), k_per_s=(9.0, 11.0, 10.0, 12.0),
                     gamma_per_s=(2.0, 1.5, 1.0, 0.5),  # small d_hat keeps u1 > 0: no saturation
                     normalisation=normalisation, attitude_model=attitude_model)
    lam, k = np.array(gains.lambda_per_s), np.array(gains.k_per_s)
    for _ in range(20):
        state, ref = _random_case(rng)
        d = rng.uniform(-1, 1, 4)
        ctrl = DobController(UNSATURATED, gains)
        out = ctrl.update(state, ref)
        assert not out.allocation.saturated
        f, b = model_terms(state, UNSATURATED, attitude_model)
        xi_ddot = f + b @ out.u + d
        # Central difference of sigma along the trajectory through (xi, xi_dot, xi_ddot).
        h = 1e-5
        sig = []
        for s in (-h, h):
            e = (state.xi + s * state.xi_dot + 0.5 * s * s * xi_ddot) - (
                ref.xi + s * ref.xi_dot + 0.5 * s * s * ref.xi_ddot)
            e_dot = (state.xi_dot + s * xi_ddot) - (ref.xi_dot + s * ref.xi_ddot)
            sig.append(_sigma(e, e_dot, lam, normalisation))
        sigma_dot = (sig[1] - sig[0]) / (2 * h)
        sigma = _sigma(state.xi - ref.xi, state.xi_dot - ref.xi_dot, lam, normalisation)
        expected = -k * sigma + (d - out.disturbance_estimate)
        np.testing.assert_allclose(sigma_dot, expected, atol=1e-6)


def test_paper_eq16_is_wrong_for_the_vector_normalisation():
    """The printed zeta = Lambda e_dot n^-3/2 is not d/dt of Lambda e n^-1/2 when n couples channels."""
    e = np.array([0.5, -0.3, 0.2, 0.1])
    e_dot = np.array([0.2, 0.4, -0.1, 0.3])
    lam = np.ones(4)
    _, zeta_exact = sliding_terms(e, e_dot, lam, "vector")
    n = e @ e + 1
    zeta_paper = lam * e_dot * n ** -1.5
    h = 1e-6
    numeric = ((e + h * e_dot) / math.sqrt((e + h * e_dot) @ (e + h * e_dot) + 1)
               - (e - h * e_dot) / math.sqrt((e - h * e_dot) @ (e - h * e_dot) + 1)) / (2 * h)
    np.testing.assert_allclose(zeta_exact, numeric, atol=1e-8)
    assert np.max(np.abs(zeta_paper - numeric)) > 0.05


def _integrate_model(ctrl, state, ref, d_fn, t_end_s, attitude_model="paper"):
    """Fly the controller's own model eq. (4) (exact dynamics for it), 20 substeps per control step."""
    xi, xi_dot = state.xi.copy(), state.xi_dot.copy()
    hist = []
    n = int(round(t_end_s / ctrl.dt_s))
    for i in range(n):
        t = i * ctrl.dt_s
        out = ctrl.update(AltAttState(xi, xi_dot), ref)
        hist.append((t, d_fn(t) - out.disturbance_estimate, out.tracking_error))
        h = ctrl.dt_s / 20
        for j in range(20):
            f, b = model_terms(AltAttState(xi, xi_dot), ctrl.vehicle, attitude_model)
            acc = f + b @ out.u + d_fn(t + j * h)
            xi = xi + h * xi_dot
            xi_dot = xi_dot + h * acc
    return hist


def test_observer_converges_to_constant_disturbance_at_rate_gamma():
    gamma = np.array([8.0, 12.0, 16.0, 10.0])
    gains = DobGains(gamma_per_s=tuple(gamma), attitude_model="paper", actuator_lag_s=0.0)
    ctrl = DobController(UNSATURATED, gains)
    d = np.array([1.0, -2.0, 1.5, 0.8])
    hover = AltAttState(np.array([2.0, 0.0, 0.0, 0.0]), np.zeros(4))
    hist = _integrate_model(ctrl, hover, Reference.constant(hover.xi), lambda t: d, 0.4)
    d_tilde0 = hist[0][1]
    np.testing.assert_allclose(d_tilde0, d, atol=1e-12)  # d_hat starts at zero
    for t, d_tilde, _ in hist[40::40]:  # every 0.1 s
        predicted = d * np.exp(-gamma * t)
        np.testing.assert_allclose(d_tilde, predicted, rtol=0.08, atol=1e-3)


def test_closed_loop_on_model_tracks_with_zero_steady_state_error():
    ctrl = DobController(UNSATURATED, DobGains(attitude_model="paper", actuator_lag_s=0.0))
    d = np.array([0.7, 0.3, -0.4, 0.2])
    start = AltAttState(np.array([1.0, 0.1, -0.1, 0.3]), np.zeros(4))
    ref = Reference.constant([2.0, 0.0, 0.05, -0.2])
    hist = _integrate_model(ctrl, start, ref, lambda t: d, 8.0)
    assert np.max(np.abs(hist[-1][2])) < 2e-3


def test_dob_thrust_in_hover_is_weight_over_tilt():
    ctrl = DobController(UNSATURATED, DobGains(attitude_model="paper"))
    tilt = 0.3
    state = AltAttState(np.array([2.0, tilt, 0.0, 0.0]), np.zeros(4))
    out = ctrl.update(state, Reference.constant(state.xi))
    assert out.u[0] == pytest.approx(UNSATURATED.mass_kg * GRAVITY_MPS2 / math.cos(tilt), rel=1e-9)


@pytest.mark.parametrize("field, value, name", [
    ("gamma_per_s", (60.0, 400.0, 60.0, 60.0), "gamma_per_s[1]"),
    ("k_per_s", (10.0, 10.0, 0.0, 10.0), "k_per_s[2]"),
    ("lambda_per_s", (-1.0, 1.0, 1.0, 1.0), "lambda_per_s[0]"),
    ("lambda_per_s", (1.0, 1.0, 1.0), "lambda_per_s"),
    ("normalisation", "both", "normalisation"),
    ("attitude_model", "euler", "attitude_model"),
    ("actuator_lag_s", -0.01, "actuator_lag_s"),
])
def test_invalid_gains_name_the_parameter(field, value, name):
    with pytest.raises(ParameterError) as err:
        DobGains(**{field: value})
    assert err.value.name == name
    assert name in str(err.value)


def test_gamma_dt_limit_depends_on_rate():
    DobGains(gamma_per_s=(60.0, 300.0, 300.0, 300.0), rate_hz=400.0)
    with pytest.raises(ParameterError, match="Gamma"):
        DobGains(gamma_per_s=(60.0, 300.0, 300.0, 300.0), rate_hz=250.0)


@pytest.mark.parametrize("field", ["mass_kg", "inertia_x_kgm2", "inertia_z_kgm2", "arm_length_m"])
def test_invalid_vehicle_names_the_parameter(field):
    with pytest.raises(ParameterError) as err:
        VehicleParams(**{field: 0.0})
    assert err.value.name == field


def test_supervisor_idle_hold_track():
    from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams
    from dob_controller.core.supervisor import HOLD, IDLE, TRACK, ControlSupervisor

    sup = ControlSupervisor(DobController(VehicleParams(), DobGains()),
                            ReferenceFilter(ReferenceFilterParams()), setpoint_timeout_s=0.5)
    state = AltAttState(np.array([1.0, 0.05, -0.02, 0.3]), np.zeros(4))
    idle = sup.step(state, 0.0, None, None)
    assert idle.mode == IDLE and np.all(idle.u == 0.0)
    sp = np.array([2.0, 0.2, 0.1, 0.5])
    track = sup.step(state, 0.1, sp, 0.1)
    assert track.mode == TRACK
    # The reference starts at the measured state: no jump to the setpoint.
    assert abs(sup.reference.current().xi[0] - 1.0) < 1e-3
    hold = sup.step(state, 0.7, sp, 0.1)
    assert hold.mode == HOLD and hold.setpoint_age_s == pytest.approx(0.6)
    for _ in range(4000):
        out = sup.step(state, 1.0, sp, 0.1)
    # Held target: last altitude and yaw, level attitude.
    np.testing.assert_allclose(sup.reference.current().xi, [2.0, 0.0, 0.0, 0.5], atol=1e-6)
    assert out.mode == HOLD
    with pytest.raises(ParameterError, match="setpoint_timeout_s"):
        ControlSupervisor(sup.controller, sup.reference, 0.0)


def _fly_with_gain_change(rebase: bool):
    """Fly the model under a moving disturbance; change Lambda, K and Gamma at t = 1 s."""
    ctrl = DobController(UNSATURATED, DobGains(attitude_model="paper", actuator_lag_s=0.0))
    new = DobGains(lambda_per_s=(1.5, 6.0, 6.0, 6.0), k_per_s=(14.0, 30.0, 30.0, 30.0),
                   gamma_per_s=(90.0, 180.0, 180.0, 180.0), attitude_model="paper", actuator_lag_s=0.0)

    def d_fn(t):
        return np.array([0.8, 0.5, -0.4, 0.3]) * (1.0 + 0.5 * math.sin(2.0 * math.pi * t))

    xi, xi_dot = np.array([2.0, 0.0, 0.0, 0.0]), np.zeros(4)
    ref = Reference.constant([2.0, 0.05, -0.05, 0.1])
    d_hat, n_change = [], int(round(1.0 / ctrl.dt_s))
    for i in range(2 * n_change):
        t = i * ctrl.dt_s
        if i == n_change:
            if rebase:
                ctrl.set_gains(new)
            else:  # what swapping the gains alone would do
                ctrl._set(new)
        out = ctrl.update(AltAttState(xi, xi_dot), ref)
        d_hat.append(out.disturbance_estimate.copy())
        h = ctrl.dt_s / 20
        for j in range(20):
            f, b = model_terms(AltAttState(xi, xi_dot), ctrl.vehicle, "paper")
            acc = f + b @ out.u + d_fn(t + j * h)
            xi, xi_dot = xi + h * xi_dot, xi_dot + h * acc
    return np.array(d_hat), n_change, d_fn, ctrl


def test_a_live_gain_change_keeps_the_disturbance_estimate_continuous():
    d_hat, k, d_fn, ctrl = _fly_with_gain_change(rebase=True)
    steps = np.abs(np.diff(d_hat, axis=0))
    usual = steps[k - 100:k - 1].max(axis=0)  # largest step-to-step change in the 0.25 s before
    # The new observer (1.5x Gamma, 1.5x Lambda, the command of the new K) takes a slightly larger
    # first step (measured: up to 1.5x the usual one, < 0.01 m/s^2 or rad/s^2, ~1 % of d);
    # swapping the gains without re-basing mu jumps 16-265x (asserted below).
    assert np.all(steps[k - 1] <= 2.0 * usual), (steps[k - 1], usual)
    assert np.all(steps[k:k + 100].max(axis=0) <= 2.0 * usual)  # and no transient after it
    # The new gains are in effect, and the estimate keeps tracking d (faster, with the larger Gamma).
    assert ctrl.gains.gamma_per_s[0] == 90.0
    t_end = (len(d_hat) - 1) * ctrl.dt_s
    np.testing.assert_allclose(d_hat[-1], d_fn(t_end), atol=0.05)
    # Without re-basing mu the same change steps d_hat by Delta(Gamma sigma): the test above can fail.
    jumped, k2, _, _ = _fly_with_gain_change(rebase=False)
    jumps = np.abs(jumped[k2] - jumped[k2 - 1])
    assert np.all(jumps > 10.0 * np.abs(np.diff(jumped, axis=0))[k2 - 100:k2 - 1].max(axis=0))


def test_gain_changes_cannot_change_the_controller_structure():
    ctrl = DobController(UNSATURATED, DobGains())
    for field in ({"rate_hz": 200.0}, {"normalisation": "vector"}, {"attitude_model": "paper"}):
        with pytest.raises(ValueError, match=next(iter(field))):
            ctrl.set_gains(DobGains(**field))


def test_pid_gain_change_keeps_the_integrators_and_the_filter_keeps_its_reference():
    from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams
    from dob_controller.core.supervisor import ControlSupervisor

    sup = ControlSupervisor(PidController(VehicleParams(), PidGains()),
                            ReferenceFilter(ReferenceFilterParams()), setpoint_timeout_s=0.5)
    state = AltAttState(np.array([1.5, 0.02, -0.01, 0.1]), np.zeros(4))
    sp = np.array([2.0, 0.0, 0.0, 0.0])
    for k in range(400):
        sup.step(state, k * 0.0025, sp, k * 0.0025)
    integral = sup.controller._integral.copy()
    ref = sup.reference.current()
    assert np.abs(integral).max() > 0.01  # something to keep
    sup.apply(PidGains(rate_p_per_s=(5.0, 30.0, 30.0, 18.0)),
              ReferenceFilterParams(bandwidth_radps=(3.0, 30.0, 30.0, 15.0)), 0.7)
    np.testing.assert_array_equal(sup.controller._integral, integral)
    now = sup.reference.current()
    np.testing.assert_array_equal(now.xi, ref.xi)
    np.testing.assert_array_equal(now.xi_dot, ref.xi_dot)
    assert sup.controller.gains.rate_p_per_s[0] == 5.0 and sup.setpoint_timeout_s == 0.7
    # A narrower clamp clips the kept integrator to it instead of resetting it.
    sup.controller.set_gains(PidGains(integrator_limit=(0.001, 5.0, 5.0, 3.0)))
    assert abs(sup.controller._integral[0]) == pytest.approx(min(abs(integral[0]), 0.001))


def test_a_reference_bandwidth_the_rate_cannot_represent_is_refused_and_nothing_changes():
    from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams
    from dob_controller.core.supervisor import ControlSupervisor

    with pytest.raises(ParameterError, match=r"bandwidth_radps\[1\]"):
        ReferenceFilterParams(bandwidth_radps=(4.0, 1e110, 40.0, 20.0))
    sup = ControlSupervisor(DobController(VehicleParams(), DobGains()),
                            ReferenceFilter(ReferenceFilterParams()), 0.5)
    gains_before = sup.controller.gains
    bad = ReferenceFilterParams.__new__(ReferenceFilterParams)  # past validation, as a bug would be
    object.__setattr__(bad, "bandwidth_radps", (4.0, 1e110, 40.0, 20.0))
    object.__setattr__(bad, "rate_hz", 400.0)
    with pytest.raises((ValueError, OverflowError, FloatingPointError)):
        sup.apply(DobGains(k_per_s=(11.0, 20.0, 20.0, 20.0)), bad, 0.5)
    assert sup.controller.gains is gains_before  # the apply failed before changing anything


def test_a_non_finite_observer_state_is_reset_and_never_reaches_the_command():
    from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams
    from dob_controller.core.supervisor import ControlSupervisor

    sup = ControlSupervisor(DobController(VehicleParams(), DobGains()),
                            ReferenceFilter(ReferenceFilterParams()), 0.5)
    state = AltAttState(np.array([2.0, 0.0, 0.0, 0.0]), np.zeros(4))
    sp = np.array([2.0, 0.0, 0.0, 0.0])
    for k in range(100):
        sup.step(state, k * 0.0025, sp, k * 0.0025)
    sup.controller._obs.mu[1] = np.nan  # what one overflowing input used to leave behind
    step = sup.step(state, 0.25, sp, 0.25)
    assert step.reset and sup.nonfinite_resets == 1
    assert np.all(np.isfinite(step.u)) and np.all(np.isfinite(step.disturbance_estimate))
    assert step.u[0] == pytest.approx(VehicleParams().hover_thrust_n, rel=0.05)  # hovering on
    later = sup.step(state, 0.2525, sp, 0.2525)
    assert not later.reset and np.all(np.isfinite(later.u))  # and the observer runs again
