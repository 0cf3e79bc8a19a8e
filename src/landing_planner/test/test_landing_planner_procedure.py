"""The planner core driven step by step with scripted inputs: every path of the procedure.

The vehicle here does not move unless the test moves it: these tests check the
decisions and the setpoints, the closed loop is in test_landing_planner_closed_loop.py.
"""

import math

import numpy as np
import pytest
from landing_planner.core.params import PlannerParams
from landing_planner.core.phases import Phase
from landing_planner.core.planner import LandingPlanner
from landing_planner.core.types import GpsFix, InputRejected, RangeSample, TargetEstimate, VehicleState
from precland_common.core.rotations import quat_from_euler

DT = 0.01
PLATFORM_M = 0.2


class Bench:
    """100 Hz script: vehicle at ``p`` (velocity ``v``), target at ``rel`` (None = unseen)."""

    def __init__(self, **overrides):
        # The script moves the vehicle in jumps, which a median of the lidar ranges would delay by
        # a few samples: off unless a test asks for it (test_one_near_lidar_return_...).
        overrides.setdefault("height_median_window_s", 0.0)
        self.params = PlannerParams(**overrides)
        self.planner = LandingPlanner(self.params)
        self.t = 0.0
        self.p = np.array([0.0, 0.0, 2.2])
        self.v = np.zeros(3)
        self.rel = None
        self.v_rel = np.zeros(3)
        self.turn_rate = None  # the tracker's twist.angular.z, when it gives one
        self.visible_flag = None  # None: follow rel
        self.send_estimates = True
        self.gps = None
        self._gps_t = -math.inf
        self.range_override = None
        self.changes = []
        self.last = None
        self._feed()

    def _feed(self):
        pl = self.planner
        pl.update_vehicle(VehicleState(self.t, self.p.copy(), self.v.copy(), quat_from_euler(0, 0, 0),
                                       np.zeros(3)))
        rng = self.range_override if self.range_override is not None else self.p[2] - PLATFORM_M
        pl.update_range(RangeSample(self.t, rng))
        if self.gps is not None and self.t - self._gps_t >= 0.2 - 1e-9:  # 5 Hz
            self._gps_t = self.t
            pl.update_gps(GpsFix(self.t, np.asarray(self.gps, dtype=float)))
        flag = self.rel is not None if self.visible_flag is None else self.visible_flag
        pl.update_visibility(self.t, flag)  # the tracker publishes the flag first, then the estimate
        if self.rel is not None and self.send_estimates:
            pl.update_target(TargetEstimate(self.t - 0.04, np.asarray(self.rel, float), self.v_rel,
                                            self.turn_rate))

    def tick(self, n=1):
        for _ in range(n):
            self.t = round(self.t + DT, 9)
            self._feed()
            self.last = self.planner.step(self.t)
            if self.last.changed:
                self.changes.append((self.t, self.last.phase, self.last.attempt, self.last.reason))
        return self.last

    def run_for(self, seconds):
        return self.tick(int(round(seconds / DT)))

    def until(self, phase, max_s):
        for _ in range(int(round(max_s / DT))):
            if self.tick().phase is phase:
                return self.t
        raise AssertionError(f"no {phase} within {max_s} s; changes: {self.changes}")

    def start(self):
        ok, msg = self.planner.request_start(self.t)
        assert ok, msg
        return self

    @property
    def phase(self):
        return self.planner.phase

    @property
    def z_sp(self):
        return self.last.setpoint.z_sp_m


def test_never_found_searches_max_attempts_then_lands_here():
    b = Bench(search_timeout_s=2.0, max_search_attempts=3, search_altitude_m=4.0).start()
    b.tick()
    assert (b.phase, b.planner.attempt) == (Phase.SEARCH, 1)
    assert b.z_sp == pytest.approx(4.0)  # climb to the search altitude
    b.p = np.array([1.0, 2.0, 4.0])
    t_fb = b.until(Phase.FALLBACK, 10.0)
    starts = [t for t, ph, _, _ in b.changes if ph is Phase.SEARCH]
    assert [c[2] for c in b.changes if c[1] is Phase.SEARCH] == [1, 2, 3]
    assert np.diff(starts) == pytest.approx([2.0, 2.0], abs=0.011)
    assert t_fb - starts[-1] == pytest.approx(2.0, abs=0.011)
    # Fallback at the current position: aim is where the vehicle is, the setpoint ramps down.
    assert b.last.setpoint.aim_W_m == pytest.approx([1.0, 2.0])
    z0 = b.z_sp
    b.run_for(0.5)
    assert z0 - b.z_sp == pytest.approx(0.5 * b.params.fallback_descent_rate_mps, abs=0.011)


def test_fallback_to_alternative_spot_descends_only_there():
    b = Bench(max_search_attempts=0, fallback_mode="alternative", fallback_x_m=10.0, fallback_y_m=-5.0)
    b.start()
    b.tick()
    assert b.phase is Phase.FALLBACK
    b.run_for(1.0)
    assert b.last.setpoint.aim_W_m == pytest.approx([10.0, -5.0])
    assert b.z_sp == pytest.approx(2.2)  # no descent while far from the spot
    assert b.last.setpoint.pitch_rad > 0.0  # +pitch accelerates towards +x at yaw 0
    b.p = np.array([10.2, -5.1, 2.2])
    b.run_for(1.0)
    # 1 s at fallback_descent_rate_mps, no further than setpoint_lead_max_m below the (held) vehicle
    lowered = min(1.0 * b.params.fallback_descent_rate_mps, b.params.setpoint_lead_max_m)
    assert lowered > 0.4 and b.z_sp == pytest.approx(2.2 - lowered, abs=0.011)


