"""Smooth setpoints (issue 14): the tilt setpoint's low-pass and rate limit (control.smooth_tilt), the
horizontal prediction of the odometry to the planner step (inputs.predict_horizontal) and the
odometry's position filter (inputs.smooth_position)."""

import math

import numpy as np
import pytest
from landing_planner.core.control import TILT_SNAP_RAD, smooth_tilt
from landing_planner.core.inputs import (
    POSITION_RESET_M,
    PlannerInputs,
    predict_horizontal,
    smooth_position,
    tilt_acceleration_W,
)
from landing_planner.core.params import PlannerParams
from landing_planner.core.planner import LandingPlanner
from landing_planner.core.types import VehicleState
from landing_planner.testing.kinematic_sim import SimConfig, run
from precland_common.core.rotations import quat_from_euler
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2

GOAL = np.radians([20.0, -18.0])  # a 27 deg swing: what the saturated velocity loop asked in one step


def test_the_rate_limit_holds_and_keeps_the_direction():
    p = PlannerParams(tilt_filter_tau_s=0.0, tilt_rate_max_degps=200.0)
    rp, out = np.zeros(2), []
    for _ in range(30):
        nxt = smooth_tilt(rp, GOAL, p)
        out.append(nxt)
        assert np.linalg.norm(nxt - rp) <= math.radians(200.0) * p.dt_s + 1e-12
        rp = nxt
    np.testing.assert_allclose(out[-1], GOAL)  # 27 deg at 2 deg per step: there after 14 steps
    direction = GOAL / np.linalg.norm(GOAL)
    np.testing.assert_allclose(out[3] / np.linalg.norm(out[3]), direction)


def test_the_low_pass_step_response_and_its_delay():
    tau = 0.03
    p = PlannerParams(tilt_filter_tau_s=tau, tilt_rate_max_degps=0.0)
    rp, hist = np.zeros(2), []
    for _ in range(100):
        rp = smooth_tilt(rp, GOAL, p)
        hist.append(rp)
    for k, value in enumerate(hist, start=1):
        # exact first-order until within TILT_SNAP_RAD, where it takes the goal itself
        np.testing.assert_allclose(value, GOAL * (1 - math.exp(-k * p.dt_s / tau)), rtol=1e-9,
                                   atol=TILT_SNAP_RAD)
    np.testing.assert_array_equal(hist[-1], GOAL)
    # Delay: the area between the step and the response is tau (to the step's discretisation).
    area = sum(float(GOAL[0] - v[0]) for v in hist) * p.dt_s / GOAL[0]
    assert area == pytest.approx(tau - p.dt_s / 2, rel=0.05)


def test_a_goal_just_beyond_one_limited_step_is_not_snapped_to():
    """The snap to the goal came after the rate limit: a goal 5.005 deg away was taken whole by
    a 5 deg limit (the campaign's 5.009 deg steps). Now the step stops at the limit, and the
    goal comes one step later."""
    p = PlannerParams(tilt_filter_tau_s=0.0, tilt_rate_max_degps=500.0)
    limit_rad = math.radians(5.0)
    goal = np.array([0.6, -0.8]) * (limit_rad + 0.5 * TILT_SNAP_RAD)
    first = smooth_tilt(np.zeros(2), goal, p)
    assert np.linalg.norm(first) == pytest.approx(limit_rad, rel=1e-12)
    assert np.abs(first).max() <= limit_rad
    np.testing.assert_array_equal(smooth_tilt(first, goal, p), goal)  # exactly there next step


def test_off_and_the_first_setpoint_pass_unchanged():
    off = PlannerParams(tilt_filter_tau_s=0.0, tilt_rate_max_degps=0.0)
    np.testing.assert_array_equal(smooth_tilt(np.zeros(2), GOAL, off), GOAL)
    np.testing.assert_array_equal(smooth_tilt(None, GOAL, PlannerParams()), GOAL)


