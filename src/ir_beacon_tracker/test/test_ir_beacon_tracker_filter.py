"""Kalman filter and the tracker pipeline on synthetic scenarios with known truth."""

import dataclasses
import math

import numpy as np
import pytest
from ir_beacon_tracker.core import kalman
from ir_beacon_tracker.core.detection import DetectorParams
from ir_beacon_tracker.core.geometry import project_relative
from ir_beacon_tracker.core.history import ImuHistory, ImuSample, OdomHistory
from ir_beacon_tracker.core.tracker import BeaconTracker, CameraFrame, Phase, TrackerParams
from ir_beacon_tracker.testing.synth import (
    Truth,
    blank_image,
    draw_ellipse,
    ideal_imu,
    lidar_range,
    render_beacon,
    run_scenario,
    to_mono8,
)
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.rotations import quat_from_euler, rotation_from_quat
from precland_common.core.state import VehicleState
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2

CAM = CameraModel()
MOUNT = CameraMount()
# The synthetic frames here are stamped at their exposure: configured as a user of such a camera
# would (the defaults are for a Pixy stamped on arrival; test_ir_beacon_tracker_time_offset.py).
EXPOSURE_STAMPED = {"time_offset_estimation": False, "time_offset_initial_s": 0.0, "timestamp_sigma_s": 0.002}
PARAMS = TrackerParams(**EXPOSURE_STAMPED)


def _tracker(**overrides) -> BeaconTracker:
    return BeaconTracker(TrackerParams(**{**EXPOSURE_STAMPED, **overrides}), DetectorParams(), MOUNT)


def _lidar(truth):
    return lidar_range(truth, PARAMS.platform_length_m, PARAMS.platform_width_m, PARAMS.platform_height_m)


def _chase(v_T=(2.0, 0.5, 0.0), v_V=(1.95, 0.45, 0.0), offset=(0.3, -0.2), altitude_m=3.0):
    """Target on a straight line; the vehicle flies nearly parallel, slightly tilted and yawed.

    p_rel = offset + (v_T - v_V) t (horizontal), so the beacon stays in view for seconds.
    """
    v_T, v_V = np.array(v_T), np.array(v_V)

    def truth_at(t):
        p_T = np.array([0.0, 0.0, 0.2]) + v_T * t
        p_V = np.array([-offset[0], -offset[1], altitude_m]) + v_V * t
        roll, pitch = 0.05 * math.sin(2.0 * t), 0.08 * math.cos(1.5 * t)
        q = quat_from_euler(roll, pitch, 0.3)
        w = np.array([0.1 * math.cos(2.0 * t), -0.12 * math.sin(1.5 * t), 0.0])
        return Truth(t, p_V, v_V, q, w, p_T, v_T)

    return truth_at


def _render(rng, hide=lambda t: False, extra=lambda truth: ()):
    def render(truth):
        img, _ = render_beacon(truth.p_rel_W_m, truth.q_WB_xyzw, CAM, MOUNT, rng)
        if hide(truth.t_s):
            img = blank_image(CAM, 8.0, 2.0, rng)
        for uv in extra(truth):
            draw_ellipse(img, uv, 2.0, 2.0, 250.0)
        return to_mono8(img)

    return render


# --- pure Kalman functions -------------------------------------------------------------------

MODEL = kalman.ProcessModel(1.0, 0.1, 1.0, 0.05, 0.2)


def test_update_with_equal_prior_and_measurement_noise_averages_and_halves():
    x, P = np.zeros(kalman.N), np.eye(kalman.N) * 0.04
    x[:3] = [1.0, 2.0, 3.0]
    z, R = np.array([1.2, 1.8, 3.4]), np.eye(3) * 0.04
    x2, P2 = kalman.update(x, P, z, R)
    assert np.allclose(x2[:3], [1.1, 1.9, 3.2])
    assert np.allclose(np.diag(P2)[:3], 0.02)
    assert np.allclose(x2[3:], 0.0) and np.allclose(np.diag(P2)[3:], 0.04)


def test_joseph_update_equals_the_textbook_form():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(kalman.N, kalman.N))
    P = A @ A.T + np.eye(kalman.N)
    B = rng.normal(size=(3, 3))
    R = B @ B.T + 0.1 * np.eye(3)
    x, z = rng.normal(size=kalman.N), rng.normal(size=3)
    x2, P2 = kalman.update(x, P, z, R)
    S = kalman.H @ P @ kalman.H.T + R
    K = P @ kalman.H.T @ np.linalg.inv(S)
    assert np.allclose(x2, x + K @ (z - kalman.H @ x), atol=1e-12)
    assert np.allclose(P2, (np.eye(kalman.N) - K @ kalman.H) @ P, atol=1e-12)


@pytest.mark.parametrize("dt", [0.0025, 0.02, 0.5])
def test_gauss_markov_blocks_keep_their_stationary_variance(dt):
    # Started at the stationary variance, the target-acceleration and IMU-error blocks stay there.
    F, Q = kalman.transition(dt, MODEL), kalman.process_noise(dt, MODEL)
    for block, var in ((kalman.A_T, MODEL.sigma_a() ** 2), (kalman.B_A, np.full(3, MODEL.sigma_c_mps2 ** 2))):
        P = np.zeros((kalman.N, kalman.N))
        P[block, block] = np.diag(var)
        _, P2 = kalman.predict(np.zeros(kalman.N), P, F, Q)
        assert np.allclose(np.diag(P2[block, block]), var, rtol=1e-12)