@pytest.mark.parametrize(("max_reacquisitions", "attempt_after"), [(10, 0), (0, 1)])
def test_found_late_during_search(max_reacquisitions, attempt_after):
    """A find restarts the search count (max_reacquisitions 0: it does not, PX4's count)."""
    b = Bench(search_timeout_s=10.0, max_reacquisitions=max_reacquisitions).start()
    b.run_for(3.0)
    assert (b.phase, b.planner.attempt) == (Phase.SEARCH, 1)
    b.rel = [0.5, 0.0, -2.0]
    b.tick()
    assert (b.phase, b.planner.attempt) == (Phase.VISION_APPROACH, attempt_after)
    assert b.planner.reacquired == (1 if max_reacquisitions else 0)
    assert "found during search" in b.last.reason


def test_a_target_lost_and_found_again_and_again_ends_in_the_fallback():
    """Each loss searches, each search finds it: the resets are bounded by max_reacquisitions."""
    b = Bench(schedule_mode="improved", target_lost_timeout_s=0.5, max_search_attempts=2,
              max_reacquisitions=3, search_timeout_s=100.0)
    b.rel = [2.0, 0.0, -2.0]
    b.start().tick()
    searches = 0
    for _ in range(10):  # lose it, let the loss time out, find it again
        assert b.phase is Phase.VISION_APPROACH
        b.rel = None
        for _ in range(int(round(2.0 / DT))):
            if b.tick().phase is not Phase.VISION_APPROACH:
                break
        if b.phase is Phase.FALLBACK:
            break
        assert b.phase is Phase.SEARCH
        searches += 1
        b.rel = [2.0, 0.0, -2.0]
        b.tick()
    # Three finds reset the count (attempt 1 each time), the next two used attempts 1 and 2.
    assert (searches, b.planner.reacquired, b.planner.attempt) == (5, 3, 2)
    assert "2 search attempts used" in b.last.reason


def test_gps_approach_then_vision():
    b = Bench()
    b.gps = [20.0, 0.0, 0.0]
    b.tick()
    b.start().tick()
    assert b.phase is Phase.GPS_APPROACH
    assert b.last.setpoint.aim_W_m == pytest.approx([20.0, 0.0])
    assert b.z_sp == pytest.approx(2.2)  # approach at the altitude of the start
    b.rel = [3.0, 0.0, -2.0]
    b.tick()
    assert b.phase is Phase.VISION_APPROACH


def test_gps_velocity_is_fed_forward():
    b = Bench()
    b.gps = [0.0, 0.0, 0.0]
    b.start()
    for _ in range(200):  # rover GPS moving at 2 m/s along +y, vehicle moving with it
        b.gps = [0.0, 2.0 * b.t, 0.0]
        b.p = np.array([0.0, 2.0 * b.t, 2.2])
        b.v = np.array([0.0, 2.0, 0.0])
        b.tick()
    assert b.phase is Phase.GPS_APPROACH
    # Right over the GPS position and at its speed: no acceleration asked.
    assert b.last.setpoint.roll_rad == pytest.approx(0.0, abs=0.02)
    assert b.last.setpoint.pitch_rad == pytest.approx(0.0, abs=0.02)


def descend_bench(**overrides):
    b = Bench(**overrides)
    b.rel = [0.1, 0.0, -2.0]
    b.start().tick()
    assert b.phase is Phase.VISION_APPROACH
    b.until(Phase.DESCEND, 1.0)
    return b


@pytest.mark.parametrize("mode", ["paper", "improved"])
def test_lost_in_vision_approach_after_the_timeout(mode):
    b = Bench(schedule_mode=mode, target_lost_timeout_s=1.0)
    b.rel = [2.0, 0.0, -2.0]
    b.start().tick()
    assert b.phase is Phase.VISION_APPROACH
    b.run_for(0.5)
    t_lost = b.t
    b.rel = None
    t_search = b.until(Phase.SEARCH, 3.0)
    assert t_search - t_lost == pytest.approx(1.0, abs=0.011)
    assert b.planner.attempt == 1


def test_lost_in_descent_above_final_height_searches():
    b = descend_bench()
    b.rel = None
    b.until(Phase.SEARCH, 2.0)
    assert b.planner.attempt == 1 and "lost during descent" in b.last.reason


@pytest.mark.parametrize("sink_after_s", [0.5, 1.0])
def test_lost_in_descent_below_final_height_goes_final_approach(sink_after_s):
    """Beacon lost at 0.6 m; the vehicle sinks below 0.3 m before or as the lost timeout ends."""
    b = descend_bench(final_approach_height_m=0.3, target_lost_timeout_s=1.0)
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.6])
    b.rel = [0.1, 0.0, -0.6]
    b.tick()
    assert b.phase is Phase.DESCEND
    b.rel = None
    b.run_for(sink_after_s - 0.01)
    assert b.phase is Phase.DESCEND
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.25])
    b.tick()
    assert b.phase is Phase.FINAL_APPROACH
    assert b.changes[-1][3] == ("final-approach height reached" if sink_after_s < 1.0
                                else "target lost below the final-approach height")
    b.run_for(2.0)
    assert Phase.SEARCH not in [c[1] for c in b.changes]


