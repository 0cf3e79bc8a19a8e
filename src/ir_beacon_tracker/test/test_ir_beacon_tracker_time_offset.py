"""Camera time offset (core/time_offset.py, issue 13): images stamped on arrival, a known offset.

Synthetic runs with exact truth: the vehicle chases a target while rolling and pitching (the
body rates are what make a wrong pairing visible), images are exposed at t and stamped
t + offset (+ jitter), as a companion computer stamps a Pixy's frames on arrival.
"""

import dataclasses
import math

import numpy as np
import pytest
from ir_beacon_tracker.core import tracker as tracker_module
from ir_beacon_tracker.core.detection import DetectorParams
from ir_beacon_tracker.core.history import RangeSample
from ir_beacon_tracker.core.time_offset import Detection, TimeOffsetEstimator, TimeOffsetParams
from ir_beacon_tracker.core.tracker import BeaconTracker, CameraFrame, TrackerParams
from ir_beacon_tracker.testing.synth import Truth, lidar_range, render_beacon, to_mono8
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.rotations import quat_from_euler, rotation_from_quat
from precland_common.core.validation import ParameterError

CAM = CameraModel()
MOUNT = CameraMount()
ODOM_HZ, CAMERA_HZ = 400, 50


def _manoeuvring(t: float) -> Truth:
    """Target at 2 m/s; the vehicle 3 m up, close behind, rocking at ~2 Hz (an attitude loop at
    work) with body rates up to ~0.4 rad/s."""
    v_T = np.array([2.0, 0.3, 0.0])
    v_V = np.array([1.9, 0.35, 0.0])
    p_T = np.array([0.0, 0.0, 0.2]) + v_T * t
    p_V = np.array([-0.4, 0.2, 3.2]) + v_V * t
    roll, pitch = 0.03 * math.sin(12.0 * t), 0.04 * math.cos(10.0 * t)
    w = np.array([0.36 * math.cos(12.0 * t), -0.4 * math.sin(10.0 * t), 0.0])  # d(roll, pitch)/dt
    return Truth(t, p_V, v_V, quat_from_euler(roll, pitch, 0.2), w, p_T, v_T)


def _rocking_hard(t: float) -> Truth:
    """As _manoeuvring, rocking +-11 deg at ~2 Hz: body rates up to 2.4 rad/s (a vehicle braking
    into the approach)."""
    v_T, v_V = np.array([2.0, 0.3, 0.0]), np.array([1.9, 0.35, 0.0])
    roll, pitch = 0.2 * math.sin(12.0 * t), 0.2 * math.cos(10.0 * t)
    w = np.array([2.4 * math.cos(12.0 * t), -2.0 * math.sin(10.0 * t), 0.0])
    return Truth(t, np.array([-0.4, 0.2, 3.2]) + v_V * t, v_V, quat_from_euler(roll, pitch, 0.2), w,
                 np.array([0.0, 0.0, 0.2]) + v_T * t, v_T)


