"""Take-off from the ground, idle motors on the ground, and a GPS approach that finds nothing."""

import numpy as np
import pytest
from landing_planner.core.params import PlannerParams
from landing_planner.core.phases import Conditions, Phase, SearchBudget, transition
from landing_planner.core.planner import LandingPlanner
from landing_planner.core.types import GpsFix, RangeSample, VehicleState
from precland_common.core.rotations import quat_from_euler


class Bench:
    """100 Hz: a vehicle at p (not moving unless the test moves it), range, 5 Hz GPS; no target."""

    def __init__(self, **overrides):
        self.planner = LandingPlanner(PlannerParams(**overrides))
        self.t, self.p, self.v = 0.0, np.array([0.0, 0.0, 2.2]), np.zeros(3)
        self.range_override, self.gps, self.last = None, None, None

    def tick(self, n=1):
        pl = self.planner
        for _ in range(n):
            self.t = round(self.t + 0.01, 9)
            pl.update_vehicle(VehicleState(self.t, self.p.copy(), self.v.copy(), quat_from_euler(0, 0, 0),
                                           np.zeros(3)))
            pl.update_range(RangeSample(self.t, self.range_override if self.range_override is not None
                                        else float(self.p[2])))
            if self.gps is not None and round(self.t * 100) % 20 == 0:
                pl.update_gps(GpsFix(self.t, np.asarray(self.gps, dtype=float)))
            pl.update_visibility(self.t, False)
            self.last = pl.step(self.t)


def test_start_below_takeoff_height_climbs_before_approaching():
    stay = transition(Phase.START, 0, Conditions(below_takeoff_height=True, gps_fresh=True), SearchBudget(3))
    assert stay.phase is Phase.START and not stay.changed
    go = transition(Phase.START, 0, Conditions(gps_fresh=True), SearchBudget(3))
    assert go.phase is Phase.GPS_APPROACH


def test_gps_position_reached_without_target_searches_then_falls_back():
    arrived_blind = Conditions(gps_fresh=True, gps_arrived_blind=True)
    tr = transition(Phase.GPS_APPROACH, 0, arrived_blind, SearchBudget(3))
    assert tr.phase is Phase.SEARCH and tr.attempt == 1
    tr = transition(Phase.GPS_APPROACH, 3, arrived_blind, SearchBudget(3))
    assert tr.phase is Phase.FALLBACK


def test_idle_on_the_ground_idles_the_motors_and_start_climbs_vertically():
    b = Bench()
    b.p = np.array([1.0, 2.0, 0.0])  # standing on the ground (range 0)
    b.range_override = 0.02
    b.gps = [20.0, 2.0, 0.0]
    b.tick(30)
    sp = b.last.setpoint
    assert b.last.phase is Phase.IDLE
    assert sp.z_sp_m < -0.5 and sp.roll_rad == 0.0 and sp.pitch_rad == 0.0  # pushed down: motors idle
    ok, _ = b.planner.request_start(b.t)
    assert ok
    b.tick(10)
    sp = b.last.setpoint
    assert b.last.phase is Phase.START  # still on the ground: climb first
    assert sp.z_sp_m >= 0.0 - 0.02 + 1.5 + 0.5 - 1e-9  # surface + takeoff_height_m + 0.5 m
    assert abs(sp.roll_rad) < 1e-9 and abs(sp.pitch_rad) < 1e-9  # nothing horizontal yet
    b.p = np.array([1.0, 2.0, 2.5])
    b.range_override = 2.5
    b.tick(2)
    assert b.last.phase is Phase.GPS_APPROACH


def test_gps_approach_times_out_near_the_gps_position():
    b = Bench(gps_arrival_radius_m=3.0, gps_arrival_timeout_s=2.0)
    b.gps = [1.0, 0.0, 0.0]  # 1 m away: arrived, but the target is never seen
    b.tick(30)
    ok, _ = b.planner.request_start(b.t)
    assert ok
    b.tick(150)
    assert b.last.phase is Phase.GPS_APPROACH
    b.tick(80)
    assert b.last.phase is Phase.SEARCH and b.last.attempt == 1
    assert "GPS position reached" in b.last.reason


def test_one_near_lidar_return_in_a_hover_does_not_idle_the_motors():
    """The main job (reality profile): at 3 m up in IDLE one lidar outlier of 0.05 m made the
    planner command motors idle for a step (a 1 m drop of the altitude setpoint)."""
    b = Bench(height_median_window_s=0.05)  # the shipped window
    b.p = np.array([0.0, 0.0, 3.0])
    b.tick(10)
    z_hold = b.last.setpoint.z_sp_m
    assert b.last.phase is Phase.IDLE and z_hold == pytest.approx(3.0)
    b.range_override = 0.05  # one near return
    b.tick()
    assert b.last.setpoint.z_sp_m == pytest.approx(z_hold)  # outvoted by the median: still holding
    b.range_override = None
    b.tick(5)
    assert b.last.setpoint.z_sp_m == pytest.approx(z_hold)
    # Near a surface but still coming down (1 m/s): not standing on it yet, so no idle either.
    b.p, b.v = np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, -1.0])
    b.range_override = 0.05
    b.tick(10)
    assert b.last.setpoint.z_sp_m == pytest.approx(z_hold)
    b.v = np.zeros(3)  # at rest on it: motors idle
    b.tick()
    assert b.last.setpoint.z_sp_m == pytest.approx(0.1 - b.planner.params.landed_push_down_m)
