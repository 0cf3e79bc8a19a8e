"""What the vehicle does in each phase: its entry action and its setpoint, one class per phase.

``phases`` says WHEN the procedure moves on (a pure transition table); this module
says WHAT each phase does, in one place per phase:

* ``enter``: the state that starts when the phase is (re-)entered (hold point, altitude
  setpoint, a new paper staircase, detector resets);
* ``setpoint``: one step of output, built as aim point (+ velocity and acceleration
  feedforward) -> altitude setpoint -> yaw setpoint -> horizontal position control, or a
  fixed output on the ground (IDLE standing on a surface, LANDED, DONE).

The mutable state these share across steps is one :class:`MissionState`. Conventions:
map frame ENU (``_W``), z up, times in seconds on the node clock.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from landing_planner.core.control import horizontal_command, step_yaw
from landing_planner.core.detectors import Detectors
from landing_planner.core.inputs import NO_FLOOR_M, PlannerInputs
from landing_planner.core.params import PlannerParams
from landing_planner.core.phases import Phase
from landing_planner.core.schedule import PaperSchedule, descent_rate_mps, ramp_down
from landing_planner.core.types import Setpoint, VehicleState


@dataclass
class MissionState:
    """The mutable mission and setpoint state of one landing (a new one on ``reset()``)."""

    phase_t_s: float | None = None  # when the current phase was entered
    z_sp_m: float | None = None  # altitude setpoint (map z); None until the first step
    yaw_sp_rad: float | None = None
    hold_W_m: np.ndarray | None = None  # aim point when not tracking the target or the GPS position
    approach_z_m: float | None = None  # z_sp|0 of eq. (27): the altitude of the vision approach
    paper: PaperSchedule | None = None  # the eq. (26)-(27) staircase of the current descent
    touchdown_z_m: float | None = None  # vehicle z when touchdown was detected
    integral_W_mps2: np.ndarray = field(default_factory=lambda: np.zeros(2))  # velocity-loop integral
    on_gear: bool = False  # this final approach has seen the range of ground contact (latched)

    def hold_here(self, t_s: float, vehicle: VehicleState) -> None:
        """First step: hold where we are."""
        p_V = vehicle.p_W_m
        self.z_sp_m, self.yaw_sp_rad = float(p_V[2]), vehicle.yaw_rad
        self.hold_W_m = p_V.copy()
        self.phase_t_s = t_s


@dataclass(frozen=True)
class Observation:
    """What one planner step evaluated at ``t_s`` (inputs do not change within a step)."""

    t_s: float
    vehicle: VehicleState  # the fresh odometry
    visible: bool
    rel_W_m: np.ndarray | None  # target - vehicle, target predicted to t_s; None without a target
    v_rel_W_mps: np.ndarray | None  # with the filtered target velocity (inputs.relative_target)
    miss_m: float  # horizontal miss predicted at touchdown (inf without a target)
    height_m: float | None  # above the target: lidar range, else the target estimate
    range_m: float | None  # fresh lidar range


def _no_feedforward() -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), np.zeros(3)


class PhaseBehaviour:
    """Default behaviour: no entry action; hold ``hold_W_m`` at the current altitude setpoint."""

    phase: Phase

    def enter(self, previous: Phase, vehicle: VehicleState, m: MissionState, d: Detectors,
              p: PlannerParams) -> None:
        """Called on every transition into this phase (also a re-entry: a new search attempt)."""

    def setpoint(self, obs: Observation, m: MissionState, d: Detectors, inputs: PlannerInputs,
                 p: PlannerParams) -> Setpoint:
        aim, v_ff, a_ff = self.aim(obs, m, inputs, p)
        alpha = self.update_altitude(obs, aim, m, d, inputs, p)
        self.update_yaw(obs, m, inputs, p)
        cmd = horizontal_command(aim, v_ff, obs.vehicle.p_W_m, obs.vehicle.v_W_mps, m.yaw_sp_rad, p,
                                 m.integral_W_mps2, a_ff_W_mps2=a_ff)
        m.integral_W_mps2 = cmd.integral_W_mps2
        return Setpoint(obs.t_s, float(m.z_sp_m), cmd.roll_rad, cmd.pitch_rad, m.yaw_sp_rad,
                        np.asarray(aim, dtype=float)[:2].copy(), alpha)

    def aim(self, obs: Observation, m: MissionState, inputs: PlannerInputs, p: PlannerParams):
        """(aim point, velocity feedforward, acceleration feedforward), map frame."""
        return (m.hold_W_m, *_no_feedforward())

    def update_altitude(self, obs: Observation, aim, m: MissionState, d: Detectors, inputs: PlannerInputs,
                        p: PlannerParams) -> float:
        """Move ``m.z_sp_m``; returns the approach angle alpha for plots (0 but in paper DESCEND)."""
        return 0.0

    def update_yaw(self, obs: Observation, m: MissionState, inputs: PlannerInputs, p: PlannerParams) -> None:
        """Move ``m.yaw_sp_rad``; by default it is held."""


class _TracksTarget(PhaseBehaviour):
    """Aim at the (predicted) target with its velocity and acceleration fed forward; turn to its heading."""

    def aim(self, obs, m, inputs, p):
        if obs.rel_W_m is None:
            return super().aim(obs, m, inputs, p)
        aim = obs.vehicle.p_W_m + obs.rel_W_m
        v_ff, a_ff = _no_feedforward()
        if p.target_velocity_feedforward:
            v_ff = inputs.target.velocity_at(obs.t_s)
            a_ff = inputs.target.a_T_W_mps2
        return aim, v_ff, a_ff

    def update_yaw(self, obs, m, inputs, p):
        if obs.rel_W_m is not None:
            _turn_to_heading(m, inputs.target.v_T_filtered_W_mps, p)


def _turn_to_heading(m: MissionState, v_W_mps, p: PlannerParams) -> None:
    """yaw_mode 'target_heading': turn (rate-limited) to the target's course plus the offset."""
    if p.yaw_mode == "target_heading" and v_W_mps is not None \
            and math.hypot(v_W_mps[0], v_W_mps[1]) >= p.heading_min_speed_mps:
        goal_rad = math.atan2(v_W_mps[1], v_W_mps[0]) + math.radians(p.heading_yaw_offset_deg)
        m.yaw_sp_rad = step_yaw(m.yaw_sp_rad, goal_rad, p.dt_s, p)


