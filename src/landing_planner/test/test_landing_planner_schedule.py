"""Eq. (26)-(27) altitude scheduling and the improved mode's descent laws."""

import math

import numpy as np
import pytest
from landing_planner.core.params import PlannerParams
from landing_planner.core.schedule import (
    PaperSchedule,
    descent_rate_mps,
    paper_altitude_step,
    ramp_down,
    time_to_go_s,
    touchdown_miss_m,
)


def test_eq_26_27_single_step():
    # Delta h = Delta d tan(alpha): 0.2 m at 45 deg -> 0.2 m; at 60 deg -> 0.2 sqrt(3).
    assert paper_altitude_step(2.2, 0.2, math.radians(45.0)) == pytest.approx(2.0)
    assert paper_altitude_step(2.0, 0.2, math.radians(60.0)) == pytest.approx(2.0 - 0.2 * math.sqrt(3.0))


def test_staircase_follows_the_angle_schedule_when_each_step_is_reached():
    angles = (30.0, 45.0, 60.0)
    params = PlannerParams(approach_angles_deg=angles, step_reached_tolerance_m=0.1, step_distance_min_m=0.01)
    s = PaperSchedule.start(2.2)
    d = [0.25, 0.2, 0.15, 0.1]  # horizontal distance at each step
    expected = [2.2]
    for i, di in enumerate(d):
        alpha = math.radians(angles[min(i, len(angles) - 1)])  # alpha_N repeats after step N
        expected.append(expected[-1] - di * math.tan(alpha))
    got = []
    z = 2.2
    for di in d:
        got.append(s.update(z, di, True, -math.inf, params))
        z = got[-1]  # the vehicle reached it: next step
    assert got == pytest.approx(expected[1:], abs=1e-12)
    assert s.step == 4 and s.approach_angle_rad == pytest.approx(math.radians(60.0))


def test_staircase_waits_until_the_setpoint_is_reached():
    params = PlannerParams(approach_angles_deg=(45.0,), step_reached_tolerance_m=0.1)
    s = PaperSchedule.start(2.0)
    z1 = s.update(2.0, 0.5, True, -math.inf, params)
    assert z1 == pytest.approx(1.5)
    assert s.update(1.75, 0.5, True, -math.inf, params) == pytest.approx(1.5)  # 0.25 m away: hold
    assert s.update(1.55, 0.5, True, -math.inf, params) == pytest.approx(1.0)  # reached: next step


def test_staircase_resets_to_z_sp0_when_not_close():
    """Fig. 13: the approach angle returns to zero and the setpoint to the approach altitude."""
    params = PlannerParams()
    s = PaperSchedule.start(2.2)
    s.update(2.2, 0.25, True, -math.inf, params)
    assert s.z_sp_m < 2.2
    assert s.update(2.0, 0.31, False, -math.inf, params) == pytest.approx(2.2)
    assert s.step == 0 and s.approach_angle_rad == 0.0


def test_staircase_distance_floor_and_surface_floor():
    params = PlannerParams(approach_angles_deg=(45.0,), step_distance_min_m=0.1)
    s = PaperSchedule.start(1.0)
    assert s.update(1.0, 0.0, True, -math.inf, params) == pytest.approx(0.9)  # aligned: Delta d floored
    assert s.update(0.9, 5.0, True, 0.2, params) == pytest.approx(0.2)  # never below the target surface


def test_descent_rate_is_linear_in_the_miss_distance():
    params = PlannerParams(descent_rate_max_mps=1.2, descent_stop_error_m=0.4)
    assert descent_rate_mps(0.0, params) == pytest.approx(1.2)
    assert descent_rate_mps(0.1, params) == pytest.approx(0.9)
    assert descent_rate_mps(0.4, params) == 0.0
    assert descent_rate_mps(3.0, params) == 0.0