TURN_MODEL = kalman.ProcessModel(0.5, 0.1, 1.0, 0.05, 0.2, turn_accel_sigma_mps2=1.5,
                                 turn_time_constant_s=4.0)


@pytest.mark.parametrize("imu", [True, False])
def test_step_matrices_are_transition_and_process_noise_exactly(imu):
    """The tracker's prediction evaluates the manoeuvre model once for both: the same numbers."""
    v_T, a_T = np.array([6.0, 8.0, 0.0]), np.array([-1.2, 0.9, 0.0])
    for model, kw in ((MODEL, {}), (TURN_MODEL, {"v_T_W_mps": v_T, "a_T_W_mps2": a_T})):
        F, Q = kalman.step_matrices(0.02, model, imu, **kw)
        assert np.array_equal(F, kalman.transition(0.02, model, imu, **kw))
        assert np.array_equal(Q, kalman.process_noise(0.02, model, imu, kw.get("v_T_W_mps")))


@pytest.mark.parametrize("dt", [0.02, 0.5])
def test_the_turn_model_holds_the_acceleration_across_the_track_and_damps_it_along(dt):
    v_T = np.array([6.0, 8.0, 0.0])  # 10 m/s, heading 53 deg
    u, n = v_T[:2] / 10.0, np.array([-0.8, 0.6])
    F = kalman.transition(dt, TURN_MODEL, v_T_W_mps=v_T)
    Q = kalman.process_noise(dt, TURN_MODEL, v_T_W_mps=v_T)
    a = np.zeros(kalman.N)
    a[6:8] = 1.5 * n + 0.4 * u
    a_next = (F @ a)[6:8]
    assert a_next @ n == pytest.approx(1.5 * math.exp(-dt / 4.0))  # the turn persists (tau_n)
    assert a_next @ u == pytest.approx(0.4 * math.exp(-dt / 1.0))  # a speed change does not (tau_a)
    # Started at the stationary covariance of the velocity frame, it stays there.
    P = np.zeros((kalman.N, kalman.N))
    U = np.column_stack((u, n))
    P[6:8, 6:8] = U @ np.diag([0.5 ** 2, 1.5 ** 2]) @ U.T
    P[8, 8] = 0.1 ** 2
    _, P2 = kalman.predict(np.zeros(kalman.N), P, F, Q)
    assert np.allclose(P2[6:9, 6:9], P[6:9, 6:9], atol=1e-12)


def test_the_turn_model_is_singer_when_off_slow_or_without_a_velocity():
    singer = kalman.transition(0.02, MODEL)
    off = kalman.ProcessModel(1.0, 0.1, 1.0, 0.05, 0.2, turn_accel_sigma_mps2=1.5, turn_time_constant_s=0.0)
    for model, v_T in ((off, np.array([5.0, 0.0, 0.0])), (TURN_MODEL, np.array([0.2, 0.1, 0.0])),
                       (TURN_MODEL, None)):
        F = kalman.transition(0.02, model, v_T_W_mps=v_T)
        assert np.allclose(F[6:9, 6:9], singer[6:9, 6:9])


@pytest.mark.parametrize("imu", [True, False])
def test_predict_moves_the_relative_state_by_target_minus_true_vehicle_motion(imu):
    dt = 0.1
    x = np.zeros(kalman.N)
    x[kalman.P_REL] = [1.0, 0.0, -3.0]
    x[kalman.V_REL] = [2.0, 0.0, 0.0]
    x[kalman.A_T] = [0.0, 1.0, 0.0]
    x[kalman.B_A] = [0.0, 0.0, 0.2]  # the IMU reads 0.2 m/s^2 too much upwards
    # The vehicle accelerated at 1.5 m/s^2 along x (as measured): dv = 0.15 m/s, dp = 0.0075 m.
    dp_V, dv_V = np.array([0.0075, 0.0, 0.0]), np.array([0.15, 0.0, 0.0])
    x2, _ = kalman.predict(x, np.eye(kalman.N), kalman.transition(dt, MODEL, imu),
                           np.zeros((kalman.N, kalman.N)), kalman.input_vector(dp_V, dv_V))
    # The true vehicle acceleration is the measured one minus b_a (an IMU input only).
    b = 0.2 if imu else 0.0
    assert np.allclose(x2[kalman.P_REL], [1.0 + 0.2 - 0.0075, 0.5 * dt * dt, -3.0 + 0.5 * b * dt * dt])
    assert np.allclose(x2[kalman.V_REL], [2.0 - 0.15, 0.1, b * dt])
    assert np.allclose(x2[kalman.A_T], [0.0, math.exp(-dt / MODEL.tau_a_s), 0.0])
    assert np.allclose(x2[kalman.B_A], [0.0, 0.0, 0.2 * math.exp(-dt / MODEL.tau_c_s)])


