"""Camera, lidar, IMU and state-estimate models against their analytic values."""

import math

import numpy as np
import pytest
from precland_common.core.rotations import euler_from_quat, quat_from_euler
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2
from rover_sim.core.camera import CameraParams, CameraRenderer
from rover_sim.core.noise import DelayLine, GaussMarkov
from rover_sim.core.quadrotor import QuadState
from rover_sim.core.sensors import (
    ImuModel,
    ImuParams,
    LidarModel,
    LidarParams,
    StateEstimateModel,
    StateEstimateParams,
    lidar_true_range_m,
    specific_force_B,
)

LEVEL = np.array([0.0, 0.0, 0.0, 1.0])


def camera(**kw):
    return CameraRenderer(CameraParams(**kw), np.random.default_rng(0))


def test_camera_intrinsics_match_the_contract():
    p = CameraParams()
    assert p.fx_px == pytest.approx(277.128, abs=1e-3)
    assert p.fy_px == pytest.approx(317.16, abs=1e-2)
    k = p.camera_matrix()
    assert k[0, 2] == 159.5 and k[1, 2] == 99.5


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, -35.0])
def test_beacon_lands_on_the_pinhole_pixel(yaw_deg):
    cam = camera()
    h = 3.0
    p_W = np.array([10.0, -4.0, h])
    q = quat_from_euler(0.0, 0.0, math.radians(yaw_deg))
    # beacon 0.6 m ahead (body x) and 0.3 m to the left (body y), on the ground
    ahead, left = 0.6, 0.3
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    beacon = p_W + np.array([c * ahead - s * left, s * ahead + c * left, -h])
    depth = h - 0.05  # camera 5 cm below the body origin
    # down-looking: image x = -body y, image y = -body x
    u_expected = 159.5 + 277.1281 * (-left) / depth
    v_expected = 99.5 + 317.1600 * (-ahead) / depth
    frame = cam.render(p_W, q, beacon)
    assert frame.beacon.u_px == pytest.approx(u_expected, abs=1e-3)
    assert frame.beacon.v_px == pytest.approx(v_expected, abs=1e-3)
    assert frame.beacon.in_image
    img = frame.image.astype(float)
    assert frame.image.dtype == np.uint8 and img.shape == (200, 320)
    # blob centroid over the background is on the same pixel
    w = np.clip(img - 20.0, 0.0, None)
    vv, uu = np.mgrid[0:200, 0:320]
    assert (w * uu).sum() / w.sum() == pytest.approx(u_expected, abs=0.15)
    assert (w * vv).sum() / w.sum() == pytest.approx(v_expected, abs=0.15)


def test_roll_moves_the_image_of_a_beacon_below():
    cam = camera()
    roll = math.radians(5.0)
    frame = cam.render(np.array([0.0, 0.0, 3.05]), quat_from_euler(roll, 0.0, 0.0), np.zeros(3))
    # rolled about +x, the camera axis swings to world +y; the point below is then on the
    # body's right (-y_B), which is image +x. Camera sits 0.05 m down the body z axis.
    tan_angle = 3.05 * math.sin(roll) / (3.05 * math.cos(roll) - 0.05)
    assert frame.beacon.u_px == pytest.approx(159.5 + 277.1281 * tan_angle, abs=1e-3)
    assert frame.beacon.v_px == pytest.approx(99.5, abs=1e-9)


def test_blob_leaves_the_image_at_the_field_of_view_edge():
    cam = camera(noise_std_dn=0.0)
    h = 5.0
    depth = h - 0.05
    for ang_deg, visible in ((29.0, True), (31.5, False)):
        left = depth * math.tan(math.radians(ang_deg))
        frame = cam.render(np.array([0.0, 0.0, h]), LEVEL, np.array([0.0, -left, 0.0]))
        assert frame.beacon.in_image is visible
    # fully out: nothing above the background
    left = depth * math.tan(math.radians(33.0))
    frame = cam.render(np.array([0.0, 0.0, h]), LEVEL, np.array([0.0, -left, 0.0]))
    assert frame.image.max() == 8
    frame = cam.render(np.array([0.0, 0.0, h]), LEVEL, np.array([0.0, 0.0, 10.0]))  # above the camera
    assert not frame.beacon.in_image and frame.image.max() == 8


