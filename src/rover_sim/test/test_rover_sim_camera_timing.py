"""Camera timing (core/camera.py CameraTiming, issue 13): exposure vs arrival stamps, jitter, drift."""

import dataclasses

import numpy as np
import pytest
from precland_common.core.validation import ParameterError
from rover_sim.core.camera import CameraParams, CameraTiming
from rover_sim.core.sim import SimParams, Simulation

STEP_NS = 2_500_000  # 400 Hz
FRAME_NS = 20_000_000  # 50 Hz


def _deliveries(params: CameraParams, n: int = 2000, seed: int = 1):
    """[(exposure_ns, delivery_ns, stamp_ns)] of n frames through CameraTiming, stepped at 400 Hz."""
    timing = CameraTiming(params, STEP_NS, np.random.default_rng(seed))
    out = []
    for k in range((n + 10) * FRAME_NS // STEP_NS):
        now = k * STEP_NS
        if now % FRAME_NS == 0 and now // FRAME_NS < n:
            timing.push(now, now)  # the "frame" is its exposure time
        out += [(exposure, now, stamp) for stamp, exposure in timing.pop_due(now)]
    return out


def test_default_is_stamped_at_exposure_and_delivered_after_the_fixed_latency():
    frames = _deliveries(CameraParams(), n=50)
    assert len(frames) == 50
    assert all(stamp == exposure and delivery - exposure == 20_000_000
               for exposure, delivery, stamp in frames)


def test_stamped_on_arrival_the_stamp_is_the_delivery_instant():
    frames = _deliveries(CameraParams(latency_s=0.04, stamp_on_arrival=True), n=50)
    assert all(stamp == delivery == exposure + 40_000_000 for exposure, delivery, stamp in frames)


def test_jitter_is_uniform_within_its_bound_whole_steps_and_in_order():
    """Pixy polled over I2C at 50 Hz: +-10 ms around the mean latency (40 ms here)."""
    frames = _deliveries(CameraParams(latency_s=0.04, stamp_on_arrival=True, latency_jitter_s=0.01))
    lat_s = np.array([(d - e) * 1e-9 for e, d, _ in frames])
    assert lat_s.min() >= 0.03 - 1e-9 and lat_s.max() <= 0.05 + 1e-9
    assert lat_s.mean() == pytest.approx(0.04, abs=0.001)
    assert lat_s.std() == pytest.approx(0.02 / np.sqrt(12.0), rel=0.1)  # uniform over 20 ms
    assert all((d % STEP_NS) == 0 for _, d, _ in frames)
    stamps = [s for _, _, s in frames]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_drift_is_slow_and_has_its_std():
    p = CameraParams(latency_s=0.05, latency_drift_std_s=0.005, latency_drift_time_constant_s=5.0)
    lat_s = np.array([(d - e) * 1e-9 for e, d, _ in _deliveries(p, n=20000, seed=2)])
    assert lat_s.std() == pytest.approx(0.005, rel=0.25)
    # Frame to frame it hardly moves (0.02 s << 5 s): neighbours differ by steps, not by the std.
    assert np.mean(np.abs(np.diff(lat_s))) < 0.0015


def test_timing_leaves_every_other_draw_of_the_run_unchanged():
    """The timing draws come from their own generator: the same seed gives the same images and
    odometry whatever the camera timing (so existing results stay as they were)."""
    base = SimParams(initial_z_m=3.0)
    jittered = dataclasses.replace(base, camera=dataclasses.replace(
        base.camera, stamp_on_arrival=True, latency_jitter_s=0.01, latency_drift_std_s=0.003))
    runs = []
    for params in (base, jittered):
        sim = Simulation(params)
        images, odom = [], []
        for _ in range(200):
            m = sim.sense()
            images += [f.image for _, f in m.camera]
            odom.append(m.estimate.p_W_m.copy())
            sim.step(np.array([params.plant.vehicle.mass_kg * 9.81, 0.0, 0.0, 0.0]))  # hover wrench
        runs.append((images, odom))
    (img_a, odom_a), (img_b, odom_b) = runs
    assert np.array_equal(np.array(odom_a), np.array(odom_b))
    n = min(len(img_a), len(img_b))
    assert n >= 8 and all(np.array_equal(a, b) for a, b in zip(img_a[:n], img_b[:n]))


@pytest.mark.parametrize("bad", [dict(latency_jitter_s=-0.001), dict(latency_drift_std_s=-1.0),
                                 dict(latency_drift_time_constant_s=0.0)])
def test_timing_parameters_are_validated(bad):
    with pytest.raises(ParameterError):
        CameraParams(**bad)
