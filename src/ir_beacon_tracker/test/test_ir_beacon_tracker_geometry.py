"""Camera model and pixel <-> relative-position geometry against analytic results."""

import math

import numpy as np
import pytest
from ir_beacon_tracker.core.geometry import (
    measure_relative_position,
    plane_height_from_lidar,
    project_relative,
)
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.rotations import quat_from_euler, rotation_from_quat
from precland_common.core.validation import ParameterError

CAM = CameraModel()
MOUNT = CameraMount()
DISTORTED = CameraModel(distortion=(-0.12, 0.03, 0.001, -0.0005, 0.0))

ATTITUDES_DEG = [(0, 0, 0), (10, 0, 0), (0, -12, 0), (8, 6, 45), (-15, 10, -120), (5, -5, 179)]
HEIGHTS_M = [1.0, 2.0, 5.0, 10.0]


def test_default_intrinsics_match_the_camera_contract():
    assert CAM.fx_px == pytest.approx(277.128, abs=1e-3)
    assert CAM.fy_px == pytest.approx(317.159, abs=1e-3)
    assert (CAM.cx_px, CAM.cy_px, CAM.width_px, CAM.height_px) == (159.5, 99.5, 320, 200)


def test_default_mount_image_right_is_body_right_and_image_up_is_the_nose():
    level = quat_from_euler(0.0, 0.0, 0.0)
    h = 3.0 - 0.05  # point 3 m below the body origin, camera 0.05 m below it
    ahead = project_relative(np.array([1.0, 0.0, -3.0]), level, CAM, MOUNT)  # body +x (nose)
    right = project_relative(np.array([0.0, -1.0, -3.0]), level, CAM, MOUNT)  # body -y (right)
    below = project_relative(np.array([0.0, 0.0, -3.0]), level, CAM, MOUNT)
    assert np.allclose(below, [159.5, 99.5])
    assert np.allclose(ahead, [159.5, 99.5 - CAM.fy_px * 1.0 / h])
    assert np.allclose(right, [159.5 + CAM.fx_px * 1.0 / h, 99.5])


@pytest.mark.parametrize("camera", [CAM, DISTORTED], ids=["pinhole", "plumb_bob"])
@pytest.mark.parametrize("att_deg", ATTITUDES_DEG)
@pytest.mark.parametrize("h", HEIGHTS_M)
def test_round_trip_pixel_to_relative_position(camera, att_deg, h):
    q = quat_from_euler(*np.radians(att_deg))
    rng = np.random.default_rng(int(10 * h) + abs(sum(att_deg)))
    n_checked = 0
    for _ in range(20):
        # Random point on the beacon plane h below the vehicle, kept if inside the image.
        p_true = np.array([*rng.uniform(-0.6 * h, 0.6 * h, 2), -h])
        uv = project_relative(p_true, q, camera, MOUNT)
        if uv is None or not camera.contains(uv):
            continue
        meas = measure_relative_position(uv, camera, MOUNT, q, h, 0.0, 0.0, 0.0)
        assert meas is not None
        # Exact inverse up to the undistortion iterations (OpenCV: ~1e-6 in normalised units).
        tol = 1e-9 * h if camera is CAM else 2e-5 * h
        assert np.linalg.norm(meas.p_rel_W_m - p_true) < tol
        n_checked += 1
    assert n_checked >= 3


def test_measurement_noise_grows_with_range_as_the_pinhole_predicts():
    level = quat_from_euler(0.0, 0.0, 0.0)
    sigma_px = 0.5
    for h in HEIGHTS_M:
        meas = measure_relative_position(np.array([159.5, 99.5]), CAM, MOUNT, level, h, sigma_px, 0.0, 0.0)
        depth = h - 0.05
        # Looking straight down: lateral sigma = depth * sigma_px / f (image x -> -y_B = -y_W here).
        assert math.sqrt(meas.R_m2[0, 0]) == pytest.approx(depth * sigma_px / CAM.fy_px, rel=1e-3)
        assert math.sqrt(meas.R_m2[1, 1]) == pytest.approx(depth * sigma_px / CAM.fx_px, rel=1e-3)
        assert meas.R_m2[2, 2] == pytest.approx(0.0, abs=1e-12)


