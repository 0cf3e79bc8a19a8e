"""Beacon switches of the camera: off, or hidden for a time window."""

import math

import numpy as np
import pytest
from precland_common.core.validation import ParameterError
from rover_sim.core.camera import CameraParams, CameraRenderer


def _frame(params, t_s):
    cam = CameraRenderer(params, np.random.default_rng(0))
    # Vehicle 3 m above the beacon, level: the blob is at the image centre.
    return cam.render(np.array([0.0, 0.0, 3.2]), np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.2]),
                      cam.beacon_shown(t_s))


def test_beacon_hidden_only_inside_the_occlusion_window():
    params = CameraParams(noise_std_dn=0.0, occlusion_start_s=5.0, occlusion_duration_s=2.0)
    peak_before = _frame(params, 4.99).image.max()
    assert peak_before > 100  # a bright blob
    assert _frame(params, 5.0).image.max() <= params.background_dn + 1
    assert _frame(params, 6.99).image.max() <= params.background_dn + 1
    assert _frame(params, 7.0).image.max() == peak_before


def test_beacon_disabled_never_shows():
    params = CameraParams(noise_std_dn=0.0, beacon_enabled=False)
    assert all(_frame(params, t).image.max() <= params.background_dn + 1 for t in (0.0, 10.0, 100.0))


def test_negative_occlusion_duration_is_refused():
    with pytest.raises(ParameterError, match="occlusion_duration_s"):
        CameraParams(occlusion_duration_s=-1.0)


def test_fast_rover_turns_wider_to_bound_lateral_acceleration():
    from rover_sim.core.rover import Rover, RoverParams

    for speed, expect_radius_m in ((2.0, 0.25 / math.tan(math.radians(4.0))), (5.0, 25.0 / 1.5)):
        params = RoverParams(speed_mps=speed, speed_variation_mps=0.0, leg_length_min_m=1.0,
                             leg_length_max_m=1.0)
        rover = Rover(params, np.random.default_rng(0))
        radii = []
        for _ in range(4000):
            s = rover.step(0.0025)
            if abs(s.steering_rad) > 0:
                radii.append(params.wheelbase_m / math.tan(abs(s.steering_rad)))
                lateral = s.speed_mps ** 2 / radii[-1]
                assert lateral <= params.turn_lateral_accel_max_mps2 + 1e-9
        assert radii and min(radii) == pytest.approx(expect_radius_m, rel=1e-6)


def test_lidar_on_the_platform_top_reads_zero_not_the_ground():
    from rover_sim.core.sensors import lidar_true_range_m

    def surface(p):
        return 0.2 if abs(p[0]) < 0.475 and abs(p[1]) < 0.375 else 0.0

    level = np.array([0.0, 0.0, 0.0, 1.0])
    for z in (0.2, 0.2 - 1e-12, 0.2 + 1e-12):  # resting on the top, up to rounding
        assert lidar_true_range_m(np.array([0.05, 0.0, z]), level, surface, (0.2,)) < 1e-6
    assert lidar_true_range_m(np.array([1.0, 0.0, 0.2]), level, surface, (0.2,)) == pytest.approx(0.2)