@pytest.mark.parametrize(("blind_stop_s", "height_m", "stops"), [(0.0, 1.5, False), (0.1, 1.5, True),
                                                             (0.1, 0.44, False)])
def test_a_blind_descent_stops_where_the_vehicle_is(blind_stop_s, height_m, stops):
    """Improved mode: the beacon out of view for descent_blind_stop_s in DESCEND, at least
    descent_blind_stop_min_height_m (0.45 m) up, the altitude setpoint comes up to the vehicle
    (the ramp had it up to setpoint_lead_max_m lower); seen again, the descent goes on from
    there. Off (0), or lower: the setpoint only holds."""
    b = descend_bench(descent_blind_stop_s=blind_stop_s)
    b.p = np.array([0.0, 0.0, PLATFORM_M + height_m])
    b.rel = [0.0, 0.0, -height_m]
    b.run_for(3.0)  # long enough for the ramp to reach its limit (the lead, or the surface)
    z_vehicle = float(b.p[2])
    assert b.z_sp < z_vehicle - 0.1  # the ramp runs ahead of a vehicle that does not move here
    z_ramp = b.z_sp
    b.rel = None
    b.run_for(0.09)
    assert b.z_sp == z_ramp  # within the grace: held
    b.run_for(0.03)
    assert b.z_sp == (z_vehicle if stops else z_ramp)
    assert b.phase is Phase.DESCEND
    b.rel = [0.0, 0.0, -height_m]
    b.tick(2)
    assert b.z_sp < z_vehicle if stops else b.z_sp == z_ramp  # down again / still at the ramp's limit


def test_final_approach_continues_without_target_and_lands():
    b = descend_bench()
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.25])
    b.rel = [0.0, 0.0, -0.25]
    b.until(Phase.FINAL_APPROACH, 0.1)
    b.rel = None  # beacon out of view this close
    z0 = b.z_sp
    b.run_for(0.4)
    assert b.phase is Phase.FINAL_APPROACH
    # 0.4 s of the final ramp, no further than setpoint_lead_max_m below the (held) vehicle
    z_expected = max(z0 - 0.4 * b.params.final_descent_rate_mps, float(b.p[2]) - b.params.setpoint_lead_max_m)
    assert z0 - z_expected > 0.3 and b.z_sp == pytest.approx(z_expected, abs=0.011)
    # Touchdown: range small and steady, no vertical speed.
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.05])
    t_down = b.t
    t_landed = b.until(Phase.LANDED, 2.0)
    assert t_landed - t_down == pytest.approx(b.params.landed_hold_s, abs=0.021)
    b.tick()
    assert b.z_sp == pytest.approx(PLATFORM_M + 0.05 - b.params.landed_push_down_m)
    assert (b.last.setpoint.roll_rad, b.last.setpoint.pitch_rad) == (0.0, 0.0)
    t_done = b.until(Phase.DONE, 2.0)
    assert t_done - t_landed == pytest.approx(b.params.done_delay_s, abs=0.011)


@pytest.mark.parametrize("contact_m", [0.0, 0.1])
def test_on_the_gear_the_final_approach_levels_instead_of_chasing(contact_m):
    """ground_contact_range_m: once the range says the vehicle is on (or just above) the platform,
    the attitude setpoint is level and the velocity-loop integral is dropped, while the target
    still runs away and accelerates (a driven rover under a vehicle that cannot move its feet:
    off, the loop tilts to follow, which tipped a vehicle over at rest). Higher up it tracks."""
    b = descend_bench(ground_contact_range_m=contact_m)  # Bench: range = height above the platform
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.25])
    b.rel = [0.0, 0.0, -0.25]
    b.until(Phase.FINAL_APPROACH, 0.1)
    b.rel, b.v_rel = [0.4, 0.0, -0.3], np.array([1.0, 0.0, 0.0])  # 0.3 m up: above the contact range
    b.tick(5)
    assert abs(b.last.setpoint.pitch_rad) > 0.05  # still chasing
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.05])  # on the gear
    b.rel = [0.4, 0.0, -0.05]
    b.tick(30)
    tilt = max(abs(b.last.setpoint.roll_rad), abs(b.last.setpoint.pitch_rad))
    if contact_m > 0.0:
        assert tilt == 0.0 and not np.any(b.planner._mission.integral_W_mps2)
        assert b.phase is Phase.FINAL_APPROACH and b.z_sp < PLATFORM_M + 0.05  # still pushing down
    else:
        assert tilt > 0.05


