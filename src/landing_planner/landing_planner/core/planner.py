"""The landing planner: latest inputs + the procedure of ``phases`` -> setpoints, one step at a time.

:class:`LandingPlanner` only wires the parts together:

* ``inputs`` (:class:`~landing_planner.core.inputs.PlannerInputs`): the buffered inputs, the
  target track predicted to the present, visibility (see that module for what "visible" means);
* ``detectors``: close with hysteresis, landed, platform edge, turn hold, lost, GPS arrival;
* ``phases``: the pure transition table of the procedure;
* ``behaviour``: per phase, the entry action and the setpoint, on one ``MissionState``.

One ``step(t)``: observe (vehicle, its horizontal state predicted to t, visibility, target
relative to the vehicle, predicted touchdown miss, height) -> evaluate the conditions (the
detectors update here) -> transition, running the new phase's entry action -> the phase's
setpoint, its roll/pitch moved from the last published one by ``control.smooth_tilt``
(low-pass and rate limit). Map frame ENU, times in seconds on the node clock.

The planner guards its own state: a setpoint or mission state (altitude and yaw setpoints,
hold point, velocity-loop integral, target track) that is not finite resets the mission to
a hold where the vehicle is (IDLE: the landing stops until a new start), is reported in
``StepResult.fault`` and never reaches an output. The guard only reads the normal path's
numbers: a finite step is computed bit for bit as without it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from landing_planner.core.behaviour import BEHAVIOURS, MissionState, Observation
from landing_planner.core.control import smooth_tilt
from landing_planner.core.detectors import EDGE_CONFIRM_SAMPLES, EDGE_WINDOW_S, Detectors
from landing_planner.core.inputs import (
    BLIND_GRACE_S,
    FUTURE_TOLERANCE_S,
    GPS_VELOCITY_WINDOW_S,
    HISTORY_S,
    NO_FLOOR_M,
    PlannerInputs,
)
from landing_planner.core.params import PlannerParams
from landing_planner.core.phases import (
    FLYING_PHASES,
    STARTABLE_PHASES,
    Conditions,
    Phase,
    SearchBudget,
    Transition,
    transition,
)
from landing_planner.core.schedule import touchdown_miss_m
from landing_planner.core.types import (
    GpsFix,
    RangeSample,
    Setpoint,
    TargetEstimate,
    VehicleState,
    all_finite,
)

# The module constants stay importable from here (they live with the part that uses them).
__all__ = ["BLIND_GRACE_S", "EDGE_CONFIRM_SAMPLES", "EDGE_WINDOW_S", "FUTURE_TOLERANCE_S",
           "GPS_VELOCITY_WINDOW_S", "HISTORY_S", "LandingPlanner", "StepResult"]
_NO_FLOOR_M = NO_FLOOR_M


@dataclass(frozen=True)
class StepResult:
    setpoint: Setpoint | None  # None: no output this step (see ``no_output_reason``)
    phase: Phase
    attempt: int
    reason: str  # reason of the last transition
    changed: bool  # a transition happened in this step
    no_output_reason: str = ""
    fault: str = ""  # 'setpoint_nonfinite' / 'state_nonfinite': the mission was reset to a hold


class LandingPlanner:
    """Feed inputs with ``update_*``; call ``step(t)`` at rate_hz; start/abort with ``request_*``.

    ``inputs`` is the :class:`PlannerInputs` (read-only from outside; ``inputs.target`` is the
    target track). ``phase``, ``attempt`` and ``reason`` are the procedure's state.
    """

    def __init__(self, params: PlannerParams):
        self.params = params
        self.inputs = PlannerInputs(params)
        # The last published (roll, pitch) setpoint: control.smooth_tilt moves on from it, also
        # across reset() (a hold after a fault is levelled as smoothly as any other setpoint).
        self._tilt_rp_rad: np.ndarray | None = None
        self.reset()

    def set_params(self, params: PlannerParams) -> None:
        """A run-time parameter change (the node's ``ros2 param set``): the next step uses it.

        The mission (phase, setpoints, integrator), the detectors' timers and the inputs are
        kept. rate_hz and schedule_mode must not change here (the node refuses them while
        configured): they shape the timers and the procedure.
        """
        for name in ("rate_hz", "schedule_mode"):
            if getattr(params, name) != getattr(self.params, name):
                raise ValueError(f"{name} cannot change while the planner runs")
        self.params = params
        self.inputs.params = params
        self._detectors.set_params(params)

    # ----------------------------------------------------------------- inputs
    def reset(self) -> None:
        """Back to IDLE, forgetting the mission (inputs are kept)."""
        self.phase = Phase.IDLE
        self.attempt = 0
        self.reacquired = 0  # finds that reset the search count (phases.transition)
        self.reason = "idle"
        self._mission = MissionState()
        self._detectors = Detectors(self.params)

    def check_age(self, kind: str, t_s: float, t_now_s: float) -> None:
        """Reject an input stamped too long ago (or in the future) for its use, at arrival.

        kind is 'odom', 'range', 'gps', 'target' or 'visible'; see :meth:`PlannerInputs.check_age`.
        """
        self.inputs.check_age(kind, t_s, t_now_s)

    def update_vehicle(self, state: VehicleState) -> None:
        self.inputs.update_vehicle(state)

    def update_range(self, sample: RangeSample) -> None:
        self.inputs.update_range(sample)

    def update_gps(self, fix: GpsFix) -> None:
        self.inputs.update_gps(fix)

    def update_target(self, est: TargetEstimate) -> bool:
        """Take a tracker estimate; returns False (ignored) while the tracker says not visible."""
        return self.inputs.update_target(est)

    def update_visibility(self, t_s: float, visible: bool) -> None:
        self.inputs.update_visibility(t_s, visible)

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
        vehicle = self.inputs.fresh_vehicle(t_s)
        if vehicle is None:
            return False, "refused: no fresh odometry on /quad/odom"
        self._enter(self._transition(conditions), t_s, vehicle)
        return True, message

    # ------------------------------------------------------------------- step
    def step(self, t_s: float) -> StepResult:
        p, inputs = self.params, self.inputs
        vehicle = inputs.predicted_vehicle(t_s)  # horizontally carried to t_s (inputs.predict_horizontal)
        if vehicle is None:
            return StepResult(None, self.phase, self.attempt, self.reason, False, "no fresh odometry")
        if self._mission.z_sp_m is None:  # first step: hold where we are
            self._mission.hold_here(t_s, vehicle)

        visible = inputs.target_visible(t_s)
        rel, v_rel = inputs.relative_target(t_s, vehicle)
        height = inputs.height_above_target_m(t_s, vehicle)
        miss = (touchdown_miss_m(rel, v_rel, height if height is not None else 0.0, p)
                if rel is not None else math.inf)
        obs = Observation(t_s, vehicle, visible, rel, v_rel, miss, height, inputs.fresh_range_m(t_s))

        tr = self._transition(self._conditions(obs))
        if tr.changed:
            self._enter(tr, t_s, vehicle)
        setpoint = BEHAVIOURS[self.phase].setpoint(obs, self._mission, self._detectors, inputs, p)
        fault = self._fault(setpoint)
        if fault:
            return self._hold_after_fault(t_s, vehicle, fault)
        return StepResult(self._smoothed(setpoint), self.phase, self.attempt, self.reason, tr.changed)

    def _smoothed(self, setpoint: Setpoint) -> Setpoint:
        """The setpoint with its roll/pitch moved by control.smooth_tilt from the last published one."""
        rp = smooth_tilt(self._tilt_rp_rad, (setpoint.roll_rad, setpoint.pitch_rad), self.params)
        self._tilt_rp_rad = rp
        return dataclasses.replace(setpoint, roll_rad=float(rp[0]), pitch_rad=float(rp[1]))

    # ----------------------------------------------------------------- guards
    def _fault(self, setpoint: Setpoint) -> str:
        """'state_nonfinite' / 'setpoint_nonfinite' if anything the next steps build on is not finite."""
        m, target = self._mission, self.inputs.target
        state = [m.integral_W_mps2, *(v for v in (m.z_sp_m, m.yaw_sp_rad, m.hold_W_m, m.approach_z_m,
                                                    m.touchdown_z_m) if v is not None)]
        if target is not None:
            state += [target.p_T_W_m, target.v_T_W_mps, target.a_T_W_mps2, target.v_T_filtered_W_mps]
        if not all_finite(*state):
            return "state_nonfinite"
        if not all_finite(setpoint.z_sp_m, setpoint.roll_rad, setpoint.pitch_rad, setpoint.yaw_rad,
                          setpoint.aim_W_m):
            return "setpoint_nonfinite"
        return ""

    def _hold_after_fault(self, t_s: float, vehicle: VehicleState, fault: str) -> StepResult:
        """A broken internal value: stop the landing and hold where the vehicle is (IDLE)."""
        was = self.phase.value
        self.reset()
        self.inputs.target = None  # the track may be what broke; the next estimate starts a new one
        self.reason = f"{fault.replace('_', ' ').replace('nonfinite', 'non-finite')} in {was}: holding here"
        self._mission.hold_here(t_s, vehicle)
        obs = Observation(t_s, vehicle, False, None, None, math.inf, None, self.inputs.fresh_range_m(t_s))
        setpoint = BEHAVIOURS[self.phase].setpoint(obs, self._mission, self._detectors, self.inputs,
                                                   self.params)
        if self._fault(setpoint):  # not even a hold is finite: output nothing
            return StepResult(None, self.phase, self.attempt, self.reason, True, "non-finite hold", fault)
        return StepResult(self._smoothed(setpoint), self.phase, self.attempt, self.reason, True, "", fault)

    # ---------------------------------------------------------------- helpers
    def _conditions(self, obs: Observation) -> Conditions:
        """The transition table's inputs; updates the detectors (some only in the phases that use them)."""
        p, d, phase = self.params, self._detectors, self.phase
        t_s, vehicle, range_m = obs.t_s, obs.vehicle, obs.range_m
        lost = d.lost.update(t_s, obs.visible)
        in_phase_s = t_s - self._mission.phase_t_s
        landing = phase in (Phase.DESCEND, Phase.FINAL_APPROACH, Phase.FALLBACK)
        gps_pos, _ = self.inputs.gps_estimate(t_s)
        near_gps = (phase is Phase.GPS_APPROACH and gps_pos is not None
                    and float(np.linalg.norm(gps_pos[:2] - vehicle.p_W_m[:2])) <= p.gps_arrival_radius_m)
        gps_arrived = d.gps_arrival.update(t_s, near_gps)
        ranges = self.inputs.ranges
        vertically_close = obs.height_m is not None and obs.height_m < p.final_approach_height_m
        return Conditions(
            target_visible=obs.visible,
            target_lost=lost,
            horizontally_close=d.close.update(t_s, obs.visible, obs.rel_W_m, obs.miss_m),
            vertically_close=vertically_close,
            gps_fresh=gps_pos is not None,
            search_timed_out=phase is Phase.SEARCH and in_phase_s >= p.search_timeout_s,
            # Short-circuit on purpose: the landed detector's hold runs only while landing.
            landed=landing and d.landed.update(t_s, range_m, float(vehicle.v_W_mps[2]), ranges),
            landed_settled=phase is Phase.LANDED and in_phase_s >= p.done_delay_s,
            off_platform=phase is Phase.FINAL_APPROACH and d.edge.jumped_up(t_s, range_m, ranges),
            below_takeoff_height=(phase is Phase.START and range_m is not None
                                  and range_m < p.takeoff_height_m),
            gps_arrived_blind=gps_arrived,
        )

    def _transition(self, conditions: Conditions) -> Transition:
        budget = SearchBudget(self.params.max_search_attempts, self.params.max_reacquisitions)
        return transition(self.phase, self.attempt, conditions, budget, self.reacquired)

    def _enter(self, tr: Transition, t_s: float, vehicle: VehicleState) -> None:
        """Apply a transition: the new phase's entry action (per-phase state that starts now)."""
        previous = self.phase
        self.phase, self.attempt, self.reason = tr.phase, tr.attempt, tr.reason
        self.reacquired = tr.reacquired
        self._mission.phase_t_s = t_s
        BEHAVIOURS[tr.phase].enter(previous, vehicle, self._mission, self._detectors, self.params)
