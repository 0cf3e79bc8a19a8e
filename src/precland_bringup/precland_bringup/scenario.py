"""A landing scenario: what varies between landings, as ROS parameter overrides of config/*.yaml.

The in-process closed loop (precland_bringup.closed_loop, the campaign) and the
start script (precland_bringup.landing_run, every node in its own process) fly
the same :class:`LandingScenario`: its :meth:`~LandingScenario.overrides` are
plain ROS parameters (``-p name:=value``) on top of each node's
config/<node>.yaml, and each package's own builder turns them into its core
objects, so a campaign measures what `ros2 run` flies.

A scenario's ``profile`` ('ideal' or 'reality') is one of rover_sim's
config/profiles/<profile>.yaml files (what a user passes as a second
``--params-file``); its values go under the scenario's rover_sim overrides
only: the tracker, planner and controller never see them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from precland_common.core.params import load_params_file
from precland_common.core.validation import ParameterError, require_in_range

VEHICLE_PATHS = ("dob", "fcu_normalized", "fcu_climb_rate")  # LandingScenario.vehicle_path
NODES = ("rover_sim", "ir_beacon_tracker", "landing_planner", "dob_controller")
PROFILES = ("ideal", "reality")  # rover_sim's config/profiles/<name>.yaml
# The start request goes out at this sim time: every sensor has reported by then (the rover
# GPS runs at 5 Hz), and the vehicle hovers where the scenario put it.
START_LANDING_AT_S = 1.0
# LandingScenario.noise_scale multiplies these standard deviations of rover_sim (after the profile:
# the reality profile's companion-estimate errors are the noise the planner and tracker see).
# Noise only: biases, drifts and calibration spreads stay what the files say.
NOISE_PARAMS = ("estimate.horizontal_noise_std_m", "estimate.vertical_noise_std_m",
                "estimate.velocity_noise_std_mps", "estimate.attitude_noise_std_deg",
                "companion_estimate.velocity_error_std_mps",
                "companion_estimate.vertical_velocity_error_std_mps",
                "companion_estimate.attitude_error_std_deg",
                "imu.accel_noise_std_mps2", "imu.gyro_noise_std_radps",
                "lidar.noise_std_m", "lidar.short_range_noise_std_m",
                "camera.noise_std_dn", "rover_gps.noise_std_m")
# LandingScenario.state_latency_s sets these: the EKF output, the IMU and the lidar reach the
# companion over one MAVLink link (config/profiles/reality.yaml), so they are equally late.
STATE_LATENCY_PARAMS = ("companion_estimate.latency_s", "imu.latency_s", "lidar.latency_s")
# The scenario range of issue 17 (what the campaign and the start script accept).
ROVER_SPEED_MAX_MPS = 12.0
GUST_PEAK_MAX_MPS = 12.0
LATENCY_MAX_S = 0.2
NOISE_SCALE_RANGE = (0.0, 4.0)


# Issue 17's conditions: LandingScenario field -> the option that sets it (start script, campaign).
CONDITION_OPTIONS = {"gust_peak_mps": "--gust-peak", "gust_rate_per_s": "--gust-rate",
                     "camera_latency_s": "--camera-latency", "state_latency_s": "--state-latency"}


def add_condition_arguments(parser, prefix: str = "") -> None:
    """The CONDITION_OPTIONS options; each one's value lands in the LandingScenario field it names."""
    helps = {"gust_peak_mps": ("MPS", "peak of the (1 - cos) gusts, m/s (default: config/rover_sim.yaml)"),
             "gust_rate_per_s": ("PER_S", "gusts per second, Poisson (default: config/rover_sim.yaml)"),
             "camera_latency_s": ("S", "camera exposure-to-delivery latency, s (default: the profile's)"),
             "state_latency_s": ("S", "latency of the EKF output, IMU and lidar at the companion, s "
                                      "(default: the profile's)")}
    for field_name, option in CONDITION_OPTIONS.items():
        metavar, text = helps[field_name]
        parser.add_argument(option, dest=field_name, type=float, default=None, metavar=metavar,
                            help=prefix + text)


def conditions_from_args(args) -> dict:
    """The LandingScenario fields add_condition_arguments' options set."""
    return {name: getattr(args, name) for name in CONDITION_OPTIONS}


def workspace_config_dir() -> Path | None:
    """config/ of the source checkout this module runs from (built or not), else None."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "config" / "rover_sim.yaml").is_file() and (parent / "src").is_dir():
            return parent / "config"
    return None


def params_file(node: str, profile: str | None = None) -> Path:
    """config/<node>.yaml (or rover_sim's config/profiles/<profile>.yaml): the checkout's, else the
    one the node's package installs (share/<node>/config)."""
    name = f"{node}.yaml" if profile is None else f"profiles/{profile}.yaml"
    base = workspace_config_dir()
    if base is not None:
        return base / name
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory(node)) / "config" / name


