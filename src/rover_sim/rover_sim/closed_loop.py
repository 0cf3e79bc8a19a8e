"""One landing in one process: the simulator, tracker, planner and controller cores.

The campaign (bench/campaign.py) flies hundreds of landings this way; the
start script (rover_sim.landing_run) flies the same scenario with every node
in its own process. Both take their parameters from the same config/*.yaml
files plus the same per-scenario overrides (:meth:`LandingScenario.overrides`,
flat ROS parameter names), and each package's own builder turns them into
its core objects, so a campaign measures what `ros2 run` flies.

Order per 400 Hz step k, as the lockstep simulator orders the nodes: the
camera frame due at k goes to the tracker (its estimate and visibility to
the planner), the planner steps on every 100 Hz tick, then the state
estimate of step k reaches the controller, whose wrench the simulator
applies for [t_k, t_k + dt).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from dob_controller.core.rotations import euler_from_quat
from dob_controller.core.types import state_from_pose_twist
from dob_controller.params_file import load_params_file
from dob_controller.settings import build_supervisor
from ir_beacon_tracker.core.camera import CameraModel as TrackerCamera
from ir_beacon_tracker.core.history import RangeSample as TrackerRange
from ir_beacon_tracker.core.history import VehicleSample
from ir_beacon_tracker.core.tracker import BeaconTracker, CameraFrame
from ir_beacon_tracker.parameters import build as build_tracker
from landing_planner.core.params import PlannerParams
from landing_planner.core.params import make_params as build_planner_params
from landing_planner.core.phases import Phase
from landing_planner.core.planner import LandingPlanner
from landing_planner.core.types import GpsFix, InputRejected, RangeSample, TargetEstimate, VehicleState

from rover_sim.core.sim import SimParams, Simulation
from rover_sim.params import build as build_sim

NODES = ("rover_sim", "ir_beacon_tracker", "landing_planner", "dob_controller")
END_PHASES = (Phase.DONE, Phase.ABORTED)
START_AFTER_S = 1.0  # on the ground until every sensor has reported (the rover GPS runs at 5 Hz)
TURNING_RADPS = 0.05  # rover yaw rate above which a touchdown counts as "in a turn" (evaluation only)


def config_dir() -> Path:
    """config/ of the workspace (source tree) or of the installed share folders."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "config" / "rover_sim.yaml").is_file() and (parent / "src").is_dir():
            return parent / "config"
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("rover_sim")).parent


def params_file(node: str) -> Path:
    base = config_dir()
    flat = base / f"{node}.yaml"
    return flat if flat.is_file() else base / node / "config" / f"{node}.yaml"


@dataclass(frozen=True)
class LandingScenario:
    """Everything that varies between landings; the rest comes from config/*.yaml."""

    rover_speed_mps: float = 2.0
    straight_only: bool = False  # False: straight legs joined by turns (Section IV-B-2)
    wind: bool = True
    wind_mean_mps: float = 2.0
    wind_direction_deg: float = 45.0
    noise_scale: float = 1.0  # multiplies the state-estimate and camera noise
    seed: int = 1
    initial_x_m: float = -6.0  # vehicle start, map; hovering at initial_z_m
    initial_y_m: float = 0.0
    initial_z_m: float = 3.0  # as the paper's flights: airborne when the landing is triggered
    planner_mode: str = "improved"  # 'paper' or 'improved'
    controller: str = "dob"  # 'dob' or 'pid'
    time_limit_s: float = 90.0  # sim time after which the run is a failure
    beacon_visible: bool = True  # False: the camera never sees the beacon
    occlusion_s: tuple = ()  # (start, duration): sim time window in which the beacon is hidden
    extra: dict = field(default_factory=dict)  # {node: {param: value}} for anything else

    def overrides(self) -> dict:
        """Per-node ROS parameter overrides (flat names) this scenario implies."""
        sim = {
            "seed": int(self.seed),
            "rover.speed_mps": float(self.rover_speed_mps),
            "rover.speed_variation_mps": float(min(0.1 * self.rover_speed_mps, self.rover_speed_mps)),
            "rover.straight_only": bool(self.straight_only),
            "wind.enabled": bool(self.wind),
            "wind.mean_speed_mps": float(self.wind_mean_mps),
            "wind.mean_direction_deg": float(self.wind_direction_deg),
            "initial_x_m": float(self.initial_x_m),
            "initial_y_m": float(self.initial_y_m),
            "initial_z_m": float(self.initial_z_m),
        }
        if not self.beacon_visible:
            sim["camera.beacon_enabled"] = False
        if self.occlusion_s:
            sim["camera.occlusion_start_s"] = float(self.occlusion_s[0])
            sim["camera.occlusion_duration_s"] = float(self.occlusion_s[1])
        if self.noise_scale != 1.0:
            base = load_params_file(params_file("rover_sim"), "rover_sim")
            for name in ("estimate.horizontal_noise_std_m", "estimate.vertical_noise_std_m",
                         "estimate.velocity_noise_std_mps", "estimate.attitude_noise_std_deg",
                         "camera.noise_std_dn"):
                if name in base:
                    sim[name] = float(base[name]) * self.noise_scale
        out = {
            "rover_sim": sim,
            "ir_beacon_tracker": {},
            "landing_planner": {"schedule_mode": self.planner_mode},
            "dob_controller": {"controller": self.controller},
        }
        for node, values in self.extra.items():
            out.setdefault(node, {}).update(values)
        return out

    def node_values(self, node: str) -> dict:
        values = load_params_file(params_file(node), node)
        values.update(self.overrides()[node])
        return values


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
        self.tracker = BeaconTracker(tracker_params, detector, mount)
        self.tracker_camera = TrackerCamera()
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
            yaw = float(euler_from_quat(est.q_WB_xyzw)[2])
            self._feed(planner.update_vehicle, VehicleState(t, est.p_W_m, est.v_W_mps, est.q_WB_xyzw, yaw))
            _, results = self.tracker.add_odom(
                VehicleSample(t, est.p_W_m, est.v_W_mps, est.q_WB_xyzw, est.w_B_radps))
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
                if not started and t >= START_AFTER_S:  # the start script's start_landing call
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
            state = state_from_pose_twist(est.p_W_m, est.v_W_mps, est.q_WB_xyzw, est.w_B_radps)
            sp_xi, sp_t = self._setpoint if self._setpoint is not None else (None, None)
            u = self.supervisor.step(state, t, sp_xi, sp_t).u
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
            rover_turning_at_touchdown=self._turning_at_touchdown)


def fly(scn: LandingScenario) -> LandingOutcome:
    return InProcessLanding(scn).run()