def test_height_and_attitude_noise_propagate_analytically():
    level = quat_from_euler(0.0, 0.0, 0.0)
    h, sigma_h, sigma_att = 4.0, 0.03, 0.01
    uv = project_relative(np.array([1.0, 0.0, -h]), level, CAM, MOUNT)
    meas = measure_relative_position(uv, CAM, MOUNT, level, h, 0.0, sigma_h, 0.0)
    # x = (h - 0.05) tan(a): dx/dh = x / (h - 0.05); z = -h: dz/dh = -1.
    assert math.sqrt(meas.R_m2[0, 0]) == pytest.approx(1.0 / (h - 0.05) * sigma_h, rel=1e-2)
    assert math.sqrt(meas.R_m2[2, 2]) == pytest.approx(sigma_h, rel=1e-6)
    meas = measure_relative_position(np.array([159.5, 99.5]), CAM, MOUNT, level, h, 0.0, 0.0, sigma_att)
    # Vehicle tilted by sigma_att about its origin: the nadir ray tilts (shift (h - 0.05) sigma)
    # and the camera, 0.05 m below the origin, swings sideways by 0.05 sigma: h sigma in all.
    assert math.sqrt(meas.R_m2[0, 0]) == pytest.approx(h * sigma_att, rel=1e-3)
    assert math.sqrt(meas.R_m2[1, 1]) == pytest.approx(h * sigma_att, rel=1e-3)


def test_ray_above_the_horizon_gives_no_measurement():
    flipped = quat_from_euler(math.radians(170.0), 0.0, 0.0)
    assert measure_relative_position(np.array([159.5, 99.5]), CAM, MOUNT, flipped, 2.0, 0.5, 0.0, 0.0) is None
    assert project_relative(np.array([0.0, 0.0, 2.0]), quat_from_euler(0, 0, 0), CAM, MOUNT) is None


def test_lidar_plane_height_tells_platform_top_from_ground():
    R = rotation_from_quat(quat_from_euler(0.0, math.radians(10.0), 0.0))
    r = 3.0
    vertical = r * math.cos(math.radians(10.0))
    hit_xy = r * (-R[:, 2])[:2]
    args = (0.2, 0.95, 0.75, 0.03)
    top = plane_height_from_lidar(r, R, hit_xy + np.array([0.1, 0.0]), *args)
    ground = plane_height_from_lidar(r, R, hit_xy + np.array([2.0, 0.0]), *args)
    edge = plane_height_from_lidar(r, R, hit_xy + np.array([0.0, 0.5]), *args)
    assert (top.source, top.height_m) == ("lidar_platform", pytest.approx(vertical))
    assert (ground.source, ground.height_m) == ("lidar_ground", pytest.approx(vertical - 0.2))
    assert edge.source == "lidar_edge" and edge.height_m == pytest.approx(vertical - 0.1)
    assert edge.sigma_m == pytest.approx(math.hypot(0.03, 0.1))
    assert plane_height_from_lidar(r, rotation_from_quat(quat_from_euler(1.2, 0, 0)), None, *args) is None
    # With the platform heading known the rectangle decides: 0.40 m along the long side is on
    # top (half length 0.475), 0.45 m across it is off (half width 0.375).
    along_x = np.array([1.0, 0.0])
    assert plane_height_from_lidar(r, R, hit_xy - [0.40, 0.0], *args, along_x).source == "lidar_platform"
    assert plane_height_from_lidar(r, R, hit_xy - [0.0, 0.45], *args, along_x).source == "lidar_ground"


def test_invalid_mount_and_intrinsics_are_refused():
    with pytest.raises(ParameterError) as info:
        CameraMount(R_BC_rowmajor=(1.0, 0, 0, 0, 1.0, 0, 0, 0, -1.0))  # a reflection
    assert info.value.name == "R_BC_rowmajor"
    with pytest.raises(ParameterError):
        CameraMount(p_BC_B_m=(0.0, math.nan, 0.0))
    with pytest.raises(ParameterError):
        CameraModel(fx_px=0.0)
    with pytest.raises(ParameterError):
        CameraModel(distortion=(0.1, 0.2, 0.3))
