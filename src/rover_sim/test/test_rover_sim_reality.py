"""Issue 13's state-estimate and lidar reality: the companion's estimate stream and the lidar's
outliers and short-range error, against their analytic statistics (fixed seeds)."""

import dataclasses
import math

import numpy as np
import pytest
from precland_common.core.rotations import euler_from_quat
from precland_common.core.validation import ParameterError
from rover_sim.core.noise import PulledIntegral
from rover_sim.core.quadrotor import QuadState
from rover_sim.core.sensors import (
    CompanionEstimateModel,
    CompanionEstimateParams,
    LidarModel,
    LidarParams,
    StateEstimate,
)
from rover_sim.core.sim import SimParams, Simulation

STEP_NS = 2_500_000
REALITY = CompanionEstimateParams(
    rate_hz=40.0, latency_s=0.02, velocity_error_std_mps=0.2, vertical_velocity_error_std_mps=0.1,
    velocity_error_time_constant_s=2.0, position_correction_time_constant_s=3.0,
    vertical_correction_time_constant_s=1.0, attitude_error_std_deg=0.5, attitude_error_time_constant_s=5.0)
ZERO = StateEstimate(np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))


def hover(params: SimParams, steps: int):
    """Measurements of ``steps`` steps, hovering (the estimate streams are what matter here)."""
    sim = Simulation(params)
    u = np.array([params.plant.vehicle.mass_kg * 9.81, 0.0, 0.0, 0.0])
    out = []
    for _ in range(steps):
        out.append(sim.sense())
        sim.step(u)
    return out


# -- the position/velocity error process --------------------------------------------------------

def test_pulled_integral_starts_and_stays_in_its_stationary_distribution():
    std, tau_v, tau_p, dt = 0.2, 2.0, 3.0, 0.025
    var_p = std ** 2 * tau_p ** 2 * tau_v / (tau_v + tau_p)  # 0.38 m std
    cov_pv = std ** 2 * tau_p * tau_v / (tau_v + tau_p)
    chains = PulledIntegral(std, tau_v, tau_p, dt, np.random.default_rng(3), dim=20000)
    for _ in range(2):  # at the start, then 10 s (3 correction times) on
        p, v = chains.value, chains.rate.value
        assert p.std() == pytest.approx(math.sqrt(var_p), rel=0.03)
        assert v.std() == pytest.approx(std, rel=0.03)
        assert np.mean(p * v) == pytest.approx(cov_pv, rel=0.06)
        for _ in range(400):
            chains.step()


def test_position_error_is_the_integral_of_the_velocity_error_pulled_back_to_zero():
    """d e_p / dt = e_v - e_p / tau, sample by sample (zero-order hold of e_v) and over 10 s."""
    tau_p, dt = 3.0, 0.025
    proc = PulledIntegral(0.2, 2.0, tau_p, dt, np.random.default_rng(4), dim=1)
    p = [proc.value[0]]
    v = [proc.rate.value[0]]
    for _ in range(400):
        pk, vk = proc.step()
        p.append(pk[0])
        v.append(vk[0])
    p, v = np.array(p), np.array(v)
    a = math.exp(-dt / tau_p)
    np.testing.assert_allclose(p[1:], a * p[:-1] + tau_p * (1.0 - a) * v[:-1], rtol=0, atol=1e-14)
    integral = np.sum((v[:-1] - p[:-1] / tau_p) * dt)  # rectangle rule, O(dt) off the exact one
    assert p[-1] - p[0] == pytest.approx(integral, abs=0.01)
    assert abs(p[-1] - p[0]) > 0.05  # it did move


# -- the companion's stream ----------------------------------------------------------------------