def test_on_the_gear_stays_level_while_the_range_jitters_and_one_near_return_does_not_count():
    """The contact is latched for the rest of the final approach: the raw range's noise crossing
    ground_contact_range_m must not switch the setpoint between level and the loop's tilt (it did,
    20-27 deg every few steps: a landing's largest setpoint steps). The test is on the median range
    (height_median_window_s), so one near return (dust) higher up does not latch a level descent."""
    b = descend_bench(ground_contact_range_m=0.1, height_median_window_s=0.05)
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.25])
    b.rel = [0.0, 0.0, -0.25]
    b.until(Phase.FINAL_APPROACH, 0.1)
    b.rel, b.v_rel = [0.4, 0.0, -0.3], np.array([1.0, 0.0, 0.0])
    b.range_override = 0.0  # one near return at 0.3 m
    b.tick()
    b.range_override = None
    b.tick(4)
    assert abs(b.last.setpoint.pitch_rad) > 0.05 and not b.planner._mission.on_gear  # still chasing
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.05])  # on the gear ...
    b.rel = [0.4, 0.0, -0.05]
    b.tick(30)  # (the median's few samples, then the setpoint's rate limit down to level)
    assert (b.last.setpoint.roll_rad, b.last.setpoint.pitch_rad) == (0.0, 0.0)
    tilts = []
    for i in range(60):  # ... the range crosses the threshold: the gear settles, the platform rocks
        b.range_override = 0.15 if (i // 10) % 2 == 0 else 0.05
        b.tick()
        tilts.append(max(abs(b.last.setpoint.roll_rad), abs(b.last.setpoint.pitch_rad)))
    assert b.phase is Phase.FINAL_APPROACH and max(tilts) == 0.0


def test_no_landing_while_range_jitters_or_vehicle_moves():
    b = descend_bench()
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.25])
    b.rel = [0.0, 0.0, -0.25]
    b.until(Phase.FINAL_APPROACH, 0.1)
    for i in range(200):  # bouncing: 10 cm peak to peak, std 5 cm
        b.range_override = 0.05 + 0.10 * (i % 2)
        b.tick()
    assert b.phase is Phase.FINAL_APPROACH
    b.range_override = 0.05
    b.v = np.array([0.0, 0.0, -0.3])  # still sinking at 0.3 m/s
    b.run_for(2.0)
    assert b.phase is Phase.FINAL_APPROACH


@pytest.mark.parametrize("phase_after", ["SEARCH", "FALLBACK"])
def test_lost_in_search_and_fallback_keeps_phase(phase_after):
    b = Bench(max_search_attempts=1 if phase_after == "SEARCH" else 0, search_timeout_s=100.0).start()
    b.tick()
    assert b.phase.value == phase_after
    b.rel = None
    b.run_for(3.0)
    assert b.phase.value == phase_after


def test_attempts_exhausted_in_descent_falls_back():
    b = descend_bench(max_search_attempts=1, max_reacquisitions=0, search_timeout_s=1.0)
    b.rel = None
    b.until(Phase.SEARCH, 2.0)
    b.rel = [0.1, 0.0, -2.0]
    b.until(Phase.DESCEND, 1.0)
    assert b.planner.attempt == 1
    b.rel = None
    b.until(Phase.FALLBACK, 2.0)
    assert "1 search attempts used" in b.last.reason


def test_abort_climbs_and_holds_then_restart():
    b = descend_bench(search_altitude_m=4.0)
    ok, msg = b.planner.request_abort(b.t)
    assert ok and b.phase is Phase.ABORTED
    b.tick()
    assert b.z_sp == pytest.approx(4.0)
    assert b.last.setpoint.aim_W_m == pytest.approx([0.0, 0.0])
    ok, msg = b.planner.request_abort(b.t)
    assert not ok and "nothing to abort" in msg
    ok, _ = b.planner.request_start(b.t)
    assert ok and b.phase is Phase.START and b.planner.attempt == 0


def test_start_refused_without_odometry_and_while_landing():
    planner = LandingPlanner(PlannerParams())
    ok, msg = planner.request_start(0.0)
    assert not ok and "odometry" in msg
    b = Bench().start()
    ok, msg = b.planner.request_start(b.t)
    assert not ok and "START" in msg


def test_no_output_without_fresh_odometry():
    b = Bench().start()
    b.tick()
    result = b.planner.step(b.t + 0.5)  # odometry now 0.5 s old
    assert result.setpoint is None and result.no_output_reason == "no fresh odometry"


@pytest.mark.parametrize("mode", ["paper", "improved"])
def test_stale_target_never_descends(mode):
    b = descend_bench(schedule_mode=mode, target_lost_timeout_s=5.0)
    b.send_estimates = False  # the flag still says visible, the estimate ages
    b.visible_flag = True
    b.run_for(0.35)
    z = b.z_sp
    b.run_for(2.0)
    assert b.phase is Phase.DESCEND
    assert b.z_sp == z


def test_nan_target_is_rejected_and_never_descends():
    b = descend_bench(target_lost_timeout_s=5.0)
    with pytest.raises(InputRejected) as err:
        b.planner.update_target(TargetEstimate(b.t, np.array([math.nan, 0.0, -2.0]), np.zeros(3)))
    assert err.value.reason == "target_nan"
    b.send_estimates = False
    b.visible_flag = True
    b.run_for(0.35)
    z = b.z_sp
    b.run_for(1.0)
    assert b.z_sp == z


def test_paper_mode_threshold_chatters_and_resets_altitude():
    """Section IV-C: around 0.3 m the phase flips and z_sp jumps back to z_sp|0."""
    b = descend_bench(schedule_mode="paper")
    b.p = np.array([0.0, 0.0, 2.2])
    b.run_for(0.3)
    assert b.z_sp < 2.2
    b.rel = [0.31, 0.0, -2.0]
    b.tick()
    assert b.phase is Phase.VISION_APPROACH and b.z_sp == pytest.approx(2.2)
    b.rel = [0.29, 0.0, -2.0]
    b.tick()
    assert b.phase is Phase.DESCEND