def test_time_to_go_and_touchdown_miss():
    params = PlannerParams(descent_rate_max_mps=1.0, final_descent_rate_mps=0.5, final_approach_height_m=0.3,
                           touchdown_lookahead_max_s=10.0)
    assert time_to_go_s(1.3, params) == pytest.approx(1.0 / 1.0 + 0.3 / 0.5)
    assert time_to_go_s(0.2, params) == pytest.approx(0.4)
    # 0.1 m ahead but drifting back at 0.25 m/s: at touchdown 1.6 s later it is 0.3 m behind.
    miss = touchdown_miss_m(np.array([0.1, 0.0]), np.array([-0.25, 0.0]), 1.3, params)
    assert miss == pytest.approx(abs(0.1 - 0.25 * 1.6))
    capped = PlannerParams(touchdown_lookahead_max_s=0.5)
    assert time_to_go_s(5.0, capped) == 0.5


def test_closed_loop_miss_model_weights_the_unexplained_drift_by_the_loop_response():
    held = PlannerParams(touchdown_lookahead_max_s=1.0, position_gain_per_s=2.5)
    closed = PlannerParams(touchdown_lookahead_max_s=1.0, position_gain_per_s=2.5,
                           touchdown_miss_model="closed_loop")
    k, t_go = 2.5, time_to_go_s(5.0, closed)
    assert t_go == 1.0
    decay = math.exp(-k * t_go)
    # Closing as the loop commands (v_rel = -k_p e): only the decayed error remains.
    closing = touchdown_miss_m(np.array([0.2, 0.0]), np.array([-0.5, 0.0]), 5.0, closed)
    assert closing == pytest.approx(0.2 * decay)
    # On the target, drifting at 0.4 m/s the loop does not command: (1 - e^-kt) / k of it, not all of t_go.
    drift = touchdown_miss_m(np.zeros(2), np.array([0.0, 0.4]), 5.0, closed)
    assert drift == pytest.approx(0.4 * (1.0 - decay) / k)
    assert drift < touchdown_miss_m(np.zeros(2), np.array([0.0, 0.4]), 5.0, held) == pytest.approx(0.4)
    # Both components together, as vectors: e0 e^-kt + (v_rel + k e0)(1 - e^-kt) / k.
    e0, v = np.array([0.1, -0.2]), np.array([0.3, 0.1])
    want = np.linalg.norm(e0 * decay + (v + k * e0) * (1.0 - decay) / k)
    assert touchdown_miss_m(e0, v, 5.0, closed) == pytest.approx(want)
    # A vanishing gain is the held model.
    weak = PlannerParams(touchdown_lookahead_max_s=1.0, position_gain_per_s=1e-9,
                         touchdown_miss_model="closed_loop")
    assert touchdown_miss_m(e0, v, 5.0, weak) == pytest.approx(touchdown_miss_m(e0, v, 5.0, held), rel=1e-6)
    # Down to a gain where 1 - e^-kt cancels to 0 in floats (the drift then vanished before expm1).
    tiny = PlannerParams(touchdown_lookahead_max_s=1.0, position_gain_per_s=1e-17,
                         touchdown_miss_model="closed_loop")
    assert touchdown_miss_m(e0, v, 5.0, tiny) == pytest.approx(touchdown_miss_m(e0, v, 5.0, held), rel=1e-9)


def test_ramp_down_limits():
    params = PlannerParams(rate_hz=100.0, setpoint_lead_max_m=0.5)
    assert ramp_down(2.0, 1.0, 2.0, -math.inf, params) == pytest.approx(1.99)
    assert ramp_down(1.5, 1.0, 2.0, -math.inf, params) == pytest.approx(1.5)  # lead limit reached
    assert ramp_down(1.2, 1.0, 2.0, -math.inf, params) == pytest.approx(1.2)  # never raised
    assert ramp_down(0.205, 1.0, 0.3, 0.2, params) == pytest.approx(0.2)  # surface floor