def test_companion_errors_have_the_configured_statistics_over_a_long_flight():
    model = CompanionEstimateModel(REALITY, np.random.default_rng(11))
    n = 80_000  # 2000 s at 40 Hz: ~1000 velocity and ~700 position correlation times
    samples = [model.sample(ZERO) for _ in range(n)]
    e_v = np.array([s.v_W_mps for s in samples])
    e_p = np.array([s.p_W_m for s in samples])
    e_att = np.degrees(np.array([euler_from_quat(s.q_WB_xyzw) for s in samples]))
    np.testing.assert_allclose(e_v.std(axis=0), [0.2, 0.2, 0.1], rtol=0.08)
    np.testing.assert_allclose(e_p.std(axis=0), REALITY.position_error_std_m(), rtol=0.12)
    assert REALITY.position_error_std_m()[0] == pytest.approx(0.2 * 3.0 * math.sqrt(2.0 / 5.0))
    np.testing.assert_allclose(e_att.std(axis=0), 0.5, rtol=0.15)
    assert np.abs(e_v.mean(axis=0)).max() < 0.02 and np.abs(e_p.mean(axis=0)).max() < 0.06
    # correlated over seconds: e^-1 after the 2 s time constant (80 samples), not white
    lag = 80
    rho = np.corrcoef(e_v[:-lag, 0], e_v[lag:, 0])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)
    assert np.all(samples[0].w_B_radps == 0.0)  # body rates pass through


def test_by_default_the_companion_stream_is_the_odometry_sample_for_sample():
    for extra in ({}, {"estimate": dataclasses.replace(SimParams().estimate, latency_s=0.01)}):
        ms = hover(dataclasses.replace(SimParams(initial_z_m=2.0), **extra), 60)
        assert all(m.companion == ([] if m.estimate is None else [(m.estimate_stamp_ns, m.estimate)])
                   for m in ms)
        assert all(m.companion[0][1] is m.estimate for m in ms if m.estimate is not None)


def test_companion_rate_and_latency_with_the_estimates_own_stamp():
    base = SimParams(initial_z_m=2.0)
    params = dataclasses.replace(base, estimate=dataclasses.replace(base.estimate, latency_s=0.01),
                                 companion_estimate=CompanionEstimateParams(rate_hz=40.0, latency_s=0.02))
    ms = hover(params, 400)
    odom = {m.estimate_stamp_ns: m.estimate for m in ms if m.estimate is not None}
    got = [(m.stamp_ns, stamp, est) for m in ms for stamp, est in m.companion]
    assert [stamp for _, stamp, _ in got] == [k * 25_000_000 for k in range(len(got))]  # 40 Hz
    assert len(got) == 39  # 1 s, the last 30 ms still in flight
    assert all(delivered - stamp == 30_000_000 for delivered, stamp, _ in got)  # 10 ms + 20 ms
    # no errors configured: /quad/odom's own sample of that instant
    assert all(est is odom[stamp] for _, stamp, est in got)


def test_a_slower_later_imu_delivers_its_own_samples_and_changes_nothing_else():
    """/quad/imu at 100 Hz, 20 ms late (the reality profile): every 4th step's sample, delivered
    8 steps later with its own stamp; the flight controller's IMU, the odometry and the lidar
    stay those of the 400 Hz IMU."""
    base = SimParams(initial_z_m=2.0)
    fast = hover(base, 400)
    slow_imu = dataclasses.replace(base.imu, rate_hz=100.0, latency_s=0.02)
    slow = hover(dataclasses.replace(base, imu=slow_imu), 400)
    got = [(m.stamp_ns, m.imu_stamp_ns, m.imu) for m in slow if m.imu is not None]
    assert [stamp for _, stamp, _ in got] == [k * 10_000_000 for k in range(len(got))]
    assert len(got) == 98  # 1 s of 100 Hz, the last 20 ms still in flight
    assert all(delivered - stamp == 20_000_000 for delivered, stamp, _ in got)
    by_stamp = {m.stamp_ns: m.fcu_imu for m in fast}
    assert all(np.array_equal(imu.accel_B_mps2, by_stamp[stamp].accel_B_mps2) for _, stamp, imu in got)
    assert all(m.imu_stamp_ns is None for m in slow if m.imu is None)
    for a, b in zip(fast, slow):
        assert a.imu is a.fcu_imu  # 400 Hz, no latency: /quad/imu is the flight controller's IMU
        assert np.array_equal(a.fcu_imu.accel_B_mps2, b.fcu_imu.accel_B_mps2)
        assert np.array_equal(a.estimate.p_W_m, b.estimate.p_W_m) and a.range_m == b.range_m