def test_improved_mode_hysteresis_keeps_descending_inside_the_band():
    b = Bench(schedule_mode="improved", horizontal_close_radius_m=0.3, horizontal_close_exit_radius_m=0.6,
              horizontal_close_hold_s=0.3)
    b.rel = [0.2, 0.0, -2.0]
    b.start().tick()
    t_close = b.t
    t_descend = b.until(Phase.DESCEND, 1.0)
    assert t_descend - t_close == pytest.approx(0.3, abs=0.021)  # time hysteresis
    b.rel = [0.45, 0.0, -2.0]
    b.run_for(1.0)
    assert b.phase is Phase.DESCEND
    b.rel = [0.65, 0.0, -2.0]
    b.tick()
    assert b.phase is Phase.VISION_APPROACH
    z = b.z_sp
    b.run_for(0.5)
    assert b.z_sp == z  # holds, never climbs back


def test_improved_descent_rate_follows_the_miss_distance():
    b = descend_bench(descent_rate_max_mps=1.0, descent_stop_error_m=0.5, setpoint_lead_max_m=5.0)
    b.rel = [0.0, 0.0, -2.0]
    b.tick()
    z0 = b.z_sp
    b.run_for(0.5)
    assert z0 - b.z_sp == pytest.approx(0.5, abs=0.011)  # full rate when aligned
    b.rel = [0.25, 0.0, -2.0]
    z0 = b.z_sp
    b.run_for(0.5)
    assert z0 - b.z_sp == pytest.approx(0.25, abs=0.011)  # half rate at half the stop error


def test_setpoint_never_runs_away_below_the_vehicle():
    b = descend_bench(setpoint_lead_max_m=0.5)
    b.rel = [0.0, 0.0, -2.0]
    b.run_for(3.0)  # the vehicle does not follow
    assert b.z_sp == pytest.approx(2.2 - 0.5)


def test_latency_is_compensated_with_the_odometry_history():
    """Vehicle flying at 2 m/s, target standing at x = 5 m, estimates 50 ms late: aim exactly at x = 5."""
    params = PlannerParams()
    planner = LandingPlanner(params)
    v = np.array([2.0, 0.0, 0.0])
    q = quat_from_euler(0.0, 0.0, 0.0)

    def p_at(t):
        return np.array([2.0 * t, 0.0, 2.2])

    for k in range(100):
        t = k * DT
        planner.update_vehicle(VehicleState(t, p_at(t), v, q, np.zeros(3)))
    t_now, t_exposure = 0.99, 0.94
    target = np.array([5.0, 0.0, 0.2])
    planner.update_target(TargetEstimate(t_exposure, target - p_at(t_exposure), -v))
    planner.update_visibility(t_now, True)
    planner.request_start(t_now)
    result = planner.step(t_now)
    assert result.phase is Phase.VISION_APPROACH
    assert result.setpoint.aim_W_m == pytest.approx([5.0, 0.0], abs=1e-9)
    # The naive use (rel added to the *current* position) would aim 0.1 m too far.
    assert abs((p_at(t_now) + target - p_at(t_exposure))[0] - 5.0) == pytest.approx(0.1)


def test_target_velocity_is_low_passed():
    params = PlannerParams(target_velocity_filter_tau_s=0.2)
    planner = LandingPlanner(params)
    q = quat_from_euler(0.0, 0.0, 0.0)
    planner.update_vehicle(VehicleState(0.0, np.zeros(3), np.zeros(3), q, np.zeros(3)))
    planner.update_target(TargetEstimate(0.0, np.zeros(3), np.zeros(3)))
    planner.update_target(TargetEstimate(0.02, np.zeros(3), np.array([1.0, 0.0, 0.0])))  # a velocity step
    track = planner.inputs.target
    assert track.v_T_filtered_W_mps[0] == pytest.approx(0.02 / (0.2 + 0.02))  # the decisions'
    assert track.v_T_W_mps[0] == 1.0  # the position loop's: as estimated
    _, v_rel = planner.inputs.relative_target(0.02, planner.inputs.fresh_vehicle(0.02))
    assert v_rel[0] == pytest.approx(0.02 / (0.2 + 0.02))  # the predicted miss uses the filtered one


def test_yaw_turns_towards_the_target_heading_at_the_rate_limit():
    b = Bench(yaw_mode="target_heading", yaw_rate_max_degps=45.0, heading_min_speed_mps=0.5,
              heading_yaw_offset_deg=0.0)
    b.rel = [1.0, 0.0, -2.0]
    b.v_rel = np.array([0.0, 2.0, 0.0])  # rover driving north (+y), vehicle at rest
    b.start().tick()
    yaw0 = b.last.setpoint.yaw_rad
    b.run_for(1.0)
    assert math.degrees(b.last.setpoint.yaw_rad - yaw0) == pytest.approx(45.0, abs=0.5)
    b.run_for(2.0)
    assert math.degrees(b.last.setpoint.yaw_rad) == pytest.approx(90.0, abs=0.5)
    slow = Bench(yaw_mode="target_heading", heading_min_speed_mps=0.5, heading_yaw_offset_deg=0.0)
    slow.rel, slow.v_rel = [1.0, 0.0, -2.0], np.array([0.0, 0.3, 0.0])
    slow.start().run_for(1.0)
    assert slow.last.setpoint.yaw_rad == 0.0  # too slow to have a heading: held