def test_blob_brightness_falls_off_and_saturates_close():
    cam = camera(noise_std_dn=0.0, background_dn=0.0)
    peaks = [cam.render(np.array([0.0, 0.0, h]), LEVEL, np.zeros(3)).image.max() for h in (0.5, 8.0, 15.0)]
    assert peaks[0] == 255
    assert 255 > peaks[1] > peaks[2] > 10  # still visible at 15 m


def test_distractors_render_extra_blobs():
    cam = CameraRenderer(CameraParams(noise_std_dn=0.0), np.random.default_rng(0),
                      distractors_W_m=np.array([[1.0, 1.0, 0.0]]))
    img = cam.render(np.array([0.0, 0.0, 6.0]), LEVEL, np.array([-1.0, -1.0, 0.0])).image
    assert (img > 100).sum() > 0
    left, right = img[:, :160], img[:, 160:]
    assert left.max() > 100 and right.max() > 100  # one blob on each side


def test_camera_mount_must_be_a_rotation():
    with pytest.raises(ParameterError) as e:
        CameraParams(mount_R_BC=(1, 0, 0, 0, 1, 0, 0, 0, 1.5))
    assert e.value.name == "mount_R_BC"


def platform_under(p):
    return 0.2 if abs(p[0]) <= 0.475 and abs(p[1]) <= 0.375 else 0.0


def test_lidar_reads_two_decimetres_less_over_the_platform():
    h = 2.2
    over = lidar_true_range_m(np.array([0.0, 0.0, h]), LEVEL, platform_under, (0.2,))
    beside = lidar_true_range_m(np.array([2.0, 0.0, h]), LEVEL, platform_under, (0.2,))
    assert beside == pytest.approx(h)
    assert over == pytest.approx(h - 0.2)
    tilt = math.radians(10.0)
    q_tilt = quat_from_euler(tilt, 0.0, 0.0)
    slant = lidar_true_range_m(np.array([2.0, 0.0, h]), q_tilt, platform_under, (0.2,))
    assert slant == pytest.approx(h / math.cos(tilt))
    # tilted so the ray passes beside the platform's top although the vehicle is over it
    q = quat_from_euler(0.0, math.radians(-30.0), 0.0)  # nose up: ray goes backwards (-x)
    r = lidar_true_range_m(np.array([0.3, 0.0, h]), q, platform_under, (0.2,))
    assert r == pytest.approx(h / math.cos(math.radians(30.0)))
    noisy = LidarModel(LidarParams(noise_std_m=0.02), np.random.default_rng(1))
    above = QuadState(p_W_m=np.array([0.0, 0.0, h]))
    samples = [noisy.sample(above, platform_under, (0.2,)) for _ in range(2000)]
    assert np.mean(samples) == pytest.approx(2.0, abs=0.003)
    assert np.std(samples) == pytest.approx(0.02, rel=0.1)


def test_imu_specific_force_at_rest_and_in_free_fall():
    np.testing.assert_allclose(specific_force_B(LEVEL, np.zeros(3)), [0, 0, GRAVITY_MPS2])
    np.testing.assert_allclose(specific_force_B(LEVEL, [0, 0, -GRAVITY_MPS2]), 0.0, atol=1e-12)
    q = quat_from_euler(math.radians(90.0), 0.0, 0.0)  # on its side: gravity along body -y... +y reads g
    np.testing.assert_allclose(specific_force_B(q, np.zeros(3)), [0, GRAVITY_MPS2, 0], atol=1e-12)
    imu = ImuModel(ImuParams(accel_bias_std_mps2=0.0, gyro_bias_std_radps=0.0), np.random.default_rng(2))
    acc = np.array([imu.sample(QuadState(), np.zeros(3), LEVEL).accel_B_mps2 for _ in range(4000)])
    np.testing.assert_allclose(acc.mean(axis=0), [0, 0, GRAVITY_MPS2], atol=0.002)
    assert acc[:, 0].std() == pytest.approx(0.02, rel=0.1)