class _TracksGps(PhaseBehaviour):
    """Aim at the GPS position (its fitted velocity fed forward); hold when the GPS is stale.
    With yaw_mode 'target_heading' it turns to the GPS course, so the camera looks along it
    by the time the beacon comes into view."""

    def update_yaw(self, obs, m, inputs, p):
        _turn_to_heading(m, inputs.gps_estimate(obs.t_s)[1], p)

    def aim(self, obs, m, inputs, p):
        gps_pos, gps_vel = inputs.gps_estimate(obs.t_s)
        if gps_pos is None:
            return super().aim(obs, m, inputs, p)
        return gps_pos, (gps_vel if p.target_velocity_feedforward else np.zeros(3)), np.zeros(3)


class _OnGround(PhaseBehaviour):
    """Touched down: level, pushed down landed_push_down_m below the touchdown z (motors idle)."""

    def setpoint(self, obs, m, d, inputs, p):
        return Setpoint(obs.t_s, m.touchdown_z_m - p.landed_push_down_m, 0.0, 0.0, m.yaw_sp_rad,
                        m.hold_W_m[:2].copy())


class Idle(PhaseBehaviour):
    """Active, not landing: hold; on a surface, motors idle."""

    phase = Phase.IDLE

    def setpoint(self, obs, m, d, inputs, p):
        # Standing on a surface, no landing asked for: motors idle (as after touchdown). On the
        # median height of a fresh lidar (height_median_window_s), not the last range, and not
        # while moving vertically: one near return in a hover (dust, the gear; the reality
        # profile's outliers) idled the motors for a step (the main job: a 1 m drop of the
        # altitude setpoint at 3 m up, in IDLE).
        if (obs.range_m is not None and obs.height_m is not None and obs.height_m <= p.landed_range_max_m
                and abs(float(obs.vehicle.v_W_mps[2])) <= p.landed_vz_max_mps):
            z_now = float(obs.vehicle.p_W_m[2])
            return Setpoint(obs.t_s, z_now - p.landed_push_down_m, 0.0, 0.0, m.yaw_sp_rad,
                            obs.vehicle.p_W_m[:2].copy())
        return super().setpoint(obs, m, d, inputs, p)