def test_the_heading_offset_and_the_gps_course_set_the_yaw():
    """heading_yaw_offset_deg turns the camera's wide axis along the track; in the GPS approach
    the yaw already follows the GPS course (target_heading), and 'hold' never turns."""
    def gps_approach(yaw_mode="target_heading", **overrides):
        overrides.setdefault("heading_min_speed_mps", 0.5)
        b = Bench(yaw_mode=yaw_mode, yaw_rate_max_degps=90.0, **overrides)
        b.gps = [10.0, 0.0, 0.0]
        b.start()
        for _ in range(300):  # rover 10 m east, driving north at 2 m/s: no beacon in view
            b.gps = [10.0, 2.0 * b.t, 0.0]
            b.tick()
        assert b.phase is Phase.GPS_APPROACH
        return math.degrees(b.last.setpoint.yaw_rad)

    assert gps_approach(heading_yaw_offset_deg=0.0) == pytest.approx(90.0, abs=0.5)  # nose north, on course
    assert abs(gps_approach()) == pytest.approx(180.0, abs=0.5)  # the default offset, 90 deg
    assert gps_approach(heading_yaw_offset_deg=-90.0) == pytest.approx(0.0, abs=0.5)
    assert gps_approach(yaw_mode="hold", heading_yaw_offset_deg=90.0) == 0.0
    # the default threshold, 4 m/s: a 2 m/s course leaves the yaw where it was
    assert gps_approach(heading_min_speed_mps=PlannerParams().heading_min_speed_mps) == 0.0


def test_target_acceleration_is_estimated_and_used_in_the_prediction():
    """Target accelerating at 1 m/s^2 along y (a rover in a turn): the estimate converges to it."""
    planner = LandingPlanner(PlannerParams(target_velocity_filter_tau_s=0.2, target_accel_filter_tau_s=0.3,
                                           target_prediction_accel_horizon_s=0.5))
    q = quat_from_euler(0.0, 0.0, 0.0)
    for k in range(151):  # 3 s of 50 Hz estimates, vehicle hovering at the origin
        t = 0.02 * k
        planner.update_vehicle(VehicleState(t, np.zeros(3), np.zeros(3), q, np.zeros(3)))
        planner.update_target(TargetEstimate(t, np.array([0.0, 0.5 * t * t, 0.0]), np.array([0.0, t, 0.0])))
    track = planner.inputs.target
    assert track.a_T_W_mps2 == pytest.approx([0.0, 1.0, 0.0], abs=0.02)
    # The velocity low-pass lags a ramp by tau: v = a (t - tau); the loop's velocity does not lag.
    assert track.v_T_filtered_W_mps[1] == pytest.approx(1.0 * (3.0 - 0.2), abs=0.03)
    assert track.v_T_W_mps[1] == pytest.approx(3.0)
    # Prediction: the acceleration acts for the horizon (0.5 s), then constant velocity.
    dt = 1.0
    expected = track.p_T_W_m[1] + track.v_T_W_mps[1] * dt + track.a_T_W_mps2[1] * (0.5 * dt - 0.125)
    assert track.position_at(3.0 + dt)[1] == pytest.approx(expected)
    assert track.velocity_at(3.0 + dt)[1] == pytest.approx(track.v_T_W_mps[1] + 0.5 * track.a_T_W_mps2[1])


def test_blind_estimates_are_ignored_after_the_grace_time():
    """ignore_blind_estimates: the planner keeps its own prediction while the tracker dead-reckons."""
    planner = LandingPlanner(PlannerParams(ignore_blind_estimates=True))
    q = quat_from_euler(0.0, 0.0, 0.0)
    planner.update_vehicle(VehicleState(0.0, np.zeros(3), np.zeros(3), q, np.zeros(3)))
    planner.update_visibility(0.0, True)
    assert planner.update_target(TargetEstimate(0.0, np.array([1.0, 0.0, -2.0]), np.zeros(3)))
    planner.update_visibility(0.02, False)
    assert planner.update_target(TargetEstimate(0.02, np.array([1.1, 0.0, -2.0]), np.zeros(3)))  # grace
    planner.update_visibility(0.08, False)
    assert not planner.update_target(TargetEstimate(0.08, np.array([9.0, 0.0, -2.0]), np.zeros(3)))
    assert planner.inputs.target.p_T_W_m[0] == pytest.approx(1.1)
    planner.update_visibility(0.10, True)
    assert planner.update_target(TargetEstimate(0.10, np.array([1.2, 0.0, -2.0]), np.zeros(3)))
    keep = LandingPlanner(PlannerParams(ignore_blind_estimates=False))
    keep.update_vehicle(VehicleState(0.0, np.zeros(3), np.zeros(3), q, np.zeros(3)))
    keep.update_visibility(0.0, False)
    keep.update_visibility(0.5, False)
    assert keep.update_target(TargetEstimate(0.5, np.array([9.0, 0.0, -2.0]), np.zeros(3)))


@pytest.mark.parametrize(("kind", "age_s", "reason"), [
    ("odom", 0.05, None), ("odom", 0.15, "odom_stale"), ("range", 0.25, "range_stale"),
    ("gps", 1.9, None), ("gps", 2.1, "gps_stale"), ("target", 0.29, None), ("target", 0.31, "target_stale"),
    ("target", -0.1, None), ("target", -0.3, "target_future"), ("odom", -5.0, "odom_future"),
])
def test_inputs_are_checked_for_age_at_arrival(kind, age_s, reason):
    planner = LandingPlanner(PlannerParams(odom_timeout_s=0.1, range_timeout_s=0.2, gps_timeout_s=2.0,
                                           target_stale_s=0.3))
    if reason is None:
        planner.check_age(kind, 10.0 - age_s, 10.0)
        return
    with pytest.raises(InputRejected) as err:
        planner.check_age(kind, 10.0 - age_s, 10.0)
    assert err.value.reason == reason