def test_state_estimate_errors_have_the_configured_statistics():
    p = StateEstimateParams()
    errs = []
    for seed in range(300):
        m = StateEstimateModel(p, 0.0025, np.random.default_rng(seed))
        e = m.sample(QuadState(p_W_m=np.array([1.0, 2.0, 3.0])))
        errs.append([*(e.p_W_m - [1.0, 2.0, 3.0]), *np.degrees(euler_from_quat(e.q_WB_xyzw)), *e.v_W_mps])
    errs = np.array(errs)
    hz = math.hypot(p.horizontal_drift_std_m, p.horizontal_noise_std_m)
    vz = math.hypot(p.vertical_drift_std_m, p.vertical_noise_std_m)
    assert errs[:, 0].std() == pytest.approx(hz, rel=0.15)
    assert errs[:, 2].std() == pytest.approx(vz, rel=0.15)
    assert errs[:, 3].std() == pytest.approx(p.attitude_noise_std_deg, rel=0.15)
    assert errs[:, 6].std() == pytest.approx(p.velocity_noise_std_mps, rel=0.15)
    # the horizontal error drifts slowly: nearly the same a second later
    m = StateEstimateModel(p, 0.0025, np.random.default_rng(5))
    a = m.sample(QuadState()).p_W_m
    for _ in range(399):
        m.sample(QuadState())
    b = m.sample(QuadState()).p_W_m
    assert np.linalg.norm(b[:2] - a[:2]) < 0.2


def test_gauss_markov_autocorrelation():
    gm = GaussMarkov(1.0, 0.1, 0.01, np.random.default_rng(4), dim=20000)
    a = gm.value.copy()
    b = gm.step().copy()
    assert np.corrcoef(a, b)[0, 1] == pytest.approx(math.exp(-0.1), abs=0.02)
    assert b.std() == pytest.approx(1.0, rel=0.03)


def test_delay_line_delivers_after_latency_with_original_stamp():
    d = DelayLine(20)
    d.push(0, "a")
    d.push(10, "b")
    assert d.pop_due(19) == []
    assert d.pop_due(20) == [(0, "a")]
    assert d.pop_due(100) == [(10, "b")]


def test_wind_mean_turbulence_and_gust_shape():
    from rover_sim.core.disturbances import WindModel, WindParams

    p = WindParams(enabled=True, mean_speed_mps=3.0, mean_direction_deg=90.0, turbulence_std_mps=0.5,
                   turbulence_time_constant_s=0.5, gust_rate_per_s=0.0)
    wind = WindModel(p, np.random.default_rng(8))
    w = np.array([wind.sample(k * 0.0025, 0.0025) for k in range(200_000)])  # 500 s
    assert w[:, 1].mean() == pytest.approx(3.0, abs=0.05)  # blowing north
    assert w[:, 0].mean() == pytest.approx(0.0, abs=0.05)
    assert w[:, 0].std() == pytest.approx(0.5, rel=0.1)
    # one (1 - cos) gust, no turbulence: peak gust_peak_mps at half its duration
    p = WindParams(enabled=True, turbulence_std_mps=0.0, gust_rate_per_s=1e6, gust_peak_mps=2.0,
                   gust_duration_s=2.0)
    wind = WindModel(p, np.random.default_rng(9))
    speeds = [np.linalg.norm(wind.sample(k * 0.01, 0.01)) for k in range(201)]
    assert speeds[0] == pytest.approx(0.0, abs=1e-12)
    assert speeds[100] == pytest.approx(2.0, rel=1e-9)
    assert speeds[50] == pytest.approx(1.0, rel=1e-6)
    assert not WindModel(WindParams(), np.random.default_rng(0)).sample(0.0, 0.01).any()


def test_rover_gps_error_is_metre_level_and_slow():
    from rover_sim.core.sensors import RoverGpsModel, RoverGpsParams

    p = RoverGpsParams()
    first = np.array([RoverGpsModel(p, np.random.default_rng(s)).sample(np.zeros(3)) for s in range(400)])
    assert first[:, 0].std() == pytest.approx(math.hypot(p.drift_std_m, p.noise_std_m), rel=0.12)
    m = RoverGpsModel(p, np.random.default_rng(3))
    a = np.array([m.sample(np.zeros(3)) for _ in range(50)])  # 10 s at 5 Hz
    # the slow part barely moves in 10 s: consecutive fixes differ by ~ the white noise only
    assert np.diff(a[:, 0]).std() == pytest.approx(math.sqrt(2) * p.noise_std_m, rel=0.3)