class _Recording(LandingPlanner):
    def __init__(self, params):
        super().__init__(params)
        self.tilts = []

    def step(self, t_s):
        result = super().step(t_s)
        if result.setpoint is not None:
            self.tilts.append((result.setpoint.roll_rad, result.setpoint.pitch_rad))
        return result


def test_a_whole_landing_keeps_every_setpoint_step_within_the_limit():
    params = PlannerParams()
    planner = _Recording(params)
    result = run(planner, SimConfig(rover_speed_mps=2.0, noise_std_m=0.05, noise_std_mps=0.1,
                                    gps_noise_std_m=1.0), np.random.default_rng(3))
    assert result.on_platform
    steps = np.abs(np.diff(np.degrees(np.array(planner.tilts)), axis=0))
    assert steps.max() <= params.tilt_rate_max_degps / params.rate_hz + 1e-9
    # ... and it did have something to limit: without smoothing the same landing jumps
    raw = _Recording(PlannerParams(tilt_filter_tau_s=0.0, tilt_rate_max_degps=0.0))
    run(raw, SimConfig(rover_speed_mps=2.0, noise_std_m=0.05, noise_std_mps=0.1, gps_noise_std_m=1.0),
        np.random.default_rng(3))
    assert np.abs(np.diff(np.degrees(np.array(raw.tilts)), axis=0)).max() > 3 * steps.max()


def _state(t_s, v=(2.0, -1.0, 0.3), roll=0.0, pitch=0.0):
    return VehicleState(t_s, np.array([1.0, 2.0, 3.0]), np.array(v, dtype=float),
                        quat_from_euler(roll, pitch, 0.0), np.zeros(3))


def test_the_prediction_carries_position_and_velocity_with_the_attitude_acceleration():
    level = predict_horizontal(_state(1.0), 1.03, 0.1)
    np.testing.assert_allclose(level.p_W_m, [1.06, 1.97, 3.0])  # z as measured
    np.testing.assert_allclose(level.v_W_mps, [2.0, -1.0, 0.3])
    assert level.t_s == pytest.approx(1.03)
    pitch = math.radians(10.0)  # nose down (ENU, FLU): thrust tilts towards +x
    a = tilt_acceleration_W(quat_from_euler(0.0, pitch, 0.0))
    np.testing.assert_allclose(a, [GRAVITY_MPS2 * math.tan(pitch), 0.0, 0.0], atol=1e-12)
    tilted = predict_horizontal(_state(1.0, pitch=pitch), 1.04, 0.1)
    np.testing.assert_allclose(tilted.v_W_mps[:2], [2.0 + a[0] * 0.04, -1.0])
    np.testing.assert_allclose(tilted.p_W_m[:2], [1.0 + 2.0 * 0.04 + 0.5 * a[0] * 0.04 ** 2, 2.0 - 0.04])


def test_the_prediction_is_capped_and_off_at_zero():
    capped = predict_horizontal(_state(1.0), 1.5, 0.1)
    assert capped.t_s == pytest.approx(1.1)
    np.testing.assert_allclose(capped.p_W_m[:2], [1.2, 1.9])
    s = _state(1.0)
    assert predict_horizontal(s, 1.05, 0.0) is s
    assert predict_horizontal(s, 0.99, 0.1) is s  # an odometry stamped after the step: as it came


def _odometry_with_white_position_noise(tau_s, n=400, rate_hz=40.0, noise_m=0.02):
    """n samples of a vehicle turning at constant speed (consistent p and v), white noise on p;
    returns (true positions, the planner's stored positions)."""
    inputs = PlannerInputs(PlannerParams(odom_position_filter_tau_s=tau_s))
    rng = np.random.default_rng(7)
    truth, stored = [], []
    for k in range(n):
        t = k / rate_hz
        p = np.array([3.0 * math.sin(0.5 * t), 3.0 * (1.0 - math.cos(0.5 * t)), 2.0])
        v = np.array([1.5 * math.cos(0.5 * t), 1.5 * math.sin(0.5 * t), 0.0])
        noisy = p + np.array([*(noise_m * rng.normal(size=2)), 0.0])
        inputs.update_vehicle(VehicleState(t, noisy, v, np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3)))
        truth.append(p)
        stored.append(inputs.fresh_vehicle(t).p_W_m.copy())
    return np.array(truth), np.array(stored)