@pytest.mark.parametrize("imu", [True, False])
def test_the_motion_input_error_is_white_noise_on_relative_position_and_velocity(imu):
    """Q of (p_rel, v_rel) per axis: q [dt^3/3, dt^2/2; dt^2/2, dt] with the accelerometer's noise
    density (IMU), or the change of the odometry's Gauss-Markov velocity error over dt."""
    dt = 0.02
    Q = kalman.process_noise(dt, MODEL, imu)
    q = MODEL.accel_noise_mps2_per_sqrt_hz ** 2 if imu else \
        2.0 * MODEL.sigma_b_mps ** 2 * (1.0 - math.exp(-dt / MODEL.tau_b_s)) / dt
    # var(dv) of the odometry input is that of b(t1) - b(t0): 2 sigma^2 (1 - phi).
    assert Q[3, 3] == pytest.approx(q * dt)
    assert Q[0, 0] == pytest.approx(q * dt ** 3 / 3.0) and Q[0, 3] == pytest.approx(q * dt ** 2 / 2.0)
    assert Q[0, 1] == 0.0 and Q[3, 4] == 0.0


def test_imu_motion_integrates_the_world_acceleration_held_forward():
    """Specific force rotated with the odometry's attitude (yawed 90 deg here), plus gravity,
    held from each sample to the next; a sample at the interval's end does not count."""
    q = quat_from_euler(0.0, 0.0, math.pi / 2)
    odom = OdomHistory(1.0, 0.1)
    imu = ImuHistory(1.0, 0.02)
    a_W = np.array([1.0, -0.5, 0.2])
    f_B = rotation_from_quat(q).T @ (a_W + np.array([0.0, 0.0, GRAVITY_MPS2]))
    for k in range(41):
        t = 0.0025 * k
        odom.add(VehicleState(t, np.zeros(3), np.zeros(3), q, np.zeros(3)))
        imu.add(ImuSample(t, f_B))
    dp, dv = imu.motion(0.011, 0.031, odom)
    assert np.allclose(dv, a_W * 0.02) and np.allclose(dp, 0.5 * a_W * 0.02 ** 2)
    imu.add(ImuSample(0.1025, f_B * 100.0))  # stamped at the end of the next interval: not used
    dp2, dv2 = imu.motion(0.08, 0.1025, odom)  # 2.5 ms past the odometry: attitude carried forward
    assert np.allclose(dv2, a_W * 0.0225)
    assert imu.motion(-0.01, 0.02, odom) is None  # no sample at or before t0
    assert imu.motion(0.05, 0.2, odom) is None  # the last sample too long before t1
    assert not imu.add(ImuSample(0.11, np.array([math.nan, 0.0, 9.8])))
    assert not imu.add(ImuSample(0.11, np.array([0.0, 0.0, 17.0 * GRAVITY_MPS2])))


def test_a_frame_waits_for_the_imu_while_it_is_alive_so_arrival_order_never_matters():
    """Lockstep exactness (wait_for_imu, as the node sets it in lockstep): the odometry covering a
    frame is not enough while /quad/imu flows; the frame is processed once the IMU samples before
    its stamp are in, so IMU delivered in bursts after the odometry gives the same results as IMU
    delivered first. A dead IMU is not waited for; on a vehicle (no wait) the bursts differ."""
    def feed(burst: int, imu_until_s: float = 1.0, wait: bool = True):
        tracker, out, queue = _tracker(), [], []
        tracker.wait_for_imu = wait
        for k in range(200):
            t = 0.0025 * k
            if k % 8 == 0 and k > 0:
                out += tracker.submit_frame(_frame(t))
            if t <= imu_until_s:  # a ramp of acceleration along x: not the odometry's motion
                queue.append(ImuSample(t, np.array([0.01 * k, 0.0, GRAVITY_MPS2])))
            if burst == 1:
                for sample in queue:
                    out += tracker.add_imu(sample)[1]
                queue.clear()
            out += tracker.add_odom(_level(t))[1]
            if burst > 1 and k % burst == burst - 1:
                for sample in queue:
                    out += tracker.add_imu(sample)[1]
                queue.clear()
        return [(r.t_s, r.visible, None if r.estimate is None else tuple(r.estimate.p_rel_W_m)) for r in out]

    first, bursts = feed(1), feed(3)
    assert len(first) == 24 and first[-1][2] is not None and bursts == first
    assert feed(1, imu_until_s=0.0) != first  # the IMU changes the estimates (else this test shows nothing)
    assert len(feed(3, imu_until_s=0.05)) == 24  # it stops at 50 ms: later frames go on the odometry
    assert feed(3, wait=False) != first  # processed at once, with the IMU that had arrived


def test_turn_rate_is_zero_straight_and_v_cross_a_over_v_squared_in_a_turn():
    assert kalman.turn_rate_radps(np.array([2.0, 0.0]), np.array([0.5, 0.0]), 0.3) == pytest.approx(0.0)
    assert kalman.turn_rate_radps(np.array([2.0, 0.0]), np.array([0.0, 1.2]), 0.3) == pytest.approx(0.6)
    assert kalman.turn_rate_radps(np.array([0.1, 0.0]), np.array([0.0, 1.2]), 0.3) is None


# --- the tracker -----------------------------------------------------------------------------

