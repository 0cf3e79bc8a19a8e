"""The report's top view: the camera footprint each second, from the recorded camera_info and mount."""

import math

import numpy as np
import pytest
from precland_bringup.report import _inside, camera_footprint_W
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.rotations import quat_from_euler

CAM, MOUNT = CameraModel(), CameraMount()
CAMERA = {"model": CAM, "mount": MOUNT}


def test_a_level_nadir_camera_sees_the_rectangle_its_field_of_view_spans():
    poly = camera_footprint_W([1.0, 2.0, 3.0], quat_from_euler(0.0, 0.0, 0.0), CAMERA, 0.2)
    h = 3.0 + MOUNT.p_BC_B[2] - 0.2  # the lens above the plane
    # Image x (320 px, 60 deg) along body -y, image y (200 px, 35 deg) along body -x (the mount).
    half_y, half_x = h * (CAM.width_px / 2) / CAM.fx_px, h * (CAM.height_px / 2) / CAM.fy_px
    assert np.ptp(poly[:, 1]) / 2 == pytest.approx(half_y) and np.ptp(poly[:, 0]) / 2 == pytest.approx(half_x)
    assert poly.mean(axis=0) == pytest.approx([1.0, 2.0])
    assert _inside(poly, [1.0, 2.0]) and not _inside(poly, [1.0 + 1.1 * half_x, 2.0])


def test_a_tilt_moves_the_footprint_away_from_the_thrust_and_a_horizon_gives_none():
    # Pitched nose down 20 deg (accelerating along +x): the camera looks back, the view's centre
    # h tan(20 deg) behind the vehicle.
    poly = camera_footprint_W([0.0, 0.0, 3.0], quat_from_euler(0.0, math.radians(20.0), 0.0), CAMERA, 0.0)
    h = 3.0 + MOUNT.p_BC_B[2] * math.cos(math.radians(20.0))
    centre_x = float(np.mean(poly[:, 0]))
    assert centre_x < 0.0 and abs(centre_x + h * math.tan(math.radians(20.0))) < 0.15
    assert not _inside(poly, [0.0, 0.0])  # 20 deg is beyond the 17.5 deg half-view along x
    near_horizon = quat_from_euler(0.0, math.radians(80.0), 0.0)
    assert camera_footprint_W([0.0, 0.0, 3.0], near_horizon, CAMERA, 0.0) is None