def test_the_odometry_position_filter_removes_white_noise_without_lag():
    """A 2 cm white position noise (the simulator's EKF) is cut by 1 / sqrt(2 tau / dt) (0.11 at
    40 Hz, tau 1 s); on a turning vehicle the filtered position has no lag (the velocity carries
    it), and the altitude is untouched."""
    truth, raw = _odometry_with_white_position_noise(0.0, n=1200)
    _, filtered = _odometry_with_white_position_noise(1.0, n=1200)
    settled = slice(200, None)  # after 5 time constants
    raw_rms = float(np.sqrt(np.mean(np.sum((raw[settled, :2] - truth[settled, :2]) ** 2, axis=1))))
    err = filtered[settled, :2] - truth[settled, :2]
    assert 0.02 < raw_rms < 0.035
    assert float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) < 0.2 * raw_rms
    assert np.all(np.abs(err.mean(axis=0)) < 0.002)  # the trapezoid on a 3 m turn: no bias
    np.testing.assert_array_equal(filtered[:, 2], truth[:, 2])


def test_the_odometry_position_filter_steps_and_restarts():
    prev = _state(1.0, v=(2.0, 0.0, 0.0))
    meas = VehicleState(1.025, np.array([1.06, 2.01, 3.2]), np.array([2.0, 0.0, 0.0]), prev.q_WB_xyzw,
                        np.zeros(3))
    out = smooth_position(prev, meas, 1.0)
    carried = np.array([1.0 + 2.0 * 0.025, 2.0])
    np.testing.assert_allclose(out.p_W_m[:2], carried + (1.0 - math.exp(-0.025)) * (meas.p_W_m[:2] - carried))
    assert out.p_W_m[2] == 3.2 and out.v_W_mps is meas.v_W_mps and out.t_s == meas.t_s
    assert smooth_position(prev, meas, 0.0) is meas
    reset = VehicleState(1.025, np.array([1.05 + POSITION_RESET_M + 0.01, 2.0, 3.0]), meas.v_W_mps,
                         prev.q_WB_xyzw, np.zeros(3))
    assert smooth_position(prev, reset, 1.0) is reset  # an estimator reset: taken as measured
    inputs = PlannerInputs(PlannerParams(odom_position_filter_tau_s=1.0))
    inputs.update_vehicle(prev)
    # 0.5 s later (beyond odom_timeout_s), 0.1 m from where prev's velocity carries it (within
    # POSITION_RESET_M): the filter restarts at the measurement, not pulled towards it.
    late = VehicleState(1.5, np.array([2.1, 2.0, 3.0]), meas.v_W_mps, prev.q_WB_xyzw, np.zeros(3))
    assert not np.array_equal(smooth_position(prev, late, 1.0).p_W_m, late.p_W_m)
    inputs.update_vehicle(late)
    np.testing.assert_array_equal(inputs.fresh_vehicle(1.5).p_W_m, late.p_W_m)
    # The same stamp again (a duplicate): the filtered position is kept, not replaced by the raw.
    dup = VehicleState(1.5, np.array([2.12, 2.0, 3.0]), meas.v_W_mps, prev.q_WB_xyzw, np.zeros(3))
    out = smooth_position(inputs.fresh_vehicle(1.5), dup, 1.0)
    np.testing.assert_array_equal(out.p_W_m[:2], late.p_W_m[:2])
    assert out.p_W_m[2] == dup.p_W_m[2]