@pytest.mark.parametrize("v_T", [(2.0, 0.5, 0.0), (-1.0, 1.5, 0.0)])
def test_filter_converges_to_a_constant_target_velocity(v_T):
    # Relative velocity 0.1 v_T; the beacon crosses the view from -0.25 v_T to +0.25 v_T.
    truth_at = _chase(v_T=v_T, v_V=(0.9 * v_T[0], 0.9 * v_T[1], 0.0), offset=(-0.25 * v_T[0], -0.25 * v_T[1]))
    tracker = _tracker()
    results = run_scenario(tracker, truth_at, 5.0, _render(np.random.default_rng(1)), CAM, lidar=_lidar)
    tracked = [(r, tr) for r, tr in results if r.estimate is not None]
    assert len(results) == 250 and all(r.rejected is None for r, _ in results)
    # A 99 % gate on a consistent filter rejects ~1 % of good measurements.
    assert sum(r.visible for r, _ in results) >= 0.97 * len(results)
    late = [(r, tr) for r, tr in tracked if tr.t_s > 3.0]
    v_err = np.array([r.estimate.v_target_W_mps - tr.v_T_W_mps for r, tr in late])
    p_err = np.array([r.estimate.p_rel_W_m - tr.p_rel_W_m for r, tr in late])
    assert np.sqrt(np.mean(np.sum(v_err[:, :2] ** 2, axis=1))) < 0.08
    assert np.max(np.abs(p_err)) < 0.05
    r, tr = late[-1]
    # The target's velocity is the relative one plus the odometry's (exact here).
    assert np.allclose(r.estimate.v_target_W_mps, r.estimate.v_rel_W_mps + tr.v_V_W_mps)
    assert np.linalg.norm(r.estimate.v_rel_W_mps - 0.1 * np.array(v_T)) < 0.1
    # The covariance is consistent with the error (no over-confidence): NEES of position.
    nees = [e @ np.linalg.solve(r.estimate.P_p_m2, e) for e, (r, _) in zip(p_err, late)]
    assert np.mean(nees) < 3.0 * 3.0


def test_estimates_start_after_the_init_window_and_carry_the_frame_stamp():
    tracker = _tracker(init_detections=5)
    results = run_scenario(tracker, _chase(), 0.5, _render(np.random.default_rng(2)), CAM, lidar=_lidar)
    phases = [r.phase for r, _ in results]
    assert phases[:4] == [Phase.INITIALISING] * 4 and phases[4] is Phase.TRACKING
    assert [r.estimate is None for r, _ in results[:4]] == [True] * 4
    assert all(r.estimate is not None for r, _ in results[4:])
    assert all(r.estimate.t_s == r.t_s == tr.t_s for r, tr in results[4:])


def test_an_outlier_frame_is_gated_out():
    jump = 1.5  # s: for one frame the beacon is replaced by a blob 40 px away

    rng = np.random.default_rng(3)
    beacon = _render(rng)

    def render(truth):
        if abs(truth.t_s - jump) < 1e-9:
            img = blank_image(CAM, 8.0, 2.0, rng)
            draw_ellipse(img, (60.0, 40.0), 2.0, 2.0, 250.0)
            return to_mono8(img)
        return beacon(truth)

    results = run_scenario(_tracker(), _chase(), 2.0, render, CAM, lidar=_lidar)
    by_t = {round(tr.t_s, 6): (r, tr) for r, tr in results}
    r, tr = by_t[jump]
    assert not r.visible and r.frame_note == "gated"
    assert np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) < 0.05  # prediction only
    r_next, tr_next = by_t[round(jump + 0.02, 6)]
    assert r_next.visible and np.linalg.norm(r_next.estimate.p_rel_W_m - tr_next.p_rel_W_m) < 0.05


def test_the_predicted_position_picks_the_beacon_among_beacon_like_distractors():
    # From t = 1 s two beacon-like blobs at fixed pixels appear; one is brighter than the beacon.
    def extra(truth):
        return [(40.0, 30.0), (280.0, 170.0)] if truth.t_s >= 1.0 else []

    results = run_scenario(_tracker(), _chase(), 3.0, _render(np.random.default_rng(4), extra=extra), CAM,
                           lidar=_lidar)
    late = [(r, tr) for r, tr in results if tr.t_s >= 1.0]
    assert all(len(r.blobs) == 3 for r, _ in late)
    assert all(r.visible for r, _ in late)
    err = max(np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) for r, tr in late)
    assert err < 0.05


def test_a_persistent_jump_is_followed_after_switch_detections_frames():
    # At t = 1.5 s the beacon is 1.2 m away from where the filter expects it, and stays there
    # (the first lock was on the wrong source): the filter switches after switch_detections frames.
    base, jump_t, shift = _chase(), 1.5, np.array([0.0, 1.2, 0.0])

    def truth_at(t):
        tr = base(t)
        return dataclasses.replace(tr, p_T_W_m=tr.p_T_W_m + (shift if t >= jump_t else 0.0))

    tracker = _tracker(switch_detections=25)
    results = run_scenario(tracker, truth_at, 2.5, _render(np.random.default_rng(9)), CAM, lidar=_lidar)
    after = [(r, tr) for r, tr in results if tr.t_s >= jump_t - 1e-9]
    k = next(i for i, (r, _) in enumerate(after) if r.frame_note == "switched")
    assert 24 <= k <= 26  # switch_detections consistent frames (the first one starts the candidate)
    assert all(r.frame_note == "gated" and not r.visible for r, _ in after[:k])
    assert after[k][0].visible
    err = [np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) for r, tr in after[k:]]
    assert max(err) < 0.05


def _ground_source(p_W):
    """extra() for _render: a beacon-like static IR source on the ground at p_W."""
    def extra(truth):
        uv = project_relative(np.asarray(p_W) - truth.p_V_W_m, truth.q_WB_xyzw, CAM, MOUNT)
        return [uv] if uv is not None and CAM.contains(uv) else []
    return extra


