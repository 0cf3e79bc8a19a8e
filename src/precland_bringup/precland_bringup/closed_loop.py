"""One landing in one process: the simulator, tracker, planner and controller cores.

The campaign (precland_bringup.campaign) flies hundreds of landings this way;
the start script (precland_bringup.landing_run) flies the same scenario with
every node in its own process. Both take their parameters from the same
config/*.yaml files plus the same per-scenario overrides
(:meth:`LandingScenario.overrides`, flat ROS parameter names), and each
package's own builder turns them into its core objects, so a campaign measures
what `ros2 run` flies. The tracker gets the simulator's camera model, as the
node gets it from the simulator's CameraInfo.

Order per 400 Hz step k, as the lockstep simulator orders the nodes: the
camera frame due at k goes to the tracker (its estimate and visibility to
the planner), the planner steps on every 100 Hz tick, then the state
estimate of step k reaches the controller, whose wrench the simulator
applies for [t_k, t_k + dt).

The controller gets /quad/odom (400 Hz, next to the flight controller's
estimator); the tracker and the planner get /quad/odom_companion (the same
estimate as a companion computer receives it: MAVLink rate, latency and EKF
errors), as the start script remaps their /quad/odom. By default the two are
the same stream. The tracker also gets /quad/imu (its motion input between
frames; the reality profile delivers it as the companion does, at the bridge's
100 Hz and late), before the odometry of the same step, as its node subscribes.

``LandingScenario.vehicle_path`` other than 'dob' puts a stock flight controller between the
controller and the motors (precland_bringup.fcu_attitude): it gets the planner's setpoint and
the controller's wrench as the bridge would send them, and the estimate and IMU of step k, and
its wrench is applied instead.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from dob_controller.core.types import state_from_vehicle
from dob_controller.settings import build_supervisor
from ir_beacon_tracker.core.history import ImuSample as TrackerImu
from ir_beacon_tracker.core.history import RangeSample as TrackerRange
from ir_beacon_tracker.core.tracker import BeaconTracker, CameraFrame
from ir_beacon_tracker.parameters import build as build_tracker
from landing_planner.core.params import PlannerParams
from landing_planner.core.params import make_params as build_planner_params
from landing_planner.core.phases import Phase
from landing_planner.core.planner import LandingPlanner
from landing_planner.core.types import GpsFix, InputRejected, RangeSample, TargetEstimate
from precland_common.core.state import VehicleState
from rover_sim.core.sim import SimParams, Simulation
from rover_sim.params import build as build_sim

from precland_bringup.fcu_attitude import FcuPathParams, FcuVehiclePath, vertical_accel_W
from precland_bringup.quality import command_effort, tilt_from_quat
from precland_bringup.scenario import LandingScenario

END_PHASES = (Phase.DONE, Phase.ABORTED)
TURNING_RADPS = 0.05  # rover yaw rate above which a touchdown counts as "in a turn" (evaluation only)


@dataclass
class LandingOutcome:
    success: bool
    planar_error_m: float | None
    x_error_m: float | None
    y_error_m: float | None
    time_to_land_s: float | None  # from the first descent phase to touchdown
    touchdown_surface: str | None
    crashed: bool
    final_phase: str
    t_end_s: float
    wall_time_s: float
    reason: str = ""
    phases: list = field(default_factory=list)  # (t_s, phase, attempt, reason)
    rover_turning_at_touchdown: bool | None = None  # |yaw rate| > TURNING_RADPS at the first contact
    # How hard it came down: |vertical speed| relative to the surface at the first contact (the
    # gear's load; a bounce's later contacts are slower), and the contacts up to the run's end.
    touchdown_speed_mps: float | None = None
    contacts: int = 0
    # Command quality from start_landing to the scored touchdown (or the run's end):
    # precland_bringup.quality.command_effort, keys quality.EFFORT_KEYS.
    effort: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def build_simulation(scn: LandingScenario) -> Simulation:
    values = scn.node_values("rover_sim")
    return Simulation(build_sim(SimParams(), values))


class InProcessLanding:
    """The four cores wired as the nodes wire them; ``run()`` flies one landing."""

    def __init__(self, scn: LandingScenario):
        self.scn = scn
        self.sim = build_simulation(scn)
        detector, mount, tracker_params, _ = build_tracker(scn.node_values("ir_beacon_tracker"))
        # wait_for_imu: as the node in lockstep (landing_run), a frame waits for the IMU samples it
        # integrates; with a delayed /quad/imu the answer comes that much later.
        self.tracker = BeaconTracker(tracker_params, detector, mount, wait_for_imu=True)
        # What the tracker node learns from /camera/camera_info: the simulator's own camera.
        self.tracker_camera = self.sim.params.camera.pinhole()
        planner_fields = {f.name for f in dataclasses.fields(PlannerParams)}
        self.planner_params = build_planner_params(
            {k: v for k, v in scn.node_values("landing_planner").items() if k in planner_fields})
        self.planner = LandingPlanner(self.planner_params)
        self.supervisor, _ = build_supervisor(scn.node_values("dob_controller"))
        sp = self.sim.params
        self._dt_ns = sp.dt_ns
        self._planner_every = max(1, int(round(1e9 / self.planner_params.rate_hz / self._dt_ns)))
        self._setpoint = None  # (xi, t_s)
        self._lidar = (sp.lidar.min_range_m, sp.lidar.max_range_m)
        self.rejected: dict[str, int] = {}
        self._turning_at_touchdown: bool | None = None
        # From start_landing on: (t, u applied) per control step, (t, roll, pitch setpoint) per
        # planner step, (t, true tilt) per control step; command_effort reads them at the end.
        self._u_log: list = []
        self._sp_log: list = []
        self._tilt_log: list = []
        self.vehicle_path = None  # 'dob': the controller's wrench goes to the motors
        if scn.vehicle_path != "dob":
            self.vehicle_path = FcuVehiclePath(FcuPathParams(mode=scn.vehicle_path), sp.plant.vehicle,
                                               self.supervisor.controller.vehicle.hover_thrust_n)

    def _count(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def _feed(self, update, value) -> None:
        try:
            update(value)
        except InputRejected as err:
            self._count(err.reason)

    def _to_planner(self, t_s: float, results) -> None:
        """What the tracker node publishes, as the planner node receives it."""
        for res in results:
            if res.rejected is not None:
                self._count(f"tracker_{res.rejected}")
                continue
            self.planner.update_visibility(t_s, bool(res.visible))
            if res.estimate is not None:
                e = res.estimate
                self._feed(self.planner.update_target, TargetEstimate(e.t_s, e.p_rel_W_m, e.v_rel_W_mps,
                                                                               e.turn_rate_radps))

    def run(self) -> LandingOutcome:
        wall0 = time.perf_counter()
        sim, planner = self.sim, self.planner
        phases = []
        started = False
        descent_t = None
        done_t = None
        limit_k = int(round(self.scn.time_limit_s * 1e9 / self._dt_ns))
        while sim.k < limit_k:
            m = sim.sense()
            t = m.stamp_ns * 1e-9
            est = m.estimate
            if est is None:  # a state estimate with latency: nothing yet, motors idle
                sim.step(np.zeros(4))
                continue
            # Stamped with the estimate's own time, as the node publishes /quad/odom (with
            # estimate.latency_s > 0 it is older than t; stamping it t misplaced every image).
            t_est = m.estimate_stamp_ns * 1e-9
            vehicle = VehicleState(t_est, est.p_W_m, est.v_W_mps, est.q_WB_xyzw, est.w_B_radps)
            if m.imu is not None:  # /quad/imu: the tracker's motion input between frames
                _, results = self.tracker.add_imu(TrackerImu(m.imu_stamp_ns * 1e-9, m.imu.accel_B_mps2,
                                                                m.imu.q_WB_xyzw))
                self._to_planner(t, results)
            for stamp_ns, c in m.companion:  # /quad/odom_companion: the tracker's and planner's
                companion = VehicleState(stamp_ns * 1e-9, c.p_W_m, c.v_W_mps, c.q_WB_xyzw, c.w_B_radps)
                self._feed(planner.update_vehicle, companion)
                _, results = self.tracker.add_odom(companion)
                self._to_planner(t, results)
            for stamp_ns, rng in m.range_m:
                ts = stamp_ns * 1e-9
                if math.isfinite(rng):
                    self.tracker.add_range(TrackerRange(ts, rng), *self._lidar)
                self._feed(planner.update_range, RangeSample(ts, rng))
            for stamp_ns, p in m.rover_gps:
                self._feed(planner.update_gps, GpsFix(stamp_ns * 1e-9, np.asarray(p, dtype=float)))
            for stamp_ns, frame in m.camera:
                self._to_planner(t, self.tracker.submit_frame(
                    CameraFrame(stamp_ns * 1e-9, frame.image, self.tracker_camera, stamp_ns)))
            if sim.k % self._planner_every == 0:
                if not started and t >= self.scn.start_landing_at_s:  # the start script's start_landing
                    started, why = planner.request_start(t)
                    if not started:
                        raise RuntimeError(f"planner refused to start: {why}")
                result = planner.step(t)
                if result.changed:
                    phases.append((round(t, 3), result.phase.value, result.attempt, result.reason))
                    if descent_t is None and result.phase in (Phase.DESCEND, Phase.FINAL_APPROACH):
                        descent_t = t
                    if result.phase in END_PHASES and done_t is None:
                        done_t = t
                if result.setpoint is not None:
                    s = result.setpoint
                    self._setpoint = (np.array([s.z_sp_m, s.roll_rad, s.pitch_rad, s.yaw_rad]), t)
                if started and self._setpoint is not None:
                    self._sp_log.append((t, self._setpoint[0][1], self._setpoint[0][2]))
            state = state_from_vehicle(vehicle)
            sp_xi, sp_t = self._setpoint if self._setpoint is not None else (None, None)
            u = self.supervisor.step(state, t_est, sp_xi, sp_t).u  # the node: the odometry's stamp
            if self.vehicle_path is not None:  # the bridge and a stock FCU's own loops fly it
                accel_z = vertical_accel_W(m.fcu_imu.q_WB_xyzw, m.fcu_imu.accel_B_mps2)  # its own IMU
                u = self.vehicle_path.step(u, sp_xi, est.q_WB_xyzw, est.w_B_radps, est.p_W_m, est.v_W_mps,
                                           accel_z)
            if started:
                self._u_log.append((t, *u))
                self._tilt_log.append((t, *sim.truth.q_WB_xyzw))
            if sim.step(u) and self._turning_at_touchdown is None:  # first contact: was the rover turning?
                self._turning_at_touchdown = abs(sim.rover_state.yaw_rate_radps) > TURNING_RADPS
            if sim.crash is not None or done_t is not None:
                break
        return self._outcome(phases, descent_t, time.perf_counter() - wall0)

    def _outcome(self, phases, descent_t, wall_s) -> LandingOutcome:
        sim = self.sim
        td = sim.landing
        crash = sim.crash
        final = self.planner.phase.value
        success = bool(td is not None and td.surface == "platform" and not td.crashed and crash is None
                       and self.planner.phase == Phase.DONE)
        if crash is not None:
            reason = f"crash: {crash.reason}"
        elif td is None:
            reason = f"no touchdown within {self.scn.time_limit_s:.0f} s (phase {final})"
        elif td.surface != "platform":
            reason = f"touched down on the {td.surface}"
        elif final != Phase.DONE.value:
            reason = f"touched down, but the planner ended in {final}"
        else:
            reason = "landed"
        return LandingOutcome(
            success=success,
            planar_error_m=None if td is None else td.error_m,
            x_error_m=None if td is None else float(td.error_platform_m[0]),
            y_error_m=None if td is None else float(td.error_platform_m[1]),
            time_to_land_s=None if td is None or descent_t is None else td.t_s - descent_t,
            touchdown_surface=None if td is None else td.surface,
            crashed=crash is not None or bool(td is not None and td.crashed),
            final_phase=final, t_end_s=sim.t_s, wall_time_s=wall_s, reason=reason, phases=phases,
            rover_turning_at_touchdown=self._turning_at_touchdown,
            touchdown_speed_mps=abs(sim.touchdowns[0].vertical_speed_mps) if sim.touchdowns else None,
            contacts=len(sim.touchdowns), effort=self._effort(td))

    def _effort(self, td) -> dict:
        t1 = td.t_s if td is not None else math.inf  # the scored touchdown (the last one)
        u = np.array([row[1:] for row in self._u_log if row[0] <= t1]).reshape(-1, 4)
        sp = np.array([row[1:] for row in self._sp_log if row[0] <= t1]).reshape(-1, 2)
        q = np.array([row[1:] for row in self._tilt_log if row[0] <= t1]).reshape(-1, 4)
        return command_effort(u, 1e9 / self._dt_ns, sp, self.planner_params.rate_hz, tilt_from_quat(q))


def fly(scn: LandingScenario) -> LandingOutcome:
    return InProcessLanding(scn).run()