def _fly(tracker: BeaconTracker, offset_s: float, t_end_s: float, jitter_s: float = 0.0, seed: int = 3,
         hide=lambda t: False, truth_fn=_manoeuvring):
    """Feed odometry at 400 Hz, lidar at 100 Hz and frames exposed at 50 Hz, each delivered and
    stamped offset (+ uniform jitter, whole odometry steps, in order) after its exposure.
    Returns [(result, truth at the exposure)]."""
    rng = np.random.default_rng(seed)
    step = 1.0 / ODOM_HZ
    in_flight, out, truths, last_k = [], [], {}, -1
    for k in range(int(round(t_end_s * ODOM_HZ)) + 1):
        t = k * step
        truth = truth_fn(t)
        if k % (ODOM_HZ // CAMERA_HZ) == 0 and k > 0:
            lag_s = offset_s + (rng.uniform(-jitter_s, jitter_s) if jitter_s > 0.0 else 0.0)
            k_arrival = max(k + max(0, int(round(lag_s / step))), last_k + 1)
            last_k = k_arrival
            if hide(t):
                img = np.full((CAM.height_px, CAM.width_px), 8, dtype=np.uint8)
            else:
                img, _ = render_beacon(truth.p_rel_W_m, truth.q_WB_xyzw, CAM, MOUNT, rng)
                img = to_mono8(img)
            truths[k_arrival] = truth
            in_flight.append((k_arrival, img))
        results = []
        while in_flight and in_flight[0][0] <= k:
            k_arr, img = in_flight.pop(0)
            results += tracker.submit_frame(CameraFrame(k_arr * step, img, CAM, key=k_arr))
        results += tracker.add_odom(truth.vehicle_sample())[1]
        if k % (ODOM_HZ // 100) == 0:
            r = lidar_range(truth, 0.95, 0.75, 0.2)
            if r is not None:
                tracker.add_range(RangeSample(t, r), 0.05, 40.0)
        out += [(res, truths.pop(res.key)) for res in results]
    return out


def _tracker(**overrides) -> BeaconTracker:
    # The synthetic odometry is exact: its attitude sigma is set near what it is (3 mrad), not
    # the default 10 mrad, or the consistency search would trust every image 10x less.
    # The estimation is off by default (README): these runs switch it on, as a user would for a
    # camera stamped on arrival.
    params = {"attitude_sigma_rad": 0.003, "time_offset_estimation": True, **overrides}
    return BeaconTracker(TrackerParams(**params), DetectorParams(), MOUNT)


def _carried_error_m(result, truth: Truth) -> float:
    """Estimate error at the image stamp: the truth carried from the exposure to the stamp."""
    dt = result.t_s - truth.t_s
    p_rel_at_stamp = truth.p_rel_W_m + (truth.v_T_W_mps - truth.v_V_W_mps) * dt
    return float(np.linalg.norm(result.estimate.p_rel_W_m - p_rel_at_stamp))


def test_a_40_ms_offset_is_estimated_within_3_ms_and_the_track_is_kept():
    """Stamped 40 ms after the exposure, prior 0 +- 30 ms: the estimate converges to 40 +- 3 ms,
    the filter starts once and never resets, and the estimate at the stamp is within 5 cm."""
    results = _fly(_tracker(), 0.04, 4.0)
    starts = [r for r, _ in results if r.frame_note == "started"]
    assert len(starts) == 1
    late = [(r, tr) for r, tr in results if tr.t_s > 2.5]
    assert all(r.visible for r, _ in late)
    for r, _ in late:
        assert r.time_offset_s == pytest.approx(0.04, abs=0.003)
        assert 0.0 < r.time_offset_sigma_s < 0.01
    assert max(_carried_error_m(r, tr) for r, tr in late) < 0.05


def test_the_offset_is_what_saves_the_track():
    """The same run with the estimation off (t_d pinned at 0, today's pairing): the beacon is
    gated out and the filter restarts, or the estimate is several times worse."""
    on = _fly(_tracker(), 0.04, 4.0)
    off = _fly(_tracker(time_offset_estimation=False, time_offset_initial_s=0.0), 0.04, 4.0)

    def score(results):
        late = [(r, tr) for r, tr in results if tr.t_s > 2.5 and r.estimate is not None]
        restarts = sum(r.frame_note == "started" for r, _ in results)
        return restarts, max((_carried_error_m(r, tr) for r, tr in late), default=math.inf)

    restarts_off, err_off = score(off)
    restarts_on, err_on = score(on)
    assert restarts_on == 1
    assert restarts_off > 1 or err_off > 3.0 * err_on
    assert all(r.time_offset_s == 0.0 and r.time_offset_sigma_s == 0.0 for r, _ in off)


def test_jitter_of_10_ms_on_a_30_ms_offset_is_tolerated_without_a_reset():
    """Pixy on I2C polled at 50 Hz: +-10 ms per frame. With timestamp_sigma_s = 6 ms (the uniform
    distribution's sigma, what a user sets from the poll rate) the filter never restarts, no frame
    is gated once the mean offset is known (within 4 ms)."""
    results = _fly(_tracker(timestamp_sigma_s=0.006), 0.03, 5.0, jitter_s=0.01, seed=4)
    assert sum(r.frame_note == "started" for r, _ in results) == 1
    late = [r for r, tr in results if tr.t_s > 2.0]
    assert not any(r.frame_note == "gated" for r in late)
    assert late[-1].time_offset_s == pytest.approx(0.03, abs=0.004)


def test_the_offset_survives_a_filter_reset():
    """It belongs to the camera: the beacon hidden longer than the reset timeout empties the
    filter, the offset stays, and the new track starts with it."""
    results = _fly(_tracker(), 0.04, 5.0, hide=lambda t: 2.5 <= t < 3.8)
    hidden = [r for r, tr in results if 2.5 <= tr.t_s < 3.8]
    assert hidden[-1].estimate is None  # reset
    before = [r for r, tr in results if tr.t_s < 2.5][-1].time_offset_s
    assert before == pytest.approx(0.04, abs=0.003)
    # The last segment before the beacon vanished is taken once the gap shows; then it stays.
    settled = [r.time_offset_s for r, tr in results if 2.6 <= tr.t_s < 3.8]
    assert settled[0] == pytest.approx(before, abs=0.002) and set(settled) == {settled[0]}
    back = [(r, tr) for r, tr in results if tr.t_s >= 3.8]
    assert sum(r.frame_note == "started" for r, _ in back) == 1
    assert all(r.visible for r, _ in back[1:])


@pytest.mark.parametrize("rebuild", [True, False])
def test_a_track_built_on_a_wrong_prior_is_rebuilt_once_the_offset_is_known(rebuild, monkeypatch):
    """Stamped at exposure, the default prior says 40 +- 20 ms, the vehicle rocks at 2 rad/s: the
    first track's relative velocity is 3 m/s wrong. Once the first segment gives t_d ~ 0 the
    filter is rebuilt from the recent frames (within 5 cm, 0.2 m/s from t = 0.7 s on); without
    the rebuild the wrong track is kept until it times out (t = 1.5 s)."""
    if not rebuild:
        monkeypatch.setattr(tracker_module, "REPLAY_MIN_SHIFT_S", math.inf)
    # The Singer model (the default; with the turn model the filter happens not to lock on before
    # the first segment has moved the offset, first estimate at 0.88 s, so there is no wrong track
    # to rebuild; the rebuild itself does not depend on the motion model).
    tracker = _tracker(attitude_sigma_rad=0.003)
    results = _fly(tracker, 0.0, 2.0, truth_fn=_rocking_hard)
    assert tracker.time_offset[0] == pytest.approx(0.0, abs=0.003)

    def worst(t0, t1):
        return max(float(np.linalg.norm(r.estimate.v_rel_W_mps - (tr.v_T_W_mps - tr.v_V_W_mps)))
                   for r, tr in results if r.estimate is not None and t0 <= r.t_s < t1)

    assert worst(0.3, 0.5) > 1.0  # the track built with the prior's offset
    if rebuild:
        assert tracker.replays == 1 and worst(0.7, 2.0) < 0.2
        late = [(r, tr) for r, tr in results if r.estimate is not None and r.t_s >= 0.7]
        assert max(_carried_error_m(r, tr) for r, tr in late) < 0.05
    else:
        assert tracker.replays == 0 and worst(0.7, 1.2) > 1.0


def test_a_segment_is_taken_when_the_beacon_leaves_the_view():
    """Ten detections, then frames without one: the segment is completed by the first empty
    frame more than max_gap_s later, not by a detection that may come seconds later."""
    tracker = _tracker()
    history = tracker.odom
    for k in range(400):
        history.add(_manoeuvring(k / ODOM_HZ).vehicle_sample())
    est = TimeOffsetEstimator(TimeOffsetParams())
    for i in range(10):
        t = 0.3 + 0.02 * i
        tr = _manoeuvring(t)
        p_C = MOUNT.R_BC.T @ (rotation_from_quat(tr.q_WB_xyzw).T @ tr.p_rel_W_m - MOUNT.p_BC_B)
        n_C = p_C[:2] / p_C[2]
        est.add(Detection(t, n_C, 3.0, 0.01), history, MOUNT)
    assert est.segments_used == 0
    assert not est.add(None, history, MOUNT, 0.3 + 0.18 + 0.05)  # within max_gap_s: still open
    assert est.add(None, history, MOUNT, 0.3 + 0.18 + 0.11) and est.segments_used == 1


def test_without_rotation_a_segment_is_no_evidence():
    """A level vehicle at constant velocity: every candidate offset puts the points on a line,
    J is flat and the estimate stays at the prior."""
    est = TimeOffsetEstimator(TimeOffsetParams(initial_s=0.01, sigma_s=0.03))
    history = _tracker().odom
    for k in range(400):
        tr = _manoeuvring(k / ODOM_HZ)
        history.add(dataclasses.replace(tr.vehicle_sample(), q_WB_xyzw=quat_from_euler(0.0, 0.0, 0.2),
                                        w_B_radps=np.zeros(3)))
    for i in range(30):
        est.add(Detection(0.3 + 0.02 * i, np.array([0.05, -0.02]), 3.0, 0.01), history, MOUNT)
    assert est.segments_used >= 1
    assert (est.value_s, est.sigma_s) == (pytest.approx(0.01, abs=1e-4), pytest.approx(0.03, rel=1e-3))


@pytest.mark.parametrize("bad", [dict(time_offset_initial_s=0.2), dict(time_offset_min_s=0.1),
                                 dict(time_offset_sigma_s=-0.01), dict(time_offset_estimation=1),
                                 dict(time_offset_min_s=-0.5, time_offset_max_s=0.5)])
def test_time_offset_parameters_are_validated(bad):
    with pytest.raises(ParameterError):
        TrackerParams(**bad)