def test_companion_errors_come_from_their_own_generator():
    """Turning the companion's errors on leaves /quad/odom (and every other draw) unchanged."""
    base = SimParams(initial_z_m=2.0)
    a = hover(base, 200)
    b = hover(dataclasses.replace(base, companion_estimate=REALITY), 200)
    assert all(np.array_equal(x.estimate.p_W_m, y.estimate.p_W_m) for x, y in zip(a, b))
    assert all(x.range_m == y.range_m for x, y in zip(a, b))
    odom = {m.estimate_stamp_ns: m.estimate for m in b}
    errs = [np.linalg.norm(est.v_W_mps - odom[stamp].v_W_mps) for m in b for stamp, est in m.companion]
    assert len(errs) == 20 and min(errs) > 0.0  # stamped 0-475 ms: 40 Hz, delivered 20 ms later


def test_companion_covariances_add_its_variances():
    from rover_sim.conversions import odometry_covariances
    from rover_sim.core.sensors import StateEstimateParams

    base = StateEstimateParams()
    (pose0, twist0), (pose, twist) = odometry_covariances(base), odometry_covariances(base, REALITY)
    assert odometry_covariances(base, CompanionEstimateParams()) == (pose0, twist0)
    added_pose = np.diag(np.reshape(pose, (6, 6)) - np.reshape(pose0, (6, 6)))
    added_twist = np.diag(np.reshape(twist, (6, 6)) - np.reshape(twist0, (6, 6)))
    att = math.radians(0.5) ** 2
    np.testing.assert_allclose(added_pose, [*REALITY.position_error_std_m() ** 2, att, att, att])
    np.testing.assert_allclose(added_twist, [0.2 ** 2, 0.2 ** 2, 0.1 ** 2, 0.0, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("name, value", [("rate_hz", 30.0), ("latency_s", 0.001), ("latency_s", -0.01),
                                         ("velocity_error_std_mps", -0.1),
                                         ("position_correction_time_constant_s", 0.0)])
def test_companion_parameters_are_refused_naming_them(name, value):
    with pytest.raises(ParameterError) as e:
        SimParams(companion_estimate=CompanionEstimateParams(**{name: value}))
    assert e.value.name in (name, f"companion_estimate.{name}")


# -- lidar ---------------------------------------------------------------------------------------

def level_at(h):
    return QuadState(p_W_m=np.array([0.0, 0.0, h]))


def ground(_p):
    return 0.0


def test_lidar_defaults_make_the_draws_they_always_made():
    p = LidarParams()
    model = LidarModel(p, np.random.default_rng(7), np.random.default_rng(8))
    got = [model.sample(level_at(h), ground) for h in np.linspace(0.05, 3.0, 200)]
    ref = np.random.default_rng(7)
    want = [max(0.0, h + 0.02 * float(ref.normal())) for h in np.linspace(0.05, 3.0, 200)]
    assert got == want


def test_lidar_outliers_are_near_returns_at_their_rate_and_leave_the_rest_unchanged():
    h = 2.0
    clean = LidarModel(LidarParams(), np.random.default_rng(1), np.random.default_rng(2))
    dirty = LidarModel(LidarParams(outlier_probability=0.05, min_range_m=0.05), np.random.default_rng(1),
                       np.random.default_rng(2))
    a = np.array([clean.sample(level_at(h), ground) for _ in range(20000)])
    b = np.array([dirty.sample(level_at(h), ground) for _ in range(20000)])
    out = a != b
    assert out.mean() == pytest.approx(0.05, abs=0.005)
    assert b[out].min() >= 0.05 and b[out].max() <= h
    assert b[out].mean() == pytest.approx((0.05 + h) / 2, abs=0.05)  # uniform over [min, true]


def test_lidar_short_range_bias_and_noise_grow_below_one_metre():
    p = LidarParams(short_range_bias_m=0.05, short_range_noise_std_m=0.02)
    model = LidarModel(p, np.random.default_rng(5))
    for h, frac in ((0.25, 0.75), (0.5, 0.5), (2.0, 0.0)):
        r = np.array([model.sample(level_at(h), ground) for _ in range(8000)])
        assert r.mean() - h == pytest.approx(0.05 * frac, abs=0.002)
        assert r.std() == pytest.approx(0.02 + 0.02 * frac, rel=0.05)


@pytest.mark.parametrize("name, value", [("outlier_probability", 1.5), ("outlier_probability", -0.1),
                                         ("short_range_noise_std_m", -0.01),
                                         ("short_range_bias_m", math.nan)])
def test_lidar_parameters_are_refused_naming_them(name, value):
    with pytest.raises(ParameterError) as e:
        LidarParams(**{name: value})
    assert e.value.name == name
