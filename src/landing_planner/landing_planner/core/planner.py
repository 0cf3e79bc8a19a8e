"""The landing planner: latest inputs + the procedure of ``phases`` -> setpoints, one step at a time.

The planner keeps the target in the world frame: an estimate stamped at
exposure time t_m gives p_T(t_m) = p_V(t_m) + p_rel (p_V(t_m) interpolated
from the odometry history) and v_T = v_V(t_m) + v_rel (low-passed with
target_velocity_filter_tau_s: the rover's velocity changes slowly, the
tracker's velocity estimate is the noisiest thing we get). It is predicted to the
present at constant velocity, which compensates the tracker's 20-60 ms
latency and carries the vehicle through short dropouts (and through the final
approach, where the camera is too close to see the beacon).

Visible means: the last /landing_target/visible was true and is fresh, and
the last estimate is finite and at most target_stale_s old. Only a visible
target lets the altitude setpoint go down in VISION_APPROACH/DESCEND; a stale
target holds the altitude and keeps steering on the prediction.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from landing_planner.core.control import horizontal_command, saturate_norm, step_yaw
from landing_planner.core.params import PlannerParams
from landing_planner.core.phases import (
    FLYING_PHASES,
    STARTABLE_PHASES,
    Conditions,
    Phase,
    Transition,
    transition,
)
from landing_planner.core.schedule import (
    PaperSchedule,
    descent_rate_mps,
    ramp_down,
    touchdown_miss_m,
)
from landing_planner.core.types import (
    GpsFix,
    InputRejected,
    RangeSample,
    Setpoint,
    TargetEstimate,
    VehicleState,
    all_finite,
)

HISTORY_S = 1.0  # odometry kept for latency compensation (the tracker is 20-60 ms late)
GPS_VELOCITY_WINDOW_S = 1.5  # fixes used for the GPS velocity fit
# An estimate is ignored once /landing_target/visible has said false this long: the flag and
# the estimate of one image arrive in either order, so the first blind frame is not dropped.
BLIND_GRACE_S = 0.05
FUTURE_TOLERANCE_S = 0.2
EDGE_WINDOW_S = 0.3  # the lidar history the platform-edge test looks back over
EDGE_CONFIRM_SAMPLES = 3  # the rise must hold this many readings (30 ms at 100 Hz): no single outlier
_NO_FLOOR_M = -math.inf


@dataclass(frozen=True)
class StepResult:
    setpoint: Setpoint | None  # None: no output this step (see ``no_output_reason``)
    phase: Phase
    attempt: int
    reason: str  # reason of the last transition
    changed: bool  # a transition happened in this step
    no_output_reason: str = ""


@dataclass(frozen=True)
class _TargetTrack:
    """Target in map at exposure time t_s; predicted with its acceleration for at most horizon_s."""

    t_s: float
    p_T_W_m: np.ndarray
    v_T_W_mps: np.ndarray
    a_T_W_mps2: np.ndarray  # horizontal only (the platform stays at its height)
    horizon_s: float

    def position_at(self, t_s: float) -> np.ndarray:
        dt = t_s - self.t_s
        h = min(max(dt, 0.0), self.horizon_s)
        return self.p_T_W_m + self.v_T_W_mps * dt + self.a_T_W_mps2 * (h * dt - 0.5 * h * h)

    def velocity_at(self, t_s: float) -> np.ndarray:
        return self.v_T_W_mps + self.a_T_W_mps2 * min(max(t_s - self.t_s, 0.0), self.horizon_s)


class LandingPlanner:
    """Feed inputs with ``update_*``; call ``step(t)`` at rate_hz; start/abort with ``request_*``."""

    def __init__(self, params: PlannerParams):
        self.params = params
        self._odom: deque[VehicleState] = deque()
        self._ranges: deque[RangeSample] = deque()
        self._gps: deque[GpsFix] = deque()
        self._target: _TargetTrack | None = None
        self._visible_flag: tuple[float, bool] | None = None
        self._blind_since_t_s: float | None = None
        self.reset()

    # ----------------------------------------------------------------- inputs
    def reset(self) -> None:
        """Back to IDLE, forgetting the mission (inputs are kept)."""
        self.phase = Phase.IDLE
        self.attempt = 0
        self.reason = "idle"
        self._phase_t_s: float | None = None
        self._last_visible_t_s: float | None = None
        self._close_since_t_s: float | None = None
        self._close = False
        self._landed_since_t_s: float | None = None
        self._z_sp_m: float | None = None
        self._yaw_sp_rad: float | None = None
        self._hold_W_m: np.ndarray | None = None
        self._approach_z_m: float | None = None
        self._paper: PaperSchedule | None = None
        self._touchdown_z_m: float | None = None
        self._integral_W_mps2 = np.zeros(2)
        self._gps_near_since_t_s: float | None = None
        self._turn_held_s = 0.0  # time the current descent has waited for turns

    def check_age(self, kind: str, t_s: float, t_now_s: float) -> None:
        """Reject an input stamped too long ago (or in the future) for its use, at arrival.

        kind is 'odom', 'range', 'gps' or 'target'; the limits are odom_timeout_s,
        range_timeout_s, gps_timeout_s and target_stale_s. A stamp more than
        FUTURE_TOLERANCE_S ahead of now means unsynchronised clocks: it would look fresh forever.
        """
        p = self.params
        max_age_s = {"odom": p.odom_timeout_s, "range": p.range_timeout_s, "gps": p.gps_timeout_s,
                     "target": p.target_stale_s}[kind]
        age_s = t_now_s - t_s
        if age_s > max_age_s:
            raise InputRejected(f"{kind}_stale", f"{kind} stamped {age_s:.3f} s ago (limit {max_age_s} s)")
        if age_s < -FUTURE_TOLERANCE_S:
            raise InputRejected(f"{kind}_future",
                                f"{kind} stamped {-age_s:.3f} s in the future: clocks differ?")

    def update_vehicle(self, state: VehicleState) -> None:
        if not all_finite(state.t_s, state.p_W_m, state.v_W_mps, state.q_WB_xyzw, state.yaw_rad):
            raise InputRejected("odom_nan", "odometry has NaN/inf")
        if self._odom and state.t_s < self._odom[-1].t_s:
            raise InputRejected("odom_out_of_order", "odometry older than the previous one")
        self._odom.append(state)
        while self._odom and self._odom[0].t_s < state.t_s - HISTORY_S:
            self._odom.popleft()

    def update_range(self, sample: RangeSample) -> None:
        p = self.params
        if not all_finite(sample.t_s, sample.range_m):
            raise InputRejected("range_nan", "range is NaN/inf (no return)")
        if not p.range_min_m <= sample.range_m <= p.range_max_m:
            raise InputRejected("range_out_of_limits",
                                f"range {sample.range_m:.3f} m outside [{p.range_min_m}, {p.range_max_m}] m")
        self._ranges.append(sample)
        keep_s = max(p.landed_hold_s, p.range_timeout_s) + 0.5
        while self._ranges and self._ranges[0].t_s < sample.t_s - keep_s:
            self._ranges.popleft()

    def update_gps(self, fix: GpsFix) -> None:
        if not all_finite(fix.t_s, fix.p_W_m):
            raise InputRejected("gps_nan", "GPS fix has NaN/inf")
        self._gps.append(fix)
        while self._gps and self._gps[0].t_s < fix.t_s - GPS_VELOCITY_WINDOW_S:
            self._gps.popleft()

    def update_target(self, est: TargetEstimate) -> bool:
        """Take a tracker estimate; returns False (ignored) while the tracker says not visible.

        While the beacon is out of view the tracker keeps publishing its own dead-reckoned
        estimate; the planner predicts from the last seen one instead (with the target's
        acceleration), so a rover that turns during the blind final approach is followed.
        """
        if not all_finite(est.t_s, est.p_rel_W_m, est.v_rel_W_mps):
            raise InputRejected("target_nan", "target estimate has NaN/inf")
        if not self._odom:
            raise InputRejected("target_without_odom", "target estimate before any odometry")
        if self.params.ignore_blind_estimates and self._blind_for_s() >= BLIND_GRACE_S:
            return False
        prev = self._target
        if prev is not None and est.t_s <= prev.t_s:
            raise InputRejected("target_out_of_order", "target estimate not newer than the previous one")
        p = self.params
        p_V, v_V = self._vehicle_at(est.t_s)
        v_T = v_V + np.asarray(est.v_rel_W_mps, dtype=float)
        a_T = np.zeros(3)
        if prev is not None and est.t_s - prev.t_s <= p.target_lost_timeout_s:
            dt = est.t_s - prev.t_s
            tau = p.target_velocity_filter_tau_s
            if tau > 0.0:
                v_T = prev.v_T_W_mps + dt / (tau + dt) * (v_T - prev.v_T_W_mps)
            if p.target_accel_feedforward and est.turn_rate_radps is not None:
                # The tracker's turn rate: a = w z x v_T (a turn; the tracker filters it already).
                w = float(est.turn_rate_radps)
                a_T = saturate_norm(np.array([-w * v_T[1], w * v_T[0], 0.0]), p.target_accel_max_mps2)
            elif p.target_accel_feedforward:
                # No turn rate given: differentiate the filtered velocity.
                a_new = (v_T - prev.v_T_W_mps) / dt
                a_new[2] = 0.0
                tau_a = p.target_accel_filter_tau_s
                a_T = prev.a_T_W_mps2 + dt / (tau_a + dt) * (a_new - prev.a_T_W_mps2)
                a_T = saturate_norm(a_T, p.target_accel_max_mps2)
        self._target = _TargetTrack(est.t_s, p_V + np.asarray(est.p_rel_W_m, dtype=float), v_T, a_T,
                                    p.target_prediction_accel_horizon_s)
        return True

    def update_visibility(self, t_s: float, visible: bool) -> None:
        if visible:
            self._blind_since_t_s = None
        elif self._blind_since_t_s is None:
            self._blind_since_t_s = float(t_s)
        self._visible_flag = (float(t_s), bool(visible))

    def _blind_for_s(self) -> float:
        """How long /landing_target/visible has said false (0 when it says true or never came)."""
        if self._blind_since_t_s is None or self._visible_flag is None:
            return 0.0
        return self._visible_flag[0] - self._blind_since_t_s

    # --------------------------------------------------------------- requests
    def request_start(self, t_s: float) -> tuple[bool, str]:
        """Begin a landing (from IDLE or ABORTED); refused without fresh odometry."""
        if self.phase not in STARTABLE_PHASES:
            return False, f"refused: the planner is in phase {self.phase.value}, not IDLE or ABORTED"
        return self._request(t_s, Conditions(start_requested=True), "landing started")

    def request_abort(self, t_s: float) -> tuple[bool, str]:
        """Abort a landing in flight: climb to (at least) the search altitude and hold."""
        if self.phase not in FLYING_PHASES:
            return False, f"refused: nothing to abort in phase {self.phase.value}"
        return self._request(t_s, Conditions(abort_requested=True),
                             "landing aborted: climbing to the search altitude and holding")

    def _request(self, t_s: float, conditions: Conditions, message: str) -> tuple[bool, str]:
        vehicle = self._fresh_vehicle(t_s)
        if vehicle is None:
            return False, "refused: no fresh odometry on /quad/odom"
        self._enter(transition(self.phase, self.attempt, conditions, self.params.max_search_attempts),
                    t_s, vehicle)
        return True, message

    # ------------------------------------------------------------------- step
    def step(self, t_s: float) -> StepResult:
        p = self.params
        vehicle = self._fresh_vehicle(t_s)
        if vehicle is None:
            return StepResult(None, self.phase, self.attempt, self.reason, False, "no fresh odometry")
        p_V = vehicle.p_W_m
        if self._z_sp_m is None:  # first step: hold where we are
            self._z_sp_m, self._yaw_sp_rad = float(p_V[2]), vehicle.yaw_rad
            self._hold_W_m = p_V.copy()
            self._phase_t_s = t_s

        visible = self._target_visible(t_s)
        if visible:
            self._last_visible_t_s = t_s
        rel, v_rel = self._relative_target(t_s, vehicle)
        height = self._height_above_target_m(t_s, vehicle)
        miss = (touchdown_miss_m(rel, v_rel, height if height is not None else 0.0, p)
                if rel is not None else math.inf)

        tr = transition(self.phase, self.attempt, self._conditions(t_s, visible, rel, miss, height, vehicle),
                        p.max_search_attempts)
        if tr.changed:
            self._enter(tr, t_s, vehicle)
        setpoint = self._setpoint(t_s, vehicle, visible, rel, miss)
        return StepResult(setpoint, self.phase, self.attempt, self.reason, tr.changed)

    # ---------------------------------------------------------------- helpers
    def _fresh_vehicle(self, t_s: float) -> VehicleState | None:
        if not self._odom or t_s - self._odom[-1].t_s > self.params.odom_timeout_s:
            return None
        return self._odom[-1]

    def _vehicle_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Vehicle position and velocity at ``t_s``, interpolated in the odometry history."""
        times = np.array([s.t_s for s in self._odom])
        ps = np.array([s.p_W_m for s in self._odom])
        vs = np.array([s.v_W_mps for s in self._odom])
        p = np.array([np.interp(t_s, times, ps[:, i]) for i in range(3)])
        v = np.array([np.interp(t_s, times, vs[:, i]) for i in range(3)])
        return p, v

    def _target_visible(self, t_s: float) -> bool:
        p = self.params
        if self._visible_flag is None or self._target is None:
            return False
        flag_t, flag = self._visible_flag
        return flag and t_s - flag_t <= p.target_stale_s and t_s - self._target.t_s <= p.target_stale_s

    def _relative_target(self, t_s: float, vehicle: VehicleState):
        if self._target is None:
            return None, None
        rel = self._target.position_at(t_s) - vehicle.p_W_m
        return rel, self._target.velocity_at(t_s) - vehicle.v_W_mps

    def _fresh_range_m(self, t_s: float) -> float | None:
        if self._ranges and t_s - self._ranges[-1].t_s <= self.params.range_timeout_s:
            return self._ranges[-1].range_m
        return None

    def _height_above_target_m(self, t_s: float, vehicle: VehicleState) -> float | None:
        """Lidar range (the platform top when over the rover); the target estimate when no range."""
        rng = self._fresh_range_m(t_s)
        if rng is not None:
            return rng
        if self._target is not None and t_s - self._target.t_s <= self.params.target_lost_timeout_s:
            return float(vehicle.p_W_m[2] - self._target.p_T_W_m[2])
        return None

    def _surface_z_m(self, t_s: float, vehicle: VehicleState) -> float:
        """Map z of the landing surface (target top), the floor of the descent setpoints."""
        if self._target is not None:
            return float(self._target.p_T_W_m[2])
        rng = self._fresh_range_m(t_s)
        return float(vehicle.p_W_m[2] - rng) if rng is not None else _NO_FLOOR_M

    def _gps_estimate(self, t_s: float):
        """(position now, velocity) of the landing area from the GPS fixes, or (None, None) if stale."""
        if not self._gps or t_s - self._gps[-1].t_s > self.params.gps_timeout_s:
            return None, None
        fixes = [f for f in self._gps if f.t_s >= self._gps[-1].t_s - GPS_VELOCITY_WINDOW_S]
        last = fixes[-1]
        if len(fixes) < 3:
            return last.p_W_m.copy(), np.zeros(3)
        times = np.array([f.t_s for f in fixes]) - last.t_s
        ps = np.array([f.p_W_m for f in fixes])
        a = np.column_stack((times, np.ones_like(times)))
        (vel, pos), *_ = np.linalg.lstsq(a, ps, rcond=None)
        return pos + vel * (t_s - last.t_s), vel

    def _update_close(self, t_s: float, visible: bool, rel, miss: float) -> bool:
        """Horizontal-close test: the paper's bare threshold, or hysteresis in space and time."""
        p = self.params
        if rel is None or not visible:
            # Not visible: keep the last decision (the lost timeout decides what happens next).
            return self._close
        if p.schedule_mode == "paper":
            self._close = float(np.linalg.norm(rel[:2])) < p.horizontal_close_radius_m
            return self._close
        if self._close:
            self._close = miss <= p.horizontal_close_exit_radius_m
            self._close_since_t_s = None if not self._close else self._close_since_t_s
            return self._close
        if miss < p.horizontal_close_radius_m:
            if self._close_since_t_s is None:
                self._close_since_t_s = t_s
            self._close = t_s - self._close_since_t_s >= p.horizontal_close_hold_s
        else:
            self._close_since_t_s = None
        return self._close

    def _update_landed(self, t_s: float, vehicle: VehicleState) -> bool:
        """Range small and steady and vertical speed ~0, all held for landed_hold_s."""
        p = self.params
        rng = self._fresh_range_m(t_s)
        if rng is None or rng > p.landed_range_max_m or abs(float(vehicle.v_W_mps[2])) > p.landed_vz_max_mps:
            self._landed_since_t_s = None
            return False
        if self._landed_since_t_s is None:
            self._landed_since_t_s = t_s
        window = [rng] + [r.range_m for r in self._ranges if r.t_s >= self._landed_since_t_s]
        if float(np.std(window)) > p.landed_range_std_max_m:
            self._landed_since_t_s = t_s  # not steady: the hold restarts
            return False
        return t_s - self._landed_since_t_s >= p.landed_hold_s

    def _conditions(self, t_s, visible, rel, miss, height, vehicle) -> Conditions:
        p = self.params
        lost = (not visible and (self._last_visible_t_s is None
                                 or t_s - self._last_visible_t_s >= p.target_lost_timeout_s))
        in_phase_s = t_s - self._phase_t_s
        landing = self.phase in (Phase.DESCEND, Phase.FINAL_APPROACH, Phase.FALLBACK)
        gps_pos, _ = self._gps_estimate(t_s)
        near_gps = (self.phase is Phase.GPS_APPROACH and gps_pos is not None
                    and float(np.linalg.norm(gps_pos[:2] - vehicle.p_W_m[:2])) <= p.gps_arrival_radius_m)
        if not near_gps:
            self._gps_near_since_t_s = None
        elif self._gps_near_since_t_s is None:
            self._gps_near_since_t_s = t_s
        range_m = self._fresh_range_m(t_s)
        return Conditions(
            target_visible=visible,
            target_lost=lost,
            horizontally_close=self._update_close(t_s, visible, rel, miss),
            vertically_close=height is not None and height < p.final_approach_height_m,
            gps_fresh=gps_pos is not None,
            search_timed_out=self.phase is Phase.SEARCH and in_phase_s >= p.search_timeout_s,
            landed=landing and self._update_landed(t_s, vehicle),
            landed_settled=self.phase is Phase.LANDED and in_phase_s >= p.done_delay_s,
            off_platform=self.phase is Phase.FINAL_APPROACH and self._range_jumped_up(t_s),
            below_takeoff_height=(self.phase is Phase.START and range_m is not None
                                  and range_m < p.takeoff_height_m),
            gps_arrived_blind=(self._gps_near_since_t_s is not None
                               and t_s - self._gps_near_since_t_s >= p.gps_arrival_timeout_s),
        )

    def _range_jumped_up(self, t_s: float) -> bool:
        """The fresh range is edge_jump_m above the lowest range of the last EDGE_WINDOW_S.

        Descending over the platform the range only falls; crossing its edge it rises by the
        platform height (0.2 m, Fig. 13c seen from the other side).
        """
        p = self.params
        rng = self._fresh_range_m(t_s)
        if rng is None or p.edge_jump_m <= 0.0:
            return False
        window = [r.range_m for r in self._ranges if t_s - EDGE_WINDOW_S <= r.t_s]
        if len(window) <= EDGE_CONFIRM_SAMPLES:
            return False
        before, recent = window[:-EDGE_CONFIRM_SAMPLES], window[-EDGE_CONFIRM_SAMPLES:]
        # A single lidar outlier (or the vehicle rocking on its gear at touchdown) is not an edge.
        return min(recent) - min(before) >= p.edge_jump_m

    def _turn_hold(self, t_s: float, vehicle: VehicleState) -> bool:
        """Improved mode: the target turns (accelerates) and we are low: wait before the blind part.

        Below the camera's last metre the rest of the descent is short and partly blind; a rover
        that turns meanwhile moves 0.5 a t^2 off the straight-line prediction.
        """
        p = self.params
        if self._target is None or p.turn_hold_accel_mps2 <= 0.0 or self._turn_held_s >= p.turn_hold_max_s:
            return False  # a rover that never stops turning (a circuit) is landed on anyway
        height = self._height_above_target_m(t_s, vehicle)
        if height is None or height > p.turn_hold_height_m:
            return False
        if float(np.linalg.norm(self._target.a_T_W_mps2[:2])) <= p.turn_hold_accel_mps2:
            return False
        self._turn_held_s += p.dt_s
        return True

    def _enter(self, tr: Transition, t_s: float, vehicle: VehicleState) -> None:
        """Apply a transition: per-phase state that starts when a phase is (re-)entered."""
        previous = self.phase
        self.phase, self.attempt, self.reason = tr.phase, tr.attempt, tr.reason
        self._phase_t_s = t_s
        p_V = vehicle.p_W_m
        z_now = float(p_V[2])
        if tr.phase is Phase.START:
            self._z_sp_m, self._yaw_sp_rad = z_now, vehicle.yaw_rad
            self._hold_W_m = p_V.copy()
            self._last_visible_t_s = None
            self._close, self._close_since_t_s = False, None
            self._integral_W_mps2 = np.zeros(2)
        elif tr.phase is Phase.VISION_APPROACH:
            if previous is not Phase.DESCEND or self._approach_z_m is None:
                self._approach_z_m = self._z_sp_m  # z_sp|0 of eq. (27)
            if self.params.schedule_mode == "paper":
                self._z_sp_m = self._approach_z_m  # Fig. 13a: back to the approach altitude
        elif tr.phase is Phase.DESCEND:
            self._paper = PaperSchedule.start(self._approach_z_m if self.params.schedule_mode == "paper"
                                              else self._z_sp_m)
            self._landed_since_t_s = None
            self._turn_held_s = 0.0
        elif tr.phase in (Phase.SEARCH, Phase.ABORTED, Phase.FALLBACK):
            self._hold_W_m = p_V.copy()
            self._close, self._close_since_t_s = False, None
            if tr.phase is Phase.ABORTED:
                self._z_sp_m = max(z_now, self.params.search_altitude_m)
            elif tr.phase is Phase.FALLBACK:
                self._z_sp_m = z_now
                if self.params.fallback_mode == "alternative":
                    self._hold_W_m = np.array([self.params.fallback_x_m, self.params.fallback_y_m, z_now])
            self._landed_since_t_s = None
        elif tr.phase is Phase.FINAL_APPROACH:
            self._z_sp_m = min(self._z_sp_m, z_now)
        elif tr.phase is Phase.LANDED:
            self._touchdown_z_m = z_now
            self._hold_W_m = p_V.copy()

    def _setpoint(self, t_s, vehicle: VehicleState, visible: bool, rel, miss) -> Setpoint:
        p = self.params
        phase = self.phase
        p_V, z_now = vehicle.p_W_m, float(vehicle.p_W_m[2])
        aim, v_ff, a_ff = self._hold_W_m, np.zeros(3), np.zeros(3)
        alpha = 0.0
        track_target = phase in (Phase.VISION_APPROACH, Phase.DESCEND, Phase.FINAL_APPROACH)
        if track_target and rel is not None:
            aim = p_V + rel
            if p.target_velocity_feedforward:
                v_ff = self._target.velocity_at(t_s)
                a_ff = self._target.a_T_W_mps2
        elif phase in (Phase.GPS_APPROACH, Phase.SEARCH):
            gps_pos, gps_vel = self._gps_estimate(t_s)
            if gps_pos is not None:
                aim = gps_pos
                v_ff = gps_vel if p.target_velocity_feedforward else np.zeros(3)

        range_m = self._fresh_range_m(t_s)
        if phase is Phase.IDLE and range_m is not None and range_m <= p.landed_range_max_m:
            # Standing on a surface, no landing asked for: motors idle (as after touchdown).
            return Setpoint(t_s, z_now - p.landed_push_down_m, 0.0, 0.0, self._yaw_sp_rad, p_V[:2].copy())
        if phase is Phase.START:
            # Take-off: straight up to takeoff_height_m (+0.5 m) before anything horizontal.
            surface_z = z_now - range_m if range_m is not None else z_now
            self._z_sp_m = max(self._z_sp_m, surface_z + p.takeoff_height_m + 0.5)
        if phase is Phase.SEARCH:
            self._z_sp_m = p.search_altitude_m
        elif phase is Phase.DESCEND and visible:
            floor = self._surface_z_m(t_s, vehicle)
            if p.schedule_mode == "paper":
                distance = float(np.linalg.norm(rel[:2]))
                self._z_sp_m = self._paper.update(z_now, distance, self._close, floor, p)
                alpha = self._paper.approach_angle_rad
            else:
                if self._turn_hold(t_s, vehicle):
                    self._z_sp_m = max(self._z_sp_m, z_now)  # stop here (not where the ramp had got to)
                else:
                    self._z_sp_m = ramp_down(self._z_sp_m, descent_rate_mps(miss, p), z_now, floor, p)
        elif phase is Phase.FINAL_APPROACH:
            self._z_sp_m = ramp_down(self._z_sp_m, p.final_descent_rate_mps, z_now, _NO_FLOOR_M, p)
        elif phase is Phase.FALLBACK:
            if float(np.linalg.norm(aim[:2] - p_V[:2])) <= p.fallback_radius_m:
                self._z_sp_m = ramp_down(self._z_sp_m, p.fallback_descent_rate_mps, z_now, _NO_FLOOR_M, p)

        if phase in (Phase.LANDED, Phase.DONE):
            return Setpoint(t_s, self._touchdown_z_m - p.landed_push_down_m, 0.0, 0.0, self._yaw_sp_rad,
                            self._hold_W_m[:2].copy())

        if p.yaw_mode == "target_heading" and track_target and rel is not None:
            v_T = self._target.v_T_W_mps
            if math.hypot(v_T[0], v_T[1]) >= p.heading_min_speed_mps:
                self._yaw_sp_rad = step_yaw(self._yaw_sp_rad, math.atan2(v_T[1], v_T[0]), p.dt_s, p)
        cmd = horizontal_command(aim, v_ff, p_V, vehicle.v_W_mps, self._yaw_sp_rad, p, self._integral_W_mps2,
                                 a_ff_W_mps2=a_ff)
        self._integral_W_mps2 = cmd.integral_W_mps2
        return Setpoint(t_s, float(self._z_sp_m), cmd.roll_rad, cmd.pitch_rad, self._yaw_sp_rad,
                        np.asarray(aim, dtype=float)[:2].copy(), alpha)

