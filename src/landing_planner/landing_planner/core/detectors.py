"""The planner's detectors: predicates over the inputs that need memory (hysteresis, hold times).

Each detector is a small class with its own state and a ``reset()``; the planner
evaluates them once per step (times in seconds on the node clock, positions in
the ENU map frame) and turns the results into :class:`~landing_planner.core.phases.Conditions`.
Some of them are evaluated only in the phases that need them (``landing and
landed.update(...)``): their state then changes only in those steps, which is part of
their behaviour. The phase entry actions of ``behaviour`` reset them where a phase
starts afresh.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from landing_planner.core.inputs import TargetTrack
from landing_planner.core.params import PlannerParams
from landing_planner.core.types import RangeSample

EDGE_WINDOW_S = 0.3  # the lidar history the platform-edge test looks back over
EDGE_CONFIRM_SAMPLES = 3  # the rise must hold this many readings (30 ms at 100 Hz): no single outlier


class HorizontallyClose:
    """Horizontal-close test: the paper's bare threshold, or hysteresis in space and time.

    paper: |p_rel,xy| < horizontal_close_radius_m, decided afresh every visible step.
    improved: the predicted touchdown miss must stay below horizontal_close_radius_m for
    horizontal_close_hold_s to become close, and exceed horizontal_close_exit_radius_m for
    horizontal_close_exit_hold_s to stop (0: at the first step beyond it).
    """

    def __init__(self, params: PlannerParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.close = False  # the current decision (the paper schedule reads it too)
        self._since_t_s: float | None = None
        self._out_since_t_s: float | None = None  # close, but the miss beyond the exit radius since

    def update(self, t_s: float, visible: bool, rel_W_m, miss_m: float) -> bool:
        p = self.params
        if rel_W_m is None or not visible:
            # Not visible: keep the last decision (the lost timeout decides what happens next).
            return self.close
        if p.schedule_mode == "paper":
            self.close = float(np.linalg.norm(rel_W_m[:2])) < p.horizontal_close_radius_m
            return self.close
        if self.close:
            if miss_m <= p.horizontal_close_exit_radius_m:
                self._out_since_t_s = None
                return True
            if self._out_since_t_s is None:
                self._out_since_t_s = t_s
            if t_s - self._out_since_t_s >= p.horizontal_close_exit_hold_s:
                self.close, self._since_t_s, self._out_since_t_s = False, None, None
            return self.close
        if miss_m < p.horizontal_close_radius_m:
            if self._since_t_s is None:
                self._since_t_s = t_s
            self.close = t_s - self._since_t_s >= p.horizontal_close_hold_s
        else:
            self._since_t_s = None
        return self.close


# A vertical-speed sample may reach this multiple of landed_vz_max_mps inside a hold (PX4's land
# detector widens its LNDMC_Z_VEL_MAX by 2.5 once landed): the mean over the hold must stay within it.
VZ_SAMPLE_FACTOR = 2.5


def _median_of_3(x: list[float]) -> np.ndarray:
    """Running median of three (the ends kept): removes a lone outlier, keeps a step."""
    a = np.asarray(x, dtype=float)
    if len(a) < 3:
        return a
    out = a.copy()
    out[1:-1] = np.median(np.stack((a[:-2], a[1:-1], a[2:])), axis=0)
    return out


class LandedDetector:
    """Range small and steady and vertical speed ~0, all held for landed_hold_s.

    Robust to what a vehicle standing on a driven rover sees (issue 13's reality profile): the
    range's spread is taken after a running median of three (a spurious near return, 1 % of a
    LidarLite's readings, does not restart the hold; a step does), and the vertical speed must
    be small on average over the hold, each sample within VZ_SAMPLE_FACTOR of the limit (the
    platform's vibration, +-0.13 m/s at 2 mm / 10 Hz, and the EKF's 0.1 m/s velocity error pass;
    a descent does not). Before this a landing on the vibrating platform stayed in
    FINAL_APPROACH for 25 s.
    """

    def __init__(self, params: PlannerParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self._since_t_s: float | None = None
        self._vz: list[float] = []

    def update(self, t_s: float, range_m: float | None, v_z_mps: float,
               ranges: Iterable[RangeSample]) -> bool:
        """``range_m``: the fresh range (None if stale); ``ranges``: the lidar history."""
        p = self.params
        if (range_m is None or range_m > p.landed_range_max_m
                or abs(v_z_mps) > VZ_SAMPLE_FACTOR * p.landed_vz_max_mps):
            self.reset()
            return False
        if self._since_t_s is None:
            self._since_t_s = t_s
        self._vz.append(v_z_mps)
        window = [r.range_m for r in ranges if r.t_s >= self._since_t_s] or [range_m]
        if float(np.std(_median_of_3(window))) > p.landed_range_std_max_m:
            self._since_t_s, self._vz = t_s, [v_z_mps]  # not steady: the hold restarts
            return False
        if t_s - self._since_t_s < p.landed_hold_s:
            return False
        if abs(float(np.mean(self._vz))) > p.landed_vz_max_mps:
            self._since_t_s, self._vz = t_s, [v_z_mps]  # still moving on average: hold again
            return False
        return True


class PlatformEdge:
    """The fresh range is edge_jump_m above the lowest range of the last EDGE_WINDOW_S.

    Descending over the platform the range only falls; crossing its edge it rises by the
    platform height (0.2 m, Fig. 13c seen from the other side). No state of its own: it
    looks at the lidar history.
    """

    def __init__(self, params: PlannerParams):
        self.params = params

    def reset(self) -> None:
        pass

    def jumped_up(self, t_s: float, range_m: float | None, ranges: Iterable[RangeSample]) -> bool:
        p = self.params
        if range_m is None or p.edge_jump_m <= 0.0:
            return False
        window = [r.range_m for r in ranges if t_s - EDGE_WINDOW_S <= r.t_s]
        if len(window) <= EDGE_CONFIRM_SAMPLES:
            return False
        before, recent = window[:-EDGE_CONFIRM_SAMPLES], window[-EDGE_CONFIRM_SAMPLES:]
        # A single lidar outlier (or the vehicle rocking on its gear at touchdown) is not an edge:
        # not a long one in the recent readings (all must be high), nor a short one (a near
        # return: dust, the gear) in the baseline, which is the lowest 3-sample median.
        baseline = float(np.min(_median_of_3(before)[1:-1])) if len(before) >= 3 else min(before)
        return min(recent) - baseline >= p.edge_jump_m


class TurnHold:
    """Improved mode: the target turns (accelerates) and we are low: wait before the blind part.

    Below the camera's last metre the rest of the descent is short and partly blind; a rover
    that turns meanwhile moves 0.5 a t^2 off the straight-line prediction. Each held step adds
    dt_s to ``held_s`` (reset when a descent starts); after turn_hold_max_s it holds no more.
    Not for a target faster than turn_hold_max_target_speed_mps (> 0).
    """

    def __init__(self, params: PlannerParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.held_s = 0.0  # time the current descent has waited for turns

    def update(self, target: TargetTrack | None, height_m: float | None) -> bool:
        """True (and one step counted) if the descent waits this step; ``height_m`` above the target."""
        p = self.params
        if target is None or p.turn_hold_accel_mps2 <= 0.0 or self.held_s >= p.turn_hold_max_s:
            return False  # a rover that never stops turning (a circuit) is landed on anyway
        if height_m is None or height_m > p.turn_hold_height_m:
            return False
        if float(np.linalg.norm(target.a_T_W_mps2[:2])) <= p.turn_hold_accel_mps2:
            return False
        if (p.turn_hold_max_target_speed_mps > 0.0
                and float(np.linalg.norm(target.v_T_filtered_W_mps[:2])) > p.turn_hold_max_target_speed_mps):
            return False  # a fast target's turns last seconds: waiting low loses the beacon (README)
        self.held_s += p.dt_s
        return True


class TargetLost:
    """Not visible for target_lost_timeout_s (since the last visible step, or ever)."""

    def __init__(self, params: PlannerParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.last_visible_t_s: float | None = None

    def update(self, t_s: float, visible: bool) -> bool:
        """Record a visible step; True when lost."""
        if visible:
            self.last_visible_t_s = t_s
        return (not visible and (self.last_visible_t_s is None
                                 or t_s - self.last_visible_t_s >= self.params.target_lost_timeout_s))


class GpsArrival:
    """Within gps_arrival_radius_m of the GPS position (in GPS_APPROACH) for gps_arrival_timeout_s."""

    def __init__(self, params: PlannerParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self._near_since_t_s: float | None = None

    def update(self, t_s: float, near: bool) -> bool:
        if not near:
            self._near_since_t_s = None
        elif self._near_since_t_s is None:
            self._near_since_t_s = t_s
        return (self._near_since_t_s is not None
                and t_s - self._near_since_t_s >= self.params.gps_arrival_timeout_s)


class Detectors:
    """All detectors of one planner; a new set on ``LandingPlanner.reset()``."""

    def __init__(self, params: PlannerParams):
        self.close = HorizontallyClose(params)
        self.landed = LandedDetector(params)
        self.edge = PlatformEdge(params)
        self.turn_hold = TurnHold(params)
        self.lost = TargetLost(params)
        self.gps_arrival = GpsArrival(params)

    def set_params(self, params: PlannerParams) -> None:
        """New thresholds for every detector; their state (timers, hysteresis) is kept."""
        for detector in (self.close, self.landed, self.edge, self.turn_hold, self.lost, self.gps_arrival):
            detector.params = params
