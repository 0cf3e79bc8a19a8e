"""The planner's inputs: buffers of odometry, lidar range and GPS, the target track, visibility.

Conventions: positions and velocities in the map frame (ENU, ``_W``), times in
seconds on the node clock (the stamps of the messages, ``t_s``).

The target is kept in the world frame: an estimate stamped at exposure time
t_m gives p_T(t_m) = p_V(t_m) + p_rel (p_V(t_m) interpolated from the
odometry history) and v_T = v_V(t_m) + v_rel. The position loop takes v_T as
it is: the odometry's velocity error inside v_V(t_m) is the one in the
vehicle's own velocity that the loop compares it with, and cancels only if
neither is filtered (a 0.2 s low-pass left 2.4 cm of the reality profile's
6.7 cm), and the prediction of p_T to now uses it too. The decisions'
velocities (the relative velocity in the predicted touchdown miss, the
target's heading and acceleration) take v_T low-passed with
target_velocity_filter_tau_s: a tracker's velocity noise would make them
flicker. It is predicted to
the present with its acceleration (for at most
target_prediction_accel_horizon_s, then at constant velocity), which
compensates the tracker's 20-60 ms latency and carries the vehicle through
short dropouts (and through the final approach, where the camera is too
close to see the beacon).

Visible means: the last /landing_target/visible was true and is fresh, and
the last estimate is finite and at most target_stale_s old. Only a visible
target lets the altitude setpoint go down in VISION_APPROACH/DESCEND; a stale
target holds the altitude and keeps steering on the prediction.

:class:`PlannerInputs` owns all of this and answers read-only queries about
it (nothing here changes the mission); ``reset()`` of the planner keeps it.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from precland_common.core import stamps
from precland_common.core.rotations import rotation_from_quat
from precland_common.core.vehicle import GRAVITY_MPS2

from landing_planner.core.control import saturate_norm
from landing_planner.core.params import PlannerParams
from landing_planner.core.types import (
    GpsFix,
    InputRejected,
    RangeSample,
    TargetEstimate,
    VehicleState,
    all_finite,
)

POSITION_RESET_M = 0.5  # smooth_position: a larger jump of the odometry is a reset, not noise
HISTORY_S = 1.0  # odometry kept for latency compensation (the tracker is 20-60 ms late)
GPS_VELOCITY_WINDOW_S = 1.5  # fixes used for the GPS velocity fit
# An estimate is ignored once /landing_target/visible has said false this long: the flag and
# the estimate of one image arrive in either order, so the first blind frame is not dropped.
BLIND_GRACE_S = 0.05
FUTURE_TOLERANCE_S = stamps.FUTURE_TOLERANCE_S  # 0.2 s, the same for every node
NO_FLOOR_M = -math.inf  # surface z when nothing below is known: the descent has no floor
# REP 117 ranges without a distance: valid readings (the node counts them without a warning).
RANGE_INF = {True: ("range_no_return", "range +inf: no return within max_range (REP 117)"),
             False: ("range_too_close", "range -inf: closer than min_range (REP 117)")}


@dataclass(frozen=True)
class TargetTrack:
    """Target in map at exposure time t_s; predicted with its acceleration for at most horizon_s."""

    t_s: float
    p_T_W_m: np.ndarray
    v_T_W_mps: np.ndarray  # as estimated: the position loop's feedforward and the prediction
    a_T_W_mps2: np.ndarray  # horizontal only (the platform stays at its height)
    horizon_s: float
    v_T_filtered_W_mps: np.ndarray  # low-passed (target_velocity_filter_tau_s): the decisions

    def position_at(self, t_s: float) -> np.ndarray:
        dt = t_s - self.t_s
        h = min(max(dt, 0.0), self.horizon_s)
        return self.p_T_W_m + self.v_T_W_mps * dt + self.a_T_W_mps2 * (h * dt - 0.5 * h * h)

    def velocity_at(self, t_s: float) -> np.ndarray:
        return self.v_T_W_mps + self._accelerated_s(t_s) * self.a_T_W_mps2

    def filtered_velocity_at(self, t_s: float) -> np.ndarray:
        return self.v_T_filtered_W_mps + self._accelerated_s(t_s) * self.a_T_W_mps2

    def _accelerated_s(self, t_s: float) -> float:
        return min(max(t_s - self.t_s, 0.0), self.horizon_s)


def tilt_acceleration_W(q_WB_xyzw) -> np.ndarray:
    """Horizontal acceleration (x, y, 0) the attitude gives when the thrust holds the altitude:
    g (R e3)_xy / (R e3)_z, the forward model the planner inverts (control.py), in map axes."""
    thrust_axis = rotation_from_quat(np.asarray(q_WB_xyzw, dtype=float))[:, 2]
    if thrust_axis[2] <= 0.1:  # beyond ~84 deg of tilt: no altitude-holding thrust exists; no guess
        return np.zeros(3)
    return np.array([thrust_axis[0], thrust_axis[1], 0.0]) * (GRAVITY_MPS2 / thrust_axis[2])


def predict_horizontal(vehicle: VehicleState, t_s: float, max_s: float) -> VehicleState:
    """The vehicle's horizontal position and velocity carried from its stamp to ``t_s``.

    The odometry the planner steers on (/quad/odom_companion: 40 Hz, 20 ms late under the
    reality profile) is held between samples while the target prediction runs on to ``t_s``:
    held, the position error grows by the relative velocity times the sample's age and drops
    back at the next sample, and the velocity by the acceleration times the age, a 40 Hz
    sawtooth that k_p k_v and k_v turn into tilt-setpoint jumps. The prediction uses the
    acceleration of the vehicle's own attitude (:func:`tilt_acceleration_W`) for
    dt = min(t_s - stamp, max_s): p + v dt + a dt^2 / 2, v + a dt. Altitude, vertical velocity,
    attitude and rates are left as measured; dt <= 0 (or max_s 0) returns ``vehicle`` itself.
    """
    dt = min(t_s - vehicle.t_s, max_s)
    if dt <= 0.0:
        return vehicle
    a = tilt_acceleration_W(vehicle.q_WB_xyzw)
    v0 = np.asarray(vehicle.v_W_mps, dtype=float)
    p = np.asarray(vehicle.p_W_m, dtype=float) + (v0 + 0.5 * a * dt) * dt
    v = v0 + a * dt
    p[2], v[2] = vehicle.p_W_m[2], vehicle.v_W_mps[2]
    return VehicleState(vehicle.t_s + dt, p, v, vehicle.q_WB_xyzw, vehicle.w_B_radps)


def smooth_position(prev: VehicleState, state: VehicleState, tau_s: float) -> VehicleState:
    """``state`` with its horizontal position complementary-filtered against ``prev`` (the previous
    output): prev's position carried on by the mean of the two velocities, then pulled towards the
    measured position by 1 - exp(-dt / tau_s).

    Why: the planner only ever uses the position in differences over tens of milliseconds (the
    target anchored at its exposure, p_T = p_V(t_m) + p_rel, against the vehicle now), and an
    EKF's output position carries fast noise (GPS-update steps; the simulator's 2 cm white) that
    two samples do not share: it went straight into the position error, 2-3 cm of it. Integrated
    velocity carries no such noise, and the pull keeps the absolute position within
    tau_s * (velocity error) of the measured one (what the GPS approach and the holds use).
    A measured position more than POSITION_RESET_M from the carried one is an estimator reset
    (or a jump in a test): taken as measured. A sample with prev's stamp keeps prev's filtered
    position. Altitude and everything else are left as measured; tau_s 0 returns ``state``.
    """
    dt = state.t_s - prev.t_s
    if tau_s <= 0.0 or dt < 0.0:
        return state
    p = np.asarray(state.p_W_m, dtype=float).copy()
    if dt == 0.0:
        p[:2] = np.asarray(prev.p_W_m, dtype=float)[:2]
        return dataclasses.replace(state, p_W_m=p)
    carried = np.asarray(prev.p_W_m, dtype=float)[:2] + 0.5 * dt * (
        np.asarray(prev.v_W_mps, dtype=float)[:2] + np.asarray(state.v_W_mps, dtype=float)[:2])
    if not float(np.linalg.norm(p[:2] - carried)) <= POSITION_RESET_M:
        return state
    p[:2] = carried + (1.0 - math.exp(-dt / tau_s)) * (p[:2] - carried)
    return dataclasses.replace(state, p_W_m=p)


class PlannerInputs:
    """The latest inputs and what the planner derives from them alone.

    Attributes read by the rest of the planner (do not modify them from outside):

    * ``target``: the :class:`TargetTrack` of the last accepted estimate, None before one;
    * ``ranges``: the lidar samples of the last max(landed_hold_s, range_timeout_s) + 0.5 s,
      oldest first (the landed and platform-edge detectors look back over them).
    """

    def __init__(self, params: PlannerParams):
        self.params = params
        self._odom: deque[VehicleState] = deque()
        self.ranges: deque[RangeSample] = deque()
        self._gps: deque[GpsFix] = deque()
        self.target: TargetTrack | None = None
        self._visible_flag: tuple[float, bool] | None = None
        self._blind_since_t_s: float | None = None

    # ---------------------------------------------------------------- updates
    def check_age(self, kind: str, t_s: float, t_now_s: float) -> None:
        """Reject an input stamped too long ago (or in the future) for its use, at arrival.

        kind is 'odom', 'range', 'gps', 'target' or 'visible'; the limits are odom_timeout_s,
        range_timeout_s, gps_timeout_s and target_stale_s (the estimate's and the visibility's).
        A stamp more than FUTURE_TOLERANCE_S ahead of now means unsynchronised clocks: it would look
        fresh forever.
        """
        p = self.params
        max_age_s = {"odom": p.odom_timeout_s, "range": p.range_timeout_s, "gps": p.gps_timeout_s,
                     "target": p.target_stale_s, "visible": p.target_stale_s}[kind]
        why = stamps.age_violation(t_s, t_now_s, max_age_s, FUTURE_TOLERANCE_S)
        age_s = t_now_s - t_s
        if why == "stale":
            raise InputRejected(f"{kind}_stale", f"{kind} stamped {age_s:.3f} s ago (limit {max_age_s} s)")
        if why == "future":
            raise InputRejected(f"{kind}_future",
                                f"{kind} stamped {-age_s:.3f} s in the future: clocks differ?")

    def update_vehicle(self, state: VehicleState) -> None:
        if not all_finite(state.t_s, state.p_W_m, state.v_W_mps, state.q_WB_xyzw, state.yaw_rad):
            raise InputRejected("odom_nonfinite", "odometry has NaN/inf")
        if self._odom and state.t_s < self._odom[-1].t_s:
            raise InputRejected("odom_out_of_order", "odometry older than the previous one")
        if self._odom and state.t_s == self._odom[-1].t_s:
            return  # a repeat (the lockstep simulator resends what it has no answer to): taken already
        prev = self._odom[-1] if self._odom else None
        if prev is not None and state.t_s - prev.t_s <= self.params.odom_timeout_s:  # else restart
            state = smooth_position(prev, state, self.params.odom_position_filter_tau_s)
        self._odom.append(state)
        while self._odom and self._odom[0].t_s < state.t_s - HISTORY_S:
            self._odom.popleft()

    def update_range(self, sample: RangeSample) -> None:
        p = self.params
        if math.isinf(sample.range_m):  # REP 117: +inf no return, -inf closer than min_range
            raise InputRejected(*RANGE_INF[sample.range_m > 0.0])
        if not all_finite(sample.t_s, sample.range_m):
            raise InputRejected("range_nan", "range is NaN")
        if not p.range_min_m <= sample.range_m <= p.range_max_m:
            raise InputRejected("range_out_of_limits",
                                f"range {sample.range_m:.3f} m outside [{p.range_min_m}, {p.range_max_m}] m")
        self.ranges.append(sample)
        keep_s = max(p.landed_hold_s, p.range_timeout_s) + 0.5
        while self.ranges and self.ranges[0].t_s < sample.t_s - keep_s:
            self.ranges.popleft()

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
        if self.params.ignore_blind_estimates and self.blind_for_s() >= BLIND_GRACE_S:
            return False
        prev = self.target
        if prev is not None and est.t_s <= prev.t_s:
            raise InputRejected("target_out_of_order", "target estimate not newer than the previous one")
        p = self.params
        p_V, v_V = self._vehicle_at(est.t_s)
        v_T = v_V + np.asarray(est.v_rel_W_mps, dtype=float)
        v_f = v_T
        a_T = np.zeros(3)
        if prev is not None and est.t_s - prev.t_s <= p.target_lost_timeout_s:
            dt = est.t_s - prev.t_s
            tau = p.target_velocity_filter_tau_s
            if tau > 0.0:
                v_f = prev.v_T_filtered_W_mps + dt / (tau + dt) * (v_T - prev.v_T_filtered_W_mps)
            if p.target_accel_feedforward and est.turn_rate_radps is not None:
                # The tracker's turn rate: a = w z x v_T (a turn; the tracker filters it already).
                w = float(est.turn_rate_radps)
                a_T = saturate_norm(np.array([-w * v_f[1], w * v_f[0], 0.0]), p.target_accel_max_mps2)
            elif p.target_accel_feedforward:
                # No turn rate given: differentiate the filtered velocity.
                a_new = (v_f - prev.v_T_filtered_W_mps) / dt
                a_new[2] = 0.0
                tau_a = p.target_accel_filter_tau_s
                a_T = prev.a_T_W_mps2 + dt / (tau_a + dt) * (a_new - prev.a_T_W_mps2)
                a_T = saturate_norm(a_T, p.target_accel_max_mps2)
        self.target = TargetTrack(est.t_s, p_V + np.asarray(est.p_rel_W_m, dtype=float), v_T, a_T,
                                  p.target_prediction_accel_horizon_s, v_f)
        return True

    def update_visibility(self, t_s: float, visible: bool) -> None:
        if visible:
            self._blind_since_t_s = None
        elif self._blind_since_t_s is None:
            self._blind_since_t_s = float(t_s)
        self._visible_flag = (float(t_s), bool(visible))

    def blind_for_s(self) -> float:
        """How long /landing_target/visible has said false (0 when it says true or never came)."""
        if self._blind_since_t_s is None or self._visible_flag is None:
            return 0.0
        return self._visible_flag[0] - self._blind_since_t_s

    # ---------------------------------------------------------------- queries
    @property
    def newest_vehicle_t_s(self) -> float | None:
        """Stamp of the newest odometry (None before the first)."""
        return self._odom[-1].t_s if self._odom else None

    def newest_stamps(self) -> dict[str, float | None]:
        """Stamp of the newest accepted odometry, range, GPS fix and target estimate (None: none yet),
        keyed as :meth:`check_age` is."""
        newest = {"odom": self._odom, "range": self.ranges, "gps": self._gps}
        out = {kind: items[-1].t_s if items else None for kind, items in newest.items()}
        out["target"] = self.target.t_s if self.target is not None else None
        return out

    def fresh_vehicle(self, t_s: float) -> VehicleState | None:
        """The last odometry, or None if it is more than odom_timeout_s old at ``t_s``."""
        if not self._odom or t_s - self._odom[-1].t_s > self.params.odom_timeout_s:
            return None
        return self._odom[-1]

    def predicted_vehicle(self, t_s: float) -> VehicleState | None:
        """:meth:`fresh_vehicle` with its horizontal state predicted to ``t_s`` (see
        :func:`predict_horizontal`), for at most vehicle_prediction_max_s; None when not fresh."""
        vehicle = self.fresh_vehicle(t_s)
        if vehicle is None:
            return None
        return predict_horizontal(vehicle, t_s, self.params.vehicle_prediction_max_s)

    def _vehicle_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Vehicle position and velocity at ``t_s``, interpolated in the odometry history; after
        the newest odometry, its horizontal state predicted as the planner step predicts it
        (:func:`predict_horizontal`), so an image newer than the odometry (a 20 ms late, 40 Hz
        companion estimate) puts the target where the step's predicted vehicle sees it."""
        newest = self._odom[-1]
        if t_s > newest.t_s and self.params.vehicle_prediction_max_s > 0.0:
            ahead = predict_horizontal(newest, t_s, self.params.vehicle_prediction_max_s)
            return np.asarray(ahead.p_W_m, dtype=float).copy(), np.asarray(ahead.v_W_mps, dtype=float).copy()
        times = np.array([s.t_s for s in self._odom])
        ps = np.array([s.p_W_m for s in self._odom])
        vs = np.array([s.v_W_mps for s in self._odom])
        p = np.array([np.interp(t_s, times, ps[:, i]) for i in range(3)])
        v = np.array([np.interp(t_s, times, vs[:, i]) for i in range(3)])
        return p, v

    def target_stale(self, t_s: float) -> bool:
        """No target estimate, or none newer than target_stale_s at ``t_s``."""
        return self.target is None or t_s - self.target.t_s > self.params.target_stale_s

    def target_visible(self, t_s: float) -> bool:
        """Visible as defined in the module docstring."""
        p = self.params
        if self._visible_flag is None or self.target is None:
            return False
        flag_t, flag = self._visible_flag
        return flag and t_s - flag_t <= p.target_stale_s and not self.target_stale(t_s)

    def relative_target(self, t_s: float, vehicle: VehicleState):
        """(p_T - p_V, v_T - v_V), map axes, the target predicted to ``t_s``, v_T the filtered one
        (the decisions' relative velocity; the position loop feeds v_T forward as estimated);
        (None, None) without one."""
        if self.target is None:
            return None, None
        rel = self.target.position_at(t_s) - vehicle.p_W_m
        return rel, self.target.filtered_velocity_at(t_s) - vehicle.v_W_mps

    def fresh_range_m(self, t_s: float) -> float | None:
        """The last lidar range, or None if it is more than range_timeout_s old at ``t_s``."""
        if self.ranges and t_s - self.ranges[-1].t_s <= self.params.range_timeout_s:
            return self.ranges[-1].range_m
        return None

    def height_above_target_m(self, t_s: float, vehicle: VehicleState) -> float | None:
        """Lidar range (the platform top when over the rover); the target estimate when no range."""
        rng = self.fresh_range_m(t_s)
        if rng is not None:
            window_s = self.params.height_median_window_s
            if window_s > 0.0:  # a lone outlier (a near return: dust, the gear) is outvoted
                t0 = self.ranges[-1].t_s - window_s
                rng = float(np.median([r.range_m for r in self.ranges if r.t_s >= t0]))
            return rng
        if self.target is not None and t_s - self.target.t_s <= self.params.target_lost_timeout_s:
            return float(vehicle.p_W_m[2] - self.target.p_T_W_m[2])
        return None

    def surface_z_m(self, t_s: float, vehicle: VehicleState) -> float:
        """Map z of the landing surface (target top), the floor of the descent setpoints."""
        if self.target is not None:
            return float(self.target.p_T_W_m[2])
        rng = self.fresh_range_m(t_s)
        return float(vehicle.p_W_m[2] - rng) if rng is not None else NO_FLOOR_M

    def gps_estimate(self, t_s: float):
        """(position now, velocity) of the landing area from the GPS fixes, or (None, None) if stale.

        A least-squares line through the fixes of the last GPS_VELOCITY_WINDOW_S (at least 3;
        fewer: the last fix, velocity zero), extrapolated to ``t_s``.
        """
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