def test_a_static_source_does_not_take_over_while_the_moving_beacon_is_hidden():
    # Beacon (2 m/s) hidden 1.5-2.3 s; a static ground source stays in view all that time,
    # longer than switch_detections frames: switching to it would mean braking from 2 m/s.
    hidden = (1.5, 2.3)
    source = _ground_source((3.2, 1.8, 0.0))
    render = _render(np.random.default_rng(13), hide=lambda t: hidden[0] <= t < hidden[1], extra=source)
    results = run_scenario(_tracker(), _chase(), 3.0, render, CAM, lidar=_lidar)
    during = [(r, tr) for r, tr in results if hidden[0] <= tr.t_s < hidden[1]]
    assert sum(len(r.blobs) == 1 for r, _ in during) >= 35  # seen far longer than 25 frames
    assert not any(r.visible or r.frame_note == "switched" for r, _ in during)
    after = [(r, tr) for r, tr in results if tr.t_s >= hidden[1] + 0.1]
    assert after and all(r.visible for r, _ in after)
    assert max(np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) for r, tr in after) < 0.05


def test_a_first_lock_on_a_static_source_gives_way_to_the_moving_beacon():
    # Only a static source is in view until 1 s (the filter locks on it), then only the beacon.
    source = _ground_source((0.7, 0.5, 0.0))
    render = _render(np.random.default_rng(14), hide=lambda t: t < 1.0,
                     extra=lambda truth: source(truth) if truth.t_s < 1.0 else [])
    results = run_scenario(_tracker(), _chase(), 2.5, render, CAM, lidar=_lidar)
    locked = [r for r, tr in results if 0.3 <= tr.t_s < 1.0 and r.phase is Phase.TRACKING and r.visible]
    assert len(locked) >= 10  # the filter did lock on the source
    k = next(i for i, (r, _) in enumerate(results) if r.frame_note == "switched")
    assert 1.4 < results[k][1].t_s < 1.6  # ~switch_detections frames after the beacon appeared
    assert max(np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) for r, tr in results[k:]) < 0.05


def test_flickering_sources_never_take_over_a_hidden_beacon():
    rng_spots = np.random.default_rng(10)

    def extra(truth):  # one bright source at a new random place every frame from t = 1 s
        return [tuple(rng_spots.uniform([20, 20], [300, 180]))] if truth.t_s >= 1.0 else []

    render = _render(np.random.default_rng(11), hide=lambda t: t >= 1.0, extra=extra)
    results = run_scenario(_tracker(), _chase(), 2.5, render, CAM, lidar=_lidar)
    late = [r for r, tr in results if 1.0 <= tr.t_s]
    assert all(len(r.blobs) == 1 for r in late)
    assert not any(r.frame_note == "switched" for r in late)
    # Known limit: the coasting gate grows, and a flicker that lands inside it is fused (which
    # also restarts the reset timeout); most are gated out.
    assert sum(r.visible for r in late) <= 0.15 * len(late)


def test_estimate_is_predicted_while_unseen_then_reset_after_the_timeout():
    hide_from = 2.0
    tracker = _tracker(reset_timeout_s=0.5, init_window_s=0.3)
    render = _render(np.random.default_rng(5), hide=lambda t: hide_from <= t < 3.0)
    results = run_scenario(tracker, _chase(), 3.5, render, CAM, lidar=_lidar)
    hidden = [(r, tr) for r, tr in results if hide_from <= tr.t_s < 3.0]
    assert not any(r.visible for r, _ in hidden)
    predicted = [(r, tr) for r, tr in hidden if tr.t_s - (hide_from - 0.02) <= 0.5 + 1e-9]
    lost = [(r, tr) for r, tr in hidden if tr.t_s - (hide_from - 0.02) > 0.5 + 1e-9]
    assert predicted and lost
    assert all(r.estimate is not None for r, _ in predicted)
    # Coasting on the estimated target velocity: error stays small over 0.5 s.
    assert max(np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) for r, tr in predicted) < 0.1
    assert all(r.estimate is None and r.phase is Phase.EMPTY for r, _ in lost)
    # Seen again: restarts and tracks again after the init window.
    back = [(r, tr) for r, tr in results if tr.t_s >= 3.0]
    assert back[0][0].phase is Phase.INITIALISING and back[0][0].visible
    assert back[-1][0].phase is Phase.TRACKING


def test_platform_edge_and_ground_under_the_lidar_give_the_right_plane():
    # The beacon 1 m to the side: the lidar sees the ground, the beacon plane is 0.2 m higher.
    truth_at = _chase(offset=(0.0, 1.0), altitude_m=4.0)
    results = run_scenario(_tracker(), truth_at, 1.0, _render(np.random.default_rng(6)), CAM, lidar=_lidar)
    r, tr = results[-1]
    assert r.plane.source == "lidar_ground"
    assert r.plane.height_m == pytest.approx(-tr.p_rel_W_m[2], abs=0.01)
    assert np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) < 0.05


def test_without_lidar_the_altitude_is_used():
    results = run_scenario(_tracker(), _chase(), 0.4, _render(np.random.default_rng(7)), CAM, lidar=None)
    r, tr = results[-1]
    assert r.plane.source == "altitude"
    assert np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) < 0.05