def load_overlay(path: Path) -> dict:
    """{node: {name: value}} of a ROS 2 parameter file keyed by node (`/**/<node>:`) on top of
    config/*.yaml, e.g. the overlay `tune` writes; nodes it does not name keep their config."""
    import yaml

    out = {}
    for node in NODES:
        try:
            out[node] = load_params_file(path, node)
        except KeyError:
            continue
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: not a YAML parameter file: {exc}") from None
    if not out:
        raise ValueError(f"{path}: no '/**/<node>: ros__parameters:' section for any of {list(NODES)}")
    return out


@dataclass(frozen=True)
class LandingScenario:
    """Everything that varies between landings; the rest comes from config/*.yaml."""

    rover_speed_mps: float = 2.0
    straight_only: bool = False  # False: straight legs joined by turns (Section IV-B-2)
    wind: bool = True
    wind_mean_mps: float = 2.0
    wind_direction_deg: float = 45.0
    noise_scale: float = 1.0  # multiplies every sensor noise of NOISE_PARAMS (the profile's too)
    seed: int = 1
    initial_x_m: float = -6.0  # vehicle start, map; hovering at initial_z_m
    initial_y_m: float = 0.0
    initial_z_m: float = 3.0  # as the paper's flights: airborne when the landing is triggered
    planner_mode: str = "improved"  # 'paper' or 'improved'
    controller: str = "dob"  # 'dob' or 'pid'
    time_limit_s: float = 90.0  # sim time after which the run is a failure
    start_landing_at_s: float = START_LANDING_AT_S  # sim time of the start_landing request
    beacon_visible: bool = True  # False: the camera never sees the beacon
    occlusion_s: tuple = ()  # (start, duration): sim time window in which the beacon is hidden
    # The simulator's sensor profile, one of PROFILES: 'reality' (issue 13; the main job's and the
    # campaign's default) or 'ideal' (every sensor as the paper's simulation had it, for comparison).
    profile: str = "reality"
    # Who makes the torques (issue 15): 'dob' (the DOB controller's u1..u4, the paper's vehicle),
    # 'fcu_normalized' / 'fcu_climb_rate' (a stock FCU's attitude loop on the bridge's setpoints;
    # precland_bringup.fcu_attitude). In-process loop only: the start script flies 'dob'.
    vehicle_path: str = "dob"
    # Issue 17's harder conditions; None keeps config/rover_sim.yaml and the profile. Gusts: the
    # discrete (1 - cos) gusts of rover_sim's wind model (core/disturbances.py WindParams) with this
    # peak (m/s) and Poisson rate (1/s), on top of the mean wind and turbulence.
    gust_peak_mps: float | None = None
    gust_rate_per_s: float | None = None
    camera_latency_s: float | None = None  # exposure to delivery, the mean (camera.latency_s)
    state_latency_s: float | None = None  # the companion's EKF output, IMU, lidar (STATE_LATENCY_PARAMS)
    extra: dict = field(default_factory=dict)  # {node: {param: value}} for anything else

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise ParameterError("profile", f"must be one of {list(PROFILES)}, got {self.profile!r}")
        if self.vehicle_path not in VEHICLE_PATHS:
            raise ParameterError("vehicle_path",
                                 f"must be one of {list(VEHICLE_PATHS)}, got {self.vehicle_path!r}")
        require_in_range("rover_speed_mps", self.rover_speed_mps, 0.0, ROVER_SPEED_MAX_MPS)
        require_in_range("noise_scale", self.noise_scale, *NOISE_SCALE_RANGE)
        for name, high in (("gust_peak_mps", GUST_PEAK_MAX_MPS), ("gust_rate_per_s", 10.0),
                           ("camera_latency_s", LATENCY_MAX_S), ("state_latency_s", LATENCY_MAX_S)):
            if getattr(self, name) is not None:
                require_in_range(name, getattr(self, name), 0.0, high)
        if not self.wind and (self.gust_peak_mps is not None or self.gust_rate_per_s is not None):
            # the gusts are part of the wind model: refused rather than silently not flown
            raise ParameterError("gust_peak_mps" if self.gust_peak_mps is not None else "gust_rate_per_s",
                                 "gusts need the wind (wind is off)")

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
        profile = load_params_file(params_file("rover_sim", self.profile), "rover_sim")
        sim.update(profile)
        if self.noise_scale != 1.0:
            base = {**load_params_file(params_file("rover_sim"), "rover_sim"), **profile}
            for name in NOISE_PARAMS:
                if name in base:
                    sim[name] = float(base[name]) * self.noise_scale
        if self.gust_peak_mps is not None:
            sim["wind.gust_peak_mps"] = float(self.gust_peak_mps)
        if self.gust_rate_per_s is not None:
            sim["wind.gust_rate_per_s"] = float(self.gust_rate_per_s)
        if self.camera_latency_s is not None:
            sim["camera.latency_s"] = float(self.camera_latency_s)
        if self.state_latency_s is not None:
            for name in STATE_LATENCY_PARAMS:
                sim[name] = float(self.state_latency_s)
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