class Start(PhaseBehaviour):
    """Step 1: hold here; from near the ground climb vertically first."""

    phase = Phase.START

    def enter(self, previous, vehicle, m, d, p):
        m.z_sp_m, m.yaw_sp_rad = float(vehicle.p_W_m[2]), vehicle.yaw_rad
        m.hold_W_m = vehicle.p_W_m.copy()
        d.lost.reset()
        d.close.reset()
        m.integral_W_mps2 = np.zeros(2)

    def update_altitude(self, obs, aim, m, d, inputs, p):
        # Take-off: straight up to takeoff_height_m (+0.5 m) before anything horizontal.
        z_now = float(obs.vehicle.p_W_m[2])
        surface_z = z_now - obs.range_m if obs.range_m is not None else z_now
        m.z_sp_m = max(m.z_sp_m, surface_z + p.takeoff_height_m + 0.5)
        return 0.0


class GpsApproach(_TracksGps):
    """Step 2: fly to the GPS position at the start altitude."""

    phase = Phase.GPS_APPROACH


class VisionApproach(_TracksTarget):
    """Step 3: track the target horizontally, hold the altitude."""

    phase = Phase.VISION_APPROACH

    def enter(self, previous, vehicle, m, d, p):
        if previous is not Phase.DESCEND or m.approach_z_m is None:
            m.approach_z_m = m.z_sp_m  # z_sp|0 of eq. (27)
        if p.schedule_mode == "paper":
            m.z_sp_m = m.approach_z_m  # Fig. 13a: back to the approach altitude


def _blind_stop(obs: Observation, inputs: PlannerInputs, p: PlannerParams) -> bool:
    """descent_blind_stop_s > 0, at least descent_blind_stop_min_height_m above the target (height
    unknown counts as high), the target not visible, and either the visibility flag has said
    false for descent_blind_stop_s or no estimate is fresh (then at once)."""
    if p.descent_blind_stop_s <= 0.0 or obs.visible:
        return False
    if obs.height_m is not None and obs.height_m < p.descent_blind_stop_min_height_m:
        return False
    return inputs.target_stale(obs.t_s) or inputs.blind_for_s() >= p.descent_blind_stop_s


class Descend(_TracksTarget):
    """Steps 4-5: track the target and lower the altitude setpoint while it is visible."""

    phase = Phase.DESCEND

    def enter(self, previous, vehicle, m, d, p):
        m.paper = PaperSchedule.start(m.approach_z_m if p.schedule_mode == "paper" else m.z_sp_m)
        d.landed.reset()
        d.turn_hold.reset()

    def update_altitude(self, obs, aim, m, d, inputs, p):
        z_now = float(obs.vehicle.p_W_m[2])
        if p.schedule_mode == "improved" and _blind_stop(obs, inputs, p):
            # Stop where the vehicle is, not where the ramp had got to (up to setpoint_lead_max_m
            # lower): a tilt that put the beacon out of view must not carry the vehicle on down
            # blind; levelled, the camera sees it again.
            m.z_sp_m = max(m.z_sp_m, z_now)
            return 0.0
        if not obs.visible:
            return 0.0  # a stale target holds the altitude
        floor = inputs.surface_z_m(obs.t_s, obs.vehicle)
        if p.schedule_mode == "paper":
            distance = float(np.linalg.norm(obs.rel_W_m[:2]))
            m.z_sp_m = m.paper.update(z_now, distance, d.close.close, floor, p)
            return m.paper.approach_angle_rad
        if d.turn_hold.update(inputs.target, obs.height_m):
            m.z_sp_m = max(m.z_sp_m, z_now)  # stop here (not where the ramp had got to)
        else:
            m.z_sp_m = ramp_down(m.z_sp_m, descent_rate_mps(obs.miss_m, p), z_now, floor, p)
        return 0.0