def test_extrapolation_compensates_the_camera_latency():
    truth_at = _chase()
    tracker = _tracker()
    results = run_scenario(tracker, truth_at, 3.0, _render(np.random.default_rng(8)), CAM, lidar=_lidar)
    r, tr = results[-5]  # stamp 2.92 s; odometry runs to 3.0 s
    now = truth_at(tr.t_s + 0.06)
    ahead = tracker.extrapolate(r.estimate, now.t_s)
    assert np.linalg.norm(ahead.p_rel_W_m - now.p_rel_W_m) < 0.03
    # Without compensation the estimate would be off by (v_T - v_V) * 0.06 s plus the noise.
    assert ahead.P_p_m2[0, 0] > r.estimate.P_p_m2[0, 0]


def _frame(t, img=None):
    if img is None:
        img, _ = render_beacon(np.array([0.0, 0.0, -2.0]), np.array([0, 0, 0, 1.0]), CAM, MOUNT,
                               np.random.default_rng(0))
        img = to_mono8(img)
    return CameraFrame(t, img, CAM, key=int(t * 1e3))


def _level(t, q=(0.0, 0.0, 0.0, 1.0)):
    return VehicleState(t, np.array([0.0, 0.0, 2.2]), np.zeros(3), np.array(q), np.zeros(3))


def test_frames_wait_for_odometry_covering_their_stamp():
    tracker = _tracker()
    tracker.add_odom(_level(0.0))
    assert tracker.submit_frame(_frame(0.01)) == []  # odometry not there yet
    accepted, results = tracker.add_odom(_level(0.02))
    assert accepted and len(results) == 1 and results[0].rejected is None and results[0].visible
    assert results[0].key == 10


def test_a_frame_just_newer_than_the_odometry_is_processed_with_the_state_carried_forward():
    # Lockstep with zero camera latency: the image of step k comes before the odometry of step k.
    tracker = _tracker(odom_max_extrapolation_s=0.005)
    q = quat_from_euler(0.0, 0.0, 0.0)
    w = np.array([0.0, 0.0, 2.0])  # yawing at 2 rad/s
    tracker.add_odom(VehicleState(0.0, np.array([0.0, 0.0, 2.2]), np.array([1.0, 0.0, 0.0]), q, w))
    state = tracker.odom.at(0.004)
    assert np.allclose(state.p_W_m, [0.004, 0.0, 2.2])
    assert np.allclose(state.q_WB_xyzw, quat_from_euler(0.0, 0.0, 0.008), atol=1e-12)
    assert tracker.odom.at(0.006) is None
    results = tracker.submit_frame(_frame(0.004))
    assert len(results) == 1 and results[0].rejected is None and results[0].visible
    assert tracker.submit_frame(_frame(0.01)) == []  # beyond the limit: waits for odometry


def test_run_scenario_without_camera_latency_matches_the_latency_case():
    rng_a, rng_b = np.random.default_rng(12), np.random.default_rng(12)
    late = run_scenario(_tracker(), _chase(), 1.0, _render(rng_a), CAM, lidar=_lidar)
    now = run_scenario(_tracker(), _chase(), 1.0, _render(rng_b), CAM, lidar=_lidar, camera_latency_s=0.0)
    assert len(late) == len(now) == 50
    err_late = [np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) for r, tr in late if r.estimate]
    err_now = [np.linalg.norm(r.estimate.p_rel_W_m - tr.p_rel_W_m) for r, tr in now if r.estimate]
    # 2.5 ms of carried-forward attitude costs nothing measurable at these rates.
    assert abs(max(err_now) - max(err_late)) < 0.005  # the largest is the first estimate in both
    assert max(err_now[10:]) < 0.01 and abs(np.mean(err_now) - np.mean(err_late)) < 0.002


def test_bad_frames_and_nan_attitude_are_rejected_without_output():
    tracker = _tracker()
    for k in range(5):
        tracker.add_odom(_level(0.1 * k))
    assert tracker.submit_frame(_frame(0.1, np.zeros((100, 100), np.uint8)))[0].rejected == "image_size"
    assert tracker.submit_frame(_frame(0.1, np.zeros((200, 320), np.uint16)))[0].rejected == "image_type"
    assert tracker.submit_frame(_frame(-1.0))[0].rejected == "no_vehicle_state"
    assert tracker.submit_frame(_frame(0.2))[0].rejected is None
    assert tracker.submit_frame(_frame(0.15))[0].rejected == "out_of_order"
    accepted, _ = tracker.add_odom(_level(0.5, q=(math.nan, 0.0, 0.0, 1.0)))
    assert not accepted
    # Only NaN attitude after 0.4 s: a frame at 0.45 s waits, and is dropped, never processed.
    pending = [tracker.submit_frame(_frame(0.45 + 0.01 * k)) for k in range(4)]
    assert pending[:3] == [[], [], []] and pending[3][0].rejected == "no_vehicle_state"


@pytest.mark.parametrize("field,value", [("gate_chi2", 0.0), ("init_detections", 0), ("reset_timeout_s", 0.2),
                                         ("pixel_sigma_px", -1.0), ("max_pending_frames", 1.5),
                                         ("motion_input", "gps"), ("imu_max_gap_s", 0.0),
                                         ("target_turn_time_constant_s", -1.0),
                                         ("target_turn_accel_sigma_mps2", math.nan)])
def test_invalid_tracker_parameters_are_refused(field, value):
    with pytest.raises(ParameterError) as info:
        TrackerParams(**{field: value})
    assert info.value.name in (field, "init_window_s")