def test_final_approach_goes_around_when_the_lidar_crosses_the_platform_edge():
    b = descend_bench(edge_jump_m=0.12, search_altitude_m=4.0)
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.25])
    b.rel = [0.0, 0.0, -0.25]
    b.until(Phase.FINAL_APPROACH, 0.1)
    b.rel = None
    for i in range(50):  # lidar noise and a slow descent: no go-around
        b.range_override = 0.20 - 0.001 * i + 0.03 * (-1) ** i
        b.tick()
    assert b.phase is Phase.FINAL_APPROACH
    b.range_override = 0.50  # one outlier reading: no go-around
    b.tick()
    b.range_override = 0.15
    b.tick()
    assert b.phase is Phase.FINAL_APPROACH
    b.range_override = 0.0  # one near return (dust, the gear) under the platform reading ...
    b.tick()
    b.range_override = 0.15
    b.tick(4)  # ... is no baseline for a jump: no go-around
    assert b.phase is Phase.FINAL_APPROACH
    b.range_override = 0.15 + PLATFORM_M  # the beam now hits the ground beside the platform ...
    b.tick(2)
    assert b.phase is Phase.FINAL_APPROACH
    b.tick()  # ... and keeps hitting it: three readings (30 ms)
    assert (b.phase, b.planner.attempt) == (Phase.SEARCH, 1)
    assert "slid off the platform edge" in b.last.reason
    assert b.z_sp == pytest.approx(4.0)


def test_a_given_turn_rate_sets_the_target_acceleration_to_w_cross_v():
    planner = LandingPlanner(PlannerParams(target_velocity_filter_tau_s=0.0))
    q = quat_from_euler(0.0, 0.0, 0.0)
    for k in range(3):
        t = 0.02 * k
        planner.update_vehicle(VehicleState(t, np.zeros(3), np.zeros(3), q, np.zeros(3)))
        planner.update_target(TargetEstimate(t, np.array([1.0, 0.0, -2.0]), np.array([2.0, 0.0, 0.0]), 0.5))
    # Velocity (2, 0) turning left at 0.5 rad/s: centripetal acceleration 1 m/s^2 along +y.
    assert planner.inputs.target.a_T_W_mps2 == pytest.approx([0.0, 1.0, 0.0])


def turning_descent(turn_rate_radps, **overrides):
    """In DESCEND 1 m above the platform, aligned, flying with the target at 2 m/s while it turns."""
    # odom_position_filter_tau_s 0: the bench holds p while it reports v = 2 m/s, an odometry
    # whose position and velocity disagree, which the complementary filter would integrate.
    b = descend_bench(setpoint_lead_max_m=0.5, target_velocity_filter_tau_s=0.0,
                      odom_position_filter_tau_s=0.0, **overrides)
    b.p = np.array([0.0, 0.0, PLATFORM_M + 1.0])
    b.v = np.array([2.0, 0.0, 0.0])
    b.rel, b.v_rel, b.turn_rate = [0.0, 0.0, -1.0], np.zeros(3), turn_rate_radps
    b.tick(10)  # the estimates are 40 ms old: the odometry history must hold the new velocity
    return b


def test_the_descent_waits_out_a_turn_below_the_hold_height():
    b = turning_descent(0.5, turn_hold_height_m=1.2, turn_hold_accel_mps2=0.3, turn_hold_max_s=3.0)
    assert b.planner.inputs.target.a_T_W_mps2 == pytest.approx([0.0, 1.0, 0.0])
    z0 = b.z_sp
    b.run_for(0.5)
    assert b.phase is Phase.DESCEND and b.z_sp >= z0  # the setpoint stops going down
    # Driving straight, the same descent goes on down.
    c = turning_descent(0.0, turn_hold_height_m=1.2, turn_hold_accel_mps2=0.3, turn_hold_max_s=3.0)
    z0 = c.z_sp
    c.run_for(0.5)
    assert c.z_sp < z0 - 0.2


def test_the_turn_hold_gives_up_after_its_time_limit():
    b = turning_descent(0.5, turn_hold_height_m=1.2, turn_hold_accel_mps2=0.3, turn_hold_max_s=0.5)
    z0 = b.z_sp
    b.run_for(0.3)
    assert b.z_sp >= z0
    b.run_for(1.0)  # the rover keeps turning (a circuit): it is landed on anyway
    assert b.z_sp < z0 - 0.1


def test_the_turn_hold_leaves_a_target_faster_than_its_speed_limit_alone():
    # The same 2 m/s turn: held with a limit above the target's speed, not with one below it.
    slow_enough = turning_descent(0.5, turn_hold_height_m=1.2, turn_hold_accel_mps2=0.3, turn_hold_max_s=3.0,
                                  turn_hold_max_target_speed_mps=2.5)
    z0 = slow_enough.z_sp
    slow_enough.run_for(0.5)
    assert slow_enough.z_sp >= z0
    too_fast = turning_descent(0.5, turn_hold_height_m=1.2, turn_hold_accel_mps2=0.3, turn_hold_max_s=3.0,
                               turn_hold_max_target_speed_mps=1.5)
    z0 = too_fast.z_sp
    too_fast.run_for(0.5)
    assert too_fast.z_sp < z0 - 0.2