class FinalApproach(_TracksTarget):
    """Step 6: committed, descend at final_descent_rate_mps on the prediction (the camera is blind)."""

    phase = Phase.FINAL_APPROACH

    def enter(self, previous, vehicle, m, d, p):
        m.z_sp_m = min(m.z_sp_m, float(vehicle.p_W_m[2]))
        m.on_gear = False

    def update_altitude(self, obs, aim, m, d, inputs, p):
        m.z_sp_m = ramp_down(m.z_sp_m, p.final_descent_rate_mps, float(obs.vehicle.p_W_m[2]), NO_FLOOR_M, p)
        return 0.0

    def setpoint(self, obs, m, d, inputs, p):
        sp = super().setpoint(obs, m, d, inputs, p)
        contact_m = p.ground_contact_range_m
        # The median of height_median_window_s (obs.height_m while the lidar is fresh): one near
        # return (dust) must not latch a blind, level descent.
        if contact_m > 0.0 and obs.range_m is not None and obs.height_m <= contact_m:
            m.on_gear = True
        if m.on_gear:
            # On the gear (or about to be) on a platform that drives, turns and rocks: the
            # horizontal loop would keep tilting to follow the target while the feet cannot
            # move, and its integrator winds up (20 deg setpoints tipped a vehicle over at rest;
            # PX4's position controller drops its corrections and integrators on ground contact).
            # The descent goes on, so the landed detector's hold can complete. Latched until the
            # phase ends: the raw range's noise (2 cm and more) crosses the threshold back and
            # forth while the gear settles, and an unlatched test switched the setpoint between
            # level and the loop's 20-27 deg every few steps (a landing's largest setpoint steps).
            m.integral_W_mps2 = np.zeros_like(m.integral_W_mps2)
            sp = dataclasses.replace(sp, roll_rad=0.0, pitch_rad=0.0)
        return sp


class Search(_TracksGps):
    """Step 7: climb to the search altitude over the GPS position (else where the search began)."""

    phase = Phase.SEARCH

    def enter(self, previous, vehicle, m, d, p):
        m.hold_W_m = vehicle.p_W_m.copy()
        d.close.reset()
        d.landed.reset()

    def update_altitude(self, obs, aim, m, d, inputs, p):
        m.z_sp_m = p.search_altitude_m
        return 0.0


class Fallback(PhaseBehaviour):
    """Step 8: land here (or at the alternative point), descending once within fallback_radius_m."""

    phase = Phase.FALLBACK

    def enter(self, previous, vehicle, m, d, p):
        z_now = float(vehicle.p_W_m[2])
        m.hold_W_m = vehicle.p_W_m.copy()
        d.close.reset()
        m.z_sp_m = z_now
        if p.fallback_mode == "alternative":
            m.hold_W_m = np.array([p.fallback_x_m, p.fallback_y_m, z_now])
        d.landed.reset()

    def update_altitude(self, obs, aim, m, d, inputs, p):
        p_V = obs.vehicle.p_W_m
        if float(np.linalg.norm(aim[:2] - p_V[:2])) <= p.fallback_radius_m:
            m.z_sp_m = ramp_down(m.z_sp_m, p.fallback_descent_rate_mps, float(p_V[2]), NO_FLOOR_M, p)
        return 0.0


class Landed(_OnGround):
    """Step 9: touched down; remember where."""

    phase = Phase.LANDED

    def enter(self, previous, vehicle, m, d, p):
        m.touchdown_z_m = float(vehicle.p_W_m[2])
        m.hold_W_m = vehicle.p_W_m.copy()


class Done(_OnGround):
    """Step 10: finished, still on the ground."""

    phase = Phase.DONE


class Aborted(PhaseBehaviour):
    """Abort: climb to (at least) the search altitude and hold here."""

    phase = Phase.ABORTED

    def enter(self, previous, vehicle, m, d, p):
        m.hold_W_m = vehicle.p_W_m.copy()
        d.close.reset()
        m.z_sp_m = max(float(vehicle.p_W_m[2]), p.search_altitude_m)
        d.landed.reset()


BEHAVIOURS: dict[Phase, PhaseBehaviour] = {
    b.phase: b
    for b in (Idle(), Start(), GpsApproach(), VisionApproach(), Descend(), FinalApproach(), Search(),
              Fallback(), Landed(), Done(), Aborted())
}
assert set(BEHAVIOURS) == set(Phase), "every phase needs a behaviour"