def _turning(v_mps=2.0, w_radps=0.6, offset=(0.05, -0.03), altitude_m=2.0):
    """Target on a circle (a rover in a steady turn); the vehicle flies the same circle, offset."""
    r = v_mps / w_radps

    def truth_at(t):
        th = w_radps * t
        p_T = np.array([r * math.sin(th), r * (1.0 - math.cos(th)), 0.2])
        v_T = np.array([v_mps * math.cos(th), v_mps * math.sin(th), 0.0])
        p_V = np.array([p_T[0] - offset[0], p_T[1] - offset[1], altitude_m])
        return Truth(t, p_V, v_T.copy(), quat_from_euler(0.0, 0.0, 0.0), np.zeros(3), p_T, v_T)

    return truth_at


def _turn_and_dropout(**overrides) -> tuple[float, float, float]:
    """(largest |a_T error| and mean turn rate over the last 10 estimates in view, p_rel error after
    a 0.6 s dropout) for a target in a steady turn: centripetal v w = 1.2 m/s^2 at 2 m/s."""
    hide_after = 3.0
    render = _render(np.random.default_rng(8), hide=lambda t: t > hide_after)
    results = run_scenario(_tracker(**overrides), _turning(), hide_after + 0.6, render, CAM, lidar=_lidar)
    seen = [(r, tr) for r, tr in results if r.estimate is not None and 2.0 < tr.t_s <= hide_after][-10:]
    a_true = [0.6 * np.array([-tr.v_T_W_mps[1], tr.v_T_W_mps[0]]) for _, tr in seen]
    a_err = max(float(np.linalg.norm(r.estimate.a_target_W_mps2[:2] - a)) for (r, _), a in zip(seen, a_true))
    omega = float(np.mean([r.estimate.turn_rate_radps for r, _ in seen]))
    r, tr = results[-1]
    assert not r.visible
    return a_err, omega, float(np.linalg.norm(r.estimate.p_rel_W_m[:2] - tr.p_rel_W_m[:2]))


def test_a_turning_target_gives_its_acceleration_and_turn_rate_and_is_predicted_through_a_dropout():
    a_err, omega, drop_m = _turn_and_dropout(target_turn_time_constant_s=8.0)  # the turn model on
    assert a_err < 0.2 and omega == pytest.approx(0.6, abs=0.08)
    # Straight-line coasting would be 0.5 a t^2 = 0.22 m off after 0.6 s; the turn model holds
    # the centripetal acceleration and turns it with the velocity.
    assert drop_m < 0.06
    # The Singer model alone (the default) pulls the acceleration towards zero: the steady turn
    # reads low (~40 % at the default sigma) and the dropout costs several times more.
    a_singer, omega_singer, drop_singer = _turn_and_dropout()
    assert a_singer > 2.0 * a_err and omega_singer < 0.45 and drop_singer > 2.0 * drop_m


def _coasting_drift_m(motion_input: str, seed: int, with_imu: bool = True) -> tuple[list[float], int]:
    """Horizontal |p_rel error| at the end of 0.5 s dropouts (every 2 s) while the odometry's
    velocity is off by a Gauss-Markov error of 0.2 m/s over 2 s (the reality profile's companion
    estimate); the vehicle flies straight at constant velocity, the IMU is exact (``with_imu``).
    Also returns the tracker's count of predictions that wanted the IMU and had none."""
    rng = np.random.default_rng(seed)
    state = {"b": np.zeros(3), "t": 0.0}

    def odom(tr):
        dt = tr.t_s - state["t"]
        phi = math.exp(-dt / 2.0)
        state["b"] = phi * state["b"] + 0.2 * math.sqrt(1.0 - phi * phi) * rng.normal(size=3) * [1, 1, 0]
        state["t"] = tr.t_s
        s = tr.vehicle_sample()
        return VehicleState(s.t_s, s.p_W_m, s.v_W_mps + state["b"], s.q_WB_xyzw, s.w_B_radps)

    truth_at = _chase(v_V=(2.0, 0.5, 0.0))
    hidden = lambda t: (t % 2.0) > 1.5  # noqa: E731
    tracker = _tracker(motion_input=motion_input)
    render = _render(np.random.default_rng(seed + 100), hide=hidden)
    results = run_scenario(tracker, truth_at, 8.0, render, CAM, lidar=_lidar, odom=odom,
                           imu=ideal_imu(truth_at) if with_imu else None)
    ends = [(r, tr) for r, tr in results if r.estimate is not None and abs(tr.t_s % 2.0 - 1.98) < 1e-6]
    return [float(np.linalg.norm(r.estimate.p_rel_W_m[:2] - tr.p_rel_W_m[:2])) for r, tr in ends], \
        tracker.motion_from_odometry


def test_the_imu_keeps_the_coasting_prediction_off_the_odometry_velocity_error():
    """Through dropouts the odometry-driven filter drifts with the odometry's error (it reads
    each change of that error as the vehicle accelerating); driven by the IMU it does not, on the
    same frames and odometry."""
    imu_runs = [_coasting_drift_m("imu", s) for s in range(3)]
    imu = np.concatenate([drift for drift, _ in imu_runs])
    odometry = np.concatenate([_coasting_drift_m("odometry", s)[0] for s in range(3)])
    assert len(imu) == len(odometry) >= 9
    assert np.mean(imu) < 0.5 * np.mean(odometry)
    assert np.mean(imu) < 0.02
    assert all(fallbacks == 0 for _, fallbacks in imu_runs)  # the IMU covered every prediction