@pytest.mark.parametrize(("overrides", "name"), [
    (dict(odom_position_filter_tau_s=-1.0), "odom_position_filter_tau_s"),
    (dict(odom_position_filter_tau_s=math.nan), "odom_position_filter_tau_s"),
    (dict(tilt_rate_max_degps=-1.0), "tilt_rate_max_degps"),
    (dict(tilt_rate_max_degps=math.inf), "tilt_rate_max_degps"),
    (dict(tilt_filter_tau_s=-0.01), "tilt_filter_tau_s"),
    (dict(tilt_filter_tau_s="0.03"), "tilt_filter_tau_s"),
    (dict(vehicle_prediction_max_s=math.nan), "vehicle_prediction_max_s"),
    (dict(vehicle_prediction_max_s=-0.1), "vehicle_prediction_max_s"),
])
def test_bad_values_name_the_parameter(overrides, name):
    with pytest.raises(ParameterError) as err:
        PlannerParams(**overrides)
    assert err.value.name == name
    assert f"'{name}'" in str(err.value)


@pytest.mark.parametrize(("max_s", "x_expected"), [(0.1, 1.0 + 2.0 * 0.03), (0.0, 1.0)])
def test_an_image_newer_than_the_odometry_is_placed_with_the_predicted_vehicle(max_s, x_expected):
    """The companion odometry is 20 ms late at 40 Hz, so an image is often newer than the newest
    odometry: p_T = p_V(t_m) + p_rel needs p_V predicted to t_m as the step predicts it (held,
    rel at the step would be off by v x the age: 6 cm at 2 m/s and 30 ms)."""
    from landing_planner.core.inputs import PlannerInputs
    from landing_planner.core.types import TargetEstimate

    inputs = PlannerInputs(PlannerParams(vehicle_prediction_max_s=max_s))
    inputs.update_vehicle(VehicleState(1.0, np.array([0.0, 0.0, 3.0]), np.array([2.0, 0.0, 0.0]),
                                       quat_from_euler(0.0, 0.0, 0.0), np.zeros(3)))
    inputs.update_target(TargetEstimate(1.03, np.array([1.0, 0.0, -2.8]), np.array([0.0, 0.0, 0.0])))
    np.testing.assert_allclose(inputs.target.p_T_W_m, [x_expected, 0.0, 0.2], atol=1e-12)
    np.testing.assert_allclose(inputs.target.v_T_W_mps, [2.0, 0.0, 0.0], atol=1e-12)
    if max_s > 0.0:  # the step at 1.03 s sees the target straight ahead by p_rel, as the image did
        vehicle = inputs.predicted_vehicle(1.03)
        rel, _ = inputs.relative_target(1.03, vehicle)
        np.testing.assert_allclose(rel, [1.0, 0.0, -2.8], atol=1e-12)


def test_a_repeated_odometry_is_taken_once():
    """The lockstep simulator resends an odometry it has had no answer to: the copy (the same stamp)
    changes nothing the planner flies with (one history entry per stamp; the filter would also
    have kept the sample at dt = 0)."""
    def fed(repeat: bool):
        inputs = PlannerInputs(PlannerParams(odom_position_filter_tau_s=1.0))
        out = []
        for k in range(20):
            t = k / 40.0
            s = VehicleState(t, np.array([0.1 * k + 0.03 * (-1) ** k, 0.0, 2.0]), np.array([4.0, 0.0, 0.0]),
                             np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))
            for _ in range(3 if repeat and k % 5 == 0 else 1):
                inputs.update_vehicle(s)
            out.append(inputs.fresh_vehicle(t).p_W_m.copy())
        return np.array(out), [v.t_s for v in inputs._odom]

    (with_copies, stamps), (without, _) = fed(True), fed(False)
    np.testing.assert_array_equal(with_copies, without)
    assert stamps == sorted(set(stamps)) and len(stamps) == 20  # one history entry per stamp
