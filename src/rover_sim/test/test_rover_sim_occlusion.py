"""Beacon switches of the camera: off, or hidden for a time window."""

import numpy as np
import pytest
from dob_controller.core.validation import ParameterError
from rover_sim.core.camera import CameraModel, CameraParams


def _frame(params, t_s):
    cam = CameraModel(params, np.random.default_rng(0))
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