def test_without_imu_messages_the_tracker_predicts_from_the_odometry_and_counts_it():
    """No /quad/imu (a vehicle whose bridge does not stream it): the same estimates as
    motion_input 'odometry', each prediction counted for the status."""
    wanted, fallbacks = _coasting_drift_m("imu", 0, with_imu=False)
    odometry, none_wanted = _coasting_drift_m("odometry", 0, with_imu=False)
    assert wanted == odometry and len(wanted) >= 3
    assert fallbacks > 100 and none_wanted == 0


def test_reconfigure_while_tracking_keeps_the_filter_and_uses_the_new_values():
    """A run-time parameter change (the node's `ros2 param set`): no reset, the next frame uses it."""
    tracker = _tracker()
    run_scenario(tracker, _chase(), 2.0, _render(np.random.default_rng(4)), CAM, lidar=_lidar)
    assert tracker.phase is Phase.TRACKING
    x_before, P_before = tracker._f.x.copy(), tracker._f.P.copy()
    looser = dataclasses.replace(PARAMS, gate_chi2=20.0, target_accel_sigma_horizontal_mps2=2.0)
    tracker.reconfigure(looser, DetectorParams(threshold_dn=50), MOUNT)
    assert tracker.phase is Phase.TRACKING
    assert np.array_equal(tracker._f.x, x_before) and np.array_equal(tracker._f.P, P_before)
    assert tracker.params.gate_chi2 == 20.0 and tracker.detector.threshold_dn == 50
    assert tracker.model.sigma_a()[0] == 2.0  # the process model was rebuilt from the new values
    with pytest.raises(ValueError, match="odom_history_s"):
        tracker.reconfigure(dataclasses.replace(PARAMS, odom_history_s=2.0), DetectorParams(), MOUNT)


def test_frames_stamped_far_ahead_cannot_push_good_frames_out_of_the_pending_queue():
    """Issue 16: a frame the odometry can never reach (a wrong clock, an hour ahead) must not
    take a place in the pending queue from the good frames behind it."""
    tracker = _tracker()
    for k in range(3):
        tracker.add_odom(_level(0.05 * k))
    for k in range(3):
        assert tracker.submit_frame(_frame(3600.0 + 0.02 * k)) == []  # waits: odometry never gets there
    good = []
    for k in range(3, 20):
        t = 0.05 * k
        results = tracker.submit_frame(_frame(t - 0.02))  # 30 ms ahead of the odometry: waits
        _, more = tracker.add_odom(_level(t))
        good += [r for r in results + more if r.t_s < 100.0]
    assert len(good) == 17 and all(r.rejected is None for r in good), [r.rejected for r in good]
    assert good[-1].estimate is not None


def test_a_non_finite_filter_state_resets_the_filter_and_never_reaches_an_output():
    """Odometry at 1e308 m/s is finite, but its displacement overflows: the filter resets to
    EMPTY (reported in the frame result) instead of publishing inf/NaN, then tracks again."""
    tracker = _tracker()

    def odom(t, v_x=0.0):
        return VehicleState(t, np.array([0.0, 0.0, 2.2]), np.array([v_x, 0.0, 0.0]),
                            np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))

    results = []
    for k in range(80):
        t = 0.02 * k
        v_x = 1e308 if k == 20 else 0.0
        tracker.add_odom(odom(t - 0.01, v_x))
        tracker.add_odom(odom(t, v_x))
        results += tracker.submit_frame(_frame(t))
    assert all(r.rejected is None for r in results)
    for r in results:
        if r.estimate is not None:
            e = r.estimate
            assert np.all(np.isfinite(np.concatenate((e.p_rel_W_m, e.v_rel_W_mps, e.P_p_m2.ravel()))))
    resets = [r for r in results if r.filter_reset is not None]
    assert resets and resets[0].filter_reset == "filter_reset_nonfinite"
    assert results[-1].estimate is not None and results[-1].phase is Phase.TRACKING


def _first_velocity_error_after(hide, **overrides) -> tuple[float, float]:
    """(|v_T error| of the first estimate after the beacon reappears, its time after reappearing)."""
    render = _render(np.random.default_rng(5), hide=lambda t: hide[0] <= t < hide[1])
    results = run_scenario(_tracker(reset_timeout_s=0.5, init_window_s=0.3, **overrides), _chase(), 3.6,
                           render, CAM, lidar=_lidar)
    r, tr = next((r, tr) for r, tr in results if tr.t_s >= hide[1] and r.estimate is not None)
    return float(np.linalg.norm(r.estimate.v_target_W_mps - tr.v_T_W_mps)), tr.t_s - hide[1]


def test_a_track_lost_shortly_before_gives_the_next_its_velocity():
    hide = (2.0, 3.0)  # lost (reset) at 2.5 s, seen again at 3.0 s
    without, t_without = _first_velocity_error_after(hide, velocity_prior_max_age_s=0.0)
    with_prior, t_with = _first_velocity_error_after(hide, velocity_prior_max_age_s=2.0)
    assert t_with == pytest.approx(t_without)  # the same init window either way
    assert with_prior < 0.03 and with_prior < 0.5 * without
    too_old, _ = _first_velocity_error_after(hide, velocity_prior_max_age_s=0.4)  # lost 0.5 s before
    assert too_old == pytest.approx(without)