def test_set_params_in_flight_keeps_the_mission_and_takes_effect_at_the_next_step():
    """The node's run-time `ros2 param set`: the phase, setpoints and timers carry on."""
    import dataclasses

    b = descend_bench()
    b.run_for(0.3)
    z_before = b.z_sp
    dz_old = z_before - b.tick().setpoint.z_sp_m  # one step at descent_rate_max_mps
    phase, attempt, z_sp = b.phase, b.planner.attempt, b.z_sp
    faster = dataclasses.replace(b.params, descent_rate_max_mps=2.0 * b.params.descent_rate_max_mps,
                                 landed_hold_s=0.2)
    b.planner.set_params(faster)
    assert (b.phase, b.planner.attempt) == (phase, attempt)
    dz_fast = z_sp - b.tick().setpoint.z_sp_m
    assert dz_old > 0.0 and dz_fast == pytest.approx(2.0 * dz_old, rel=1e-6)  # twice the rate, no jump
    assert b.planner._detectors.landed.params.landed_hold_s == 0.2 and b.planner.inputs.params is faster
    with pytest.raises(ValueError, match="schedule_mode"):
        b.planner.set_params(dataclasses.replace(faster, schedule_mode="paper"))


def test_a_non_finite_setpoint_resets_the_mission_to_a_hold_and_is_never_output():
    """Issue 16: the core guards its own state. Odometry x = 1e308 is finite (the node's envelope
    rejects it, the core alone does not), but 2.5/s x 1e308 m overflows: NaN roll/pitch."""
    b = Bench()
    b.tick(5)
    b.p = np.array([1e308, 0.0, 2.2])
    r = b.tick()
    assert r.fault == "setpoint_nonfinite" and r.phase is Phase.IDLE
    sp = r.setpoint
    assert all(math.isfinite(v) for v in (sp.z_sp_m, sp.roll_rad, sp.pitch_rad, sp.yaw_rad, *sp.aim_W_m))
    b.p = np.array([0.0, 0.0, 2.2])  # back: the hold at 1e308 m overflows once more, then holds here
    for _ in range(3):
        sp = b.tick().setpoint
        assert all(math.isfinite(v) for v in (sp.z_sp_m, sp.roll_rad, sp.pitch_rad, *sp.aim_W_m))
    r = b.tick()
    assert r.fault == "" and r.setpoint.roll_rad == 0.0 and r.setpoint.pitch_rad == 0.0
    assert r.setpoint.z_sp_m == 2.2


def test_a_non_finite_velocity_integral_resets_the_landing_to_a_hold():
    b = Bench()
    b.rel = [0.05, 0.0, -2.0]
    b.start()
    b.until(Phase.DESCEND, 5.0)
    b.planner._mission.integral_W_mps2 = np.array([math.nan, 0.0])  # whatever got it there
    r = b.tick()
    assert r.fault == "state_nonfinite" and r.phase is Phase.IDLE and "non-finite" in r.reason
    sp = r.setpoint
    assert all(math.isfinite(v) for v in (sp.z_sp_m, sp.roll_rad, sp.pitch_rad, sp.yaw_rad))
    assert sp.z_sp_m == pytest.approx(b.p[2])  # hold where it is: no descent, no climb
    assert all(np.isfinite(b.planner._mission.integral_W_mps2))


@pytest.mark.parametrize("window_s,commits", [(0.0, True), (0.05, False)])
def test_one_near_lidar_return_commits_the_final_approach_only_without_the_median(window_s, commits):
    b = descend_bench(height_median_window_s=window_s, setpoint_lead_max_m=0.05)
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.8])
    b.rel = [0.0, 0.0, -0.8]
    b.tick(10)
    assert b.phase is Phase.DESCEND
    b.range_override = 0.1  # one spurious near return (dust, the landing gear) 0.8 m up
    b.tick()
    b.range_override = None
    assert (b.phase is Phase.FINAL_APPROACH) is commits
    b.tick(5)
    assert (b.phase is Phase.FINAL_APPROACH) is commits  # with the median: still descending normally


def test_landed_on_a_vibrating_platform_despite_a_spurious_range():
    """Standing on the driven rover: the odometry's vertical speed swings +-0.3 m/s (vibration and
    the EKF's error; more than landed_vz_max_mps in single samples, zero on average) and the lidar
    gives one spurious near return: landed after the hold, not restarted by either."""
    b = descend_bench()
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.25])
    b.rel = [0.0, 0.0, -0.25]
    b.until(Phase.FINAL_APPROACH, 0.1)
    b.rel = None
    b.p = np.array([0.0, 0.0, PLATFORM_M + 0.05])
    t_down = b.t
    for i in range(200):
        b.v = np.array([0.0, 0.0, 0.3 * math.sin(2.0 * math.pi * 10.0 * b.t)])
        b.range_override = 0.0 if i == 20 else 0.05 + 0.01 * (-1) ** i
        if b.tick().phase is Phase.LANDED:
            break
    assert b.phase is Phase.LANDED
    assert b.t - t_down == pytest.approx(b.params.landed_hold_s, abs=0.021)
