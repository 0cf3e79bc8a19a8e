"""Parameters of the landing planner: one frozen dataclass, validated on construction.

Every threshold of the procedure is a named field with its unit in the name.
Altitudes (``*_altitude_m``) are map-frame z (ENU, the frame the controller
regulates); heights (``*_height_m``) are above the surface below the vehicle
(the landing platform's top when over the rover). Defaults follow PX4/ArduPilot
where they have an equivalent (README, "Parameters").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from precland_common.core.params import Doc, ParamSpec, build_dataclass, specs
from precland_common.core.validation import (
    ParameterError,
    require_finite,
    require_in_range,
    require_non_negative,
    require_positive,
)

SCHEDULE_MODES = ("paper", "improved")
FALLBACK_MODES = ("current_position", "alternative")
YAW_MODES = ("hold", "target_heading")
MISS_MODELS = ("held", "closed_loop")  # touchdown_miss_model (schedule.touchdown_miss_m)


@dataclass(frozen=True)
class PlannerParams:
    rate_hz: float = 100.0
    schedule_mode: str = "improved"

    # Input freshness.
    odom_timeout_s: float = 0.1
    # The horizontal vehicle state is predicted from its stamp to the planner step for at most
    # this long (0 = the last odometry as it came; inputs.predict_horizontal).
    vehicle_prediction_max_s: float = 0.1
    # The odometry's horizontal position, complementary-filtered: its velocity integrated, pulled to
    # the measured position with this time constant (0 = as measured; inputs.smooth_position).
    odom_position_filter_tau_s: float = 1.0
    range_timeout_s: float = 0.2
    # Height above the target: the median of the lidar ranges of this window (0 = the last range).
    # One spurious near return must not commit the vehicle to its blind final approach.
    height_median_window_s: float = 0.05
    gps_timeout_s: float = 2.0
    target_stale_s: float = 0.3  # an estimate older than this counts as not visible
    target_lost_timeout_s: float = 1.0  # not visible this long -> target lost
    target_velocity_filter_tau_s: float = 0.2
    target_accel_feedforward: bool = True
    target_accel_filter_tau_s: float = 0.3
    target_accel_max_mps2: float = 8.0
    target_prediction_accel_horizon_s: float = 1.0
    ignore_blind_estimates: bool = False  # campaign: the tracker's dead reckoning beats ours
    range_min_m: float = 0.0
    range_max_m: float = 40.0

    # Procedure thresholds.
    horizontal_close_radius_m: float = 0.3  # the paper's 0.3 m (Section IV-C)
    horizontal_close_exit_radius_m: float = 0.6  # improved: hysteresis band
    horizontal_close_hold_s: float = 0.3  # improved: time hysteresis before descending
    horizontal_close_exit_hold_s: float = 0.0  # improved: ... and before stopping (0 = at once)
    final_approach_height_m: float = 0.35  # tuned (tune, config/tuning_final_approach.yaml; README)
    search_altitude_m: float = 4.0
    search_timeout_s: float = 10.0
    gps_arrival_radius_m: float = 3.0  # GPS approach: this close to the GPS position ...
    gps_arrival_timeout_s: float = 5.0  # ... this long without seeing the target -> search
    takeoff_height_m: float = 1.5  # START from below this height: climb vertically first
    max_search_attempts: int = 3  # searches in a row that find nothing
    max_reacquisitions: int = 10  # finds that reset that count, per landing (0 = PX4's count)
    fallback_mode: str = "current_position"
    fallback_x_m: float = 0.0
    fallback_y_m: float = 0.0
    fallback_radius_m: float = 0.5
    fallback_descent_rate_mps: float = 0.5

    # Paper mode, eq. (26)-(27): N = len(approach_angles_deg).
    approach_angles_deg: tuple = (30.0, 45.0, 60.0, 70.0, 75.0, 80.0)
    step_reached_tolerance_m: float = 0.1
    step_distance_min_m: float = 0.1  # floor of Delta d_i: eq. (26) never descends when aligned

    # Improved mode.
    descent_rate_max_mps: float = 1.2  # tuned; PX4 MPC_Z_VEL_MAX_DN is 1.5
    descent_stop_error_m: float = 0.5  # descent rate falls linearly to 0 at this miss distance
    touchdown_lookahead_max_s: float = 1.0
    touchdown_miss_model: str = "held"  # 'held' or 'closed_loop' (schedule.touchdown_miss_m)
    turn_hold_height_m: float = 1.2  # improved mode: below this height the descent waits out a turn ...
    turn_hold_accel_mps2: float = 0.3  # ... while the target's horizontal acceleration exceeds this (0 = off)
    turn_hold_max_s: float = 3.0  # ... for at most this long per descent
    turn_hold_max_target_speed_mps: float = 0.0  # ... and only for a target this slow or slower (0 = any)
    # Improved mode: the target unseen this long in DESCEND stops the descent where the vehicle is
    # (0 = off: the setpoint only holds, up to setpoint_lead_max_m below the vehicle) ...
    descent_blind_stop_s: float = 0.1
    # ... at this height above the target or higher (lower, stopping would take the vehicle to the
    # final-approach height anyway, and starting again lengthen the blind part).
    descent_blind_stop_min_height_m: float = 0.45
    final_descent_rate_mps: float = 1.2  # tuned: a short blind phase (PX4 MPC_LAND_SPEED is 0.7)
    edge_jump_m: float = 0.12  # 0 = off; the platform is 0.2 m high, the lidar noise 0.02 m
    setpoint_lead_max_m: float = 0.45  # altitude setpoint never runs further below the vehicle (tuned)

    # Horizontal position control.
    position_gain_per_s: float = 2.5  # campaign sweep, see README
    velocity_gain_per_s: float = 6.0
    velocity_integral_gain_per_s2: float = 1.0
    velocity_integral_max_mps2: float = 2.0
    velocity_integral_zone_m: float = 0.5
    approach_speed_max_mps: float = 3.0
    # The vehicle's limit (PX4 MPC_XY_VEL_MAX is 12 m/s): a rover at the scenario range's 12 m/s plus
    # approach_speed_max_mps. 8 m/s (before issue 17) could never catch a 10 m/s rover.
    horizontal_speed_max_mps: float = 15.0
    accel_max_mps2: float = 5.0
    tilt_max_deg: float = 30.0
    # Smoothing of the published roll/pitch setpoint (control.smooth_tilt): a low-pass, then a rate limit.
    tilt_filter_tau_s: float = 0.0
    tilt_rate_max_degps: float = 500.0  # 5 deg per 100 Hz step
    target_velocity_feedforward: bool = True
    # Above 4 m/s the camera's 60 deg axis turns along the target's course (issue 17): the largest
    # tilts (drag, the rover's speed changes) and relative motions are then along the track, and
    # with the 35 deg axis there a 10 m/s rover left the view (no blob) for most of each turn.
    # Slower, the tilts are small either way and the yaw is held (a turn of the vehicle in a
    # 2 m/s rover's sharp turn during the final approach cost a landing 14 cm).
    yaw_mode: str = "target_heading"
    yaw_rate_max_degps: float = 45.0
    heading_min_speed_mps: float = 4.0
    heading_yaw_offset_deg: float = 90.0

    # Landed detection (the vehicle's own sensing only).
    landed_range_max_m: float = 0.25
    landed_range_std_max_m: float = 0.04  # the lidar's own noise is ~0.02 m
    landed_vz_max_mps: float = 0.2
    landed_hold_s: float = 0.5
    landed_push_down_m: float = 1.0
    ground_contact_range_m: float = 0.1  # the simulator's lidar reads ~0 on the gear (README)
    done_delay_s: float = 1.0

    def __post_init__(self):
        angles = tuple(_as_float("approach_angles_deg", v) for v in _as_seq(self.approach_angles_deg))
        object.__setattr__(self, "approach_angles_deg", angles)
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type == "float":
                object.__setattr__(self, f.name, _as_float(f.name, value))
            elif f.type == "bool" and not isinstance(value, bool):
                raise ParameterError(f.name, f"must be true or false, got {value!r}")
            elif f.type == "str" and not isinstance(value, str):
                raise ParameterError(f.name, f"must be a string, got {value!r}")
        for name in ("max_search_attempts", "max_reacquisitions"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(name, f"must be an integer, got {value!r}")
            require_in_range(name, value, 0, 100)
        self._check_choices()
        for name in ("rate_hz", "odom_timeout_s", "range_timeout_s", "gps_timeout_s", "target_stale_s",
                     "target_lost_timeout_s", "range_max_m", "horizontal_close_radius_m",
                     "final_approach_height_m", "search_altitude_m", "search_timeout_s",
                     "gps_arrival_radius_m", "gps_arrival_timeout_s", "takeoff_height_m",
                     "fallback_radius_m", "fallback_descent_rate_mps", "step_reached_tolerance_m",
                     "step_distance_min_m",
                     "descent_rate_max_mps", "descent_stop_error_m", "final_descent_rate_mps",
                     "setpoint_lead_max_m", "position_gain_per_s", "velocity_gain_per_s",
                     "velocity_integral_max_mps2", "velocity_integral_zone_m", "target_accel_filter_tau_s",
                     "target_accel_max_mps2",
                     "approach_speed_max_mps", "horizontal_speed_max_mps", "accel_max_mps2",
                     "yaw_rate_max_degps", "landed_range_max_m", "landed_range_std_max_m",
                     "landed_vz_max_mps", "landed_hold_s", "landed_push_down_m"):
            require_positive(name, getattr(self, name))
        for name in ("range_min_m", "horizontal_close_hold_s", "horizontal_close_exit_hold_s",
                     "target_velocity_filter_tau_s",
                     "velocity_integral_gain_per_s2", "touchdown_lookahead_max_s", "heading_min_speed_mps",
                     "done_delay_s", "target_prediction_accel_horizon_s", "edge_jump_m",
                     "vehicle_prediction_max_s", "odom_position_filter_tau_s",
                     "tilt_filter_tau_s", "tilt_rate_max_degps",
                     "ground_contact_range_m",
                     "height_median_window_s",
                     "turn_hold_height_m", "turn_hold_accel_mps2", "turn_hold_max_s",
                     "turn_hold_max_target_speed_mps",
                     "descent_blind_stop_s", "descent_blind_stop_min_height_m"):
            require_non_negative(name, getattr(self, name))
        for name in ("fallback_x_m", "fallback_y_m"):
            require_finite(name, getattr(self, name))
        self._check_relations()

    def _check_choices(self) -> None:
        for name, choices in (("schedule_mode", SCHEDULE_MODES), ("fallback_mode", FALLBACK_MODES),
                              ("yaw_mode", YAW_MODES),
                              ("touchdown_miss_model", MISS_MODELS)):
            if getattr(self, name) not in choices:
                raise ParameterError(name, f"must be one of {choices}, got {getattr(self, name)!r}")

    def _check_relations(self) -> None:
        if not self.approach_angles_deg:
            raise ParameterError("approach_angles_deg", "needs at least one angle (N >= 1)")
        for i, angle in enumerate(self.approach_angles_deg):
            if not 0.0 < angle < 90.0:
                raise ParameterError(f"approach_angles_deg[{i}]",
                                     f"must be in (0, 90) deg (tan is unbounded at 90), got {angle!r}")
        require_in_range("tilt_max_deg", self.tilt_max_deg, 1.0, 60.0)
        if self.horizontal_close_exit_radius_m < self.horizontal_close_radius_m:
            raise ParameterError("horizontal_close_exit_radius_m",
                                 f"must be >= horizontal_close_radius_m ({self.horizontal_close_radius_m}) "
                                 "for the hysteresis band")
        if self.target_lost_timeout_s < self.target_stale_s:
            raise ParameterError("target_lost_timeout_s",
                                 f"must be >= target_stale_s ({self.target_stale_s})")
        if self.range_min_m >= self.range_max_m:
            raise ParameterError("range_min_m", "must be below range_max_m")
        if self.final_approach_height_m >= self.search_altitude_m:
            raise ParameterError("final_approach_height_m", "must be below search_altitude_m")
        if self.landed_hold_s < 2.0 / self.rate_hz:
            raise ParameterError("landed_hold_s",
                                 f"must span at least two planner steps ({2.0 / self.rate_hz} s)")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def tilt_max_rad(self) -> float:
        return math.radians(self.tilt_max_deg)

    @property
    def approach_angles_rad(self) -> tuple:
        return tuple(math.radians(a) for a in self.approach_angles_deg)


def _as_seq(value):
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise ParameterError("approach_angles_deg", f"must be a list of angles in deg, got {value!r}")
    return tuple(value)


def _as_float(name: str, value) -> float:
    """Accept ints for float fields (YAML writes 4 for 4.0); reject bools, strings, NaN, inf."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, f"must be a number, got {value!r}")
    value = float(value)
    require_finite(name, value)
    return value


def make_params(values: dict) -> PlannerParams:
    """PlannerParams from a name -> value mapping; an unknown name is an error naming it."""
    known = set(PlannerParams.__dataclass_fields__)
    for name in values:
        if name not in known:
            raise ParameterError(name, "unknown parameter")
    return build_dataclass(PlannerParams, values, "")


# What every field means, its range, and whether it may change while the node is configured
# (the ROS parameter descriptions and the README table). rate_hz and schedule_mode change only
# while the planner is unconfigured: they shape the timers and the procedure.
DOCS = {
    "rate_hz": Doc("planner step and setpoint rate", low=0.0),
    "schedule_mode": Doc("altitude scheduling: 'paper' (eq. (26)-(27), bare 0.3 m threshold) or 'improved'",
                         choices=SCHEDULE_MODES),
    "odom_timeout_s": Doc("no setpoint is published when /quad/odom is older than this",
                          low=0.0, runtime=True),
    "vehicle_prediction_max_s": Doc("the odometry's horizontal position and velocity are predicted to the "
                                    "planner step (with the acceleration of its attitude) for at most this "
                                    "long, 0 = off", low=0.0, runtime=True),
    "odom_position_filter_tau_s": Doc("the odometry's horizontal position is its velocity integrated, pulled "
                                      "to the measured position with this time constant (0 = as measured)",
                                      low=0.0, runtime=True),
    "range_timeout_s": Doc("a /quad/range sample older than this is ignored", low=0.0, runtime=True),
    "height_median_window_s": Doc("the height above the target is the median of the lidar ranges of this "
                                  "window (0 = the last range)", low=0.0, runtime=True),
    "gps_timeout_s": Doc("a /rover/gps fix older than this counts as no GPS", low=0.0, runtime=True),
    "target_stale_s": Doc("a target estimate older than this (stamp vs now) counts as not visible",
                          low=0.0, runtime=True),
    "target_lost_timeout_s": Doc("target not visible this long -> target lost", low=0.0, runtime=True),
    "target_velocity_filter_tau_s": Doc("low-pass time constant of the target's world velocity in the "
                                        "decisions (predicted touchdown miss, heading, acceleration; the "
                                        "position loop takes it unfiltered), 0 = off", low=0.0, runtime=True),
    "target_accel_feedforward": Doc("estimate the target's horizontal acceleration (turns), feed it forward",
                                    runtime=True),
    "target_accel_filter_tau_s": Doc("low-pass time constant of the target acceleration estimate",
                                     low=0.0, runtime=True),
    "target_accel_max_mps2": Doc("limit of the target acceleration estimate", low=0.0, runtime=True),
    "target_prediction_accel_horizon_s": Doc("the prediction uses the acceleration for at most this long",
                                             low=0.0, runtime=True),
    "ignore_blind_estimates": Doc("ignore /landing_target/odom while /landing_target/visible is false",
                                  runtime=True),
    "range_min_m": Doc("range readings below this are rejected", low=0.0, runtime=True),
    "range_max_m": Doc("range readings above this are rejected", low=0.0, runtime=True),
    "horizontal_close_radius_m": Doc("horizontal-close radius: descent starts inside it",
                                     low=0.0, runtime=True),
    "horizontal_close_exit_radius_m": Doc("improved mode: descent stops only outside this radius",
                                          runtime=True),
    "horizontal_close_hold_s": Doc("improved mode: time inside the radius before the descent starts",
                                   low=0.0, runtime=True),
    "horizontal_close_exit_hold_s": Doc("improved mode: time outside the exit radius before the descent "
                                        "stops (0 = at once)", low=0.0, runtime=True),
    "final_approach_height_m": Doc("height above the surface below which the final approach starts",
                                   low=0.0, runtime=True),
    "search_altitude_m": Doc("map z to climb to when searching for the target, and after an abort",
                             low=0.0, runtime=True),
    "search_timeout_s": Doc("one search attempt lasts at most this long", low=0.0, runtime=True),
    "gps_arrival_radius_m": Doc("GPS approach: within this distance of the GPS position ...",
                                low=0.0, runtime=True),
    "gps_arrival_timeout_s": Doc("... this long without seeing the target: search", low=0.0, runtime=True),
    "takeoff_height_m": Doc("START below this height above the surface: climb vertically first",
                            low=0.0, runtime=True),
    "max_search_attempts": Doc("searches in a row that find nothing before the fallback landing "
                               "(0 = fallback at once)", low=0, high=100, unit="-", runtime=True),
    "max_reacquisitions": Doc("times per landing a search that finds the target resets the search count "
                              "(0 = never: every search counts, as PX4's PLD_MAX_SRCH)",
                              low=0, high=100, unit="-", runtime=True),
    "fallback_mode": Doc("fallback spot: 'current_position' or 'alternative' (fallback_x_m, fallback_y_m)",
                         choices=FALLBACK_MODES, runtime=True),
    "fallback_x_m": Doc("alternative landing spot, map x", runtime=True),
    "fallback_y_m": Doc("alternative landing spot, map y", runtime=True),
    "fallback_radius_m": Doc("the fallback descent starts within this distance of the spot",
                             low=0.0, runtime=True),
    "fallback_descent_rate_mps": Doc("descent rate of the fallback landing", low=0.0, runtime=True),
    "approach_angles_deg": Doc("paper mode: approach angles alpha_1..alpha_N of eq. (26), N = list length",
                               low=0.0, high=90.0, runtime=True),
    "step_reached_tolerance_m": Doc("paper mode: next step once |z - z_sp| is below this",
                                    low=0.0, runtime=True),
    "step_distance_min_m": Doc("paper mode: floor of Delta d_i in eq. (26)", low=0.0, runtime=True),
    "descent_rate_max_mps": Doc("improved mode: descent rate at zero predicted miss", low=0.0, runtime=True),
    "descent_stop_error_m": Doc("improved mode: predicted touchdown miss at which the descent rate reaches 0",
                                low=0.0, runtime=True),
    "touchdown_lookahead_max_s": Doc("improved mode: cap of the time-to-touchdown used to predict the miss",
                                     low=0.0, runtime=True),
    "touchdown_miss_model": Doc("improved mode: the predicted miss with the relative motion 'held' or the "
                                "position loop closing the error ('closed_loop')", choices=MISS_MODELS,
                                runtime=True),
    "turn_hold_height_m": Doc("improved mode: below this height the descent stops while the target turns ...",
                              low=0.0, runtime=True),
    "turn_hold_accel_mps2": Doc("... i.e. its horizontal acceleration exceeds this, 0 = off",
                                low=0.0, runtime=True),
    "turn_hold_max_s": Doc("... for at most this long per descent (a rover that keeps turning is landed on)",
                           low=0.0, runtime=True),
    "turn_hold_max_target_speed_mps": Doc("... and only while the target is this slow or slower (0 = at any "
                                          "speed)", low=0.0, runtime=True),
    "descent_blind_stop_s": Doc("improved mode: the target unseen this long in DESCEND stops the descent "
                                "where the vehicle is (0 = off: the setpoint only holds)", low=0.0,
                                runtime=True),
    "descent_blind_stop_min_height_m": Doc("... at this height above the target or higher (lower, the final "
                                           "approach goes on)", low=0.0, runtime=True),
    "final_descent_rate_mps": Doc("descent rate of the final approach", low=0.0, runtime=True),
    "edge_jump_m": Doc("final approach: a range rise of this much means the vehicle left the platform",
                       low=0.0, runtime=True),
    "setpoint_lead_max_m": Doc("the altitude setpoint never runs further than this below the vehicle",
                               low=0.0, runtime=True),
    "position_gain_per_s": Doc("horizontal position gain k_p: v_sp = v_ff + k_p e", low=0.0, runtime=True),
    "velocity_gain_per_s": Doc("horizontal velocity gain k_v: a_sp = k_v (v_sp - v)", low=0.0, runtime=True),
    "velocity_integral_gain_per_s2": Doc("horizontal velocity-loop integral gain k_i, 0 = off",
                                         low=0.0, runtime=True),
    "velocity_integral_max_mps2": Doc("limit of the velocity-loop integral", low=0.0, runtime=True),
    "velocity_integral_zone_m": Doc("the integral only runs within this distance of the aim point",
                                    low=0.0, runtime=True),
    "approach_speed_max_mps": Doc("limit of the closing speed k_p e relative to the target",
                                  low=0.0, runtime=True),
    "horizontal_speed_max_mps": Doc("limit of the horizontal velocity setpoint", low=0.0, runtime=True),
    "accel_max_mps2": Doc("limit of the horizontal acceleration setpoint", low=0.0, runtime=True),
    "tilt_max_deg": Doc("limit of the total tilt of the attitude setpoint", low=1.0, high=60.0, runtime=True),
    "tilt_filter_tau_s": Doc("time constant of the first-order low-pass on the roll/pitch setpoint "
                             "(its delay at low frequency), 0 = off", low=0.0, runtime=True),
    "tilt_rate_max_degps": Doc("rate limit of the roll/pitch setpoint (the norm of a step is at most this "
                               "times 1 / rate_hz), 0 = off", low=0.0, runtime=True),
    "target_velocity_feedforward": Doc("feed the target's (or GPS) velocity forward into the position loop",
                                       runtime=True),
    "yaw_mode": Doc("'hold' (yaw at start) or 'target_heading' (align with the target's velocity)",
                    choices=YAW_MODES, runtime=True),
    "yaw_rate_max_degps": Doc("rate limit of the yaw setpoint", low=0.0, runtime=True),
    "heading_min_speed_mps": Doc("target_heading: target speed below which the yaw is held",
                                 low=0.0, runtime=True),
    "heading_yaw_offset_deg": Doc("target_heading: yaw setpoint = target heading + this (90: the body's "
                                  "left, the Pixy's 60 deg axis as mounted in config, along the track)",
                                  low=-180.0, high=180.0, runtime=True),
    "ground_contact_range_m": Doc("final approach: at this lidar range or less the vehicle is on (or just "
                                  "above) the platform: level attitude setpoint, no horizontal loop, as "
                                  "PX4 on ground contact (a tilt on the gear tips it over); 0 = off",
                                  low=0.0, runtime=True),
    "landed_range_max_m": Doc("landed: range at most this", low=0.0, runtime=True),
    "landed_range_std_max_m": Doc("landed: standard deviation of the range during the hold at most this",
                                  low=0.0, runtime=True),
    "landed_vz_max_mps": Doc("landed: |vertical speed| at most this", low=0.0, runtime=True),
    "landed_hold_s": Doc("landed: all landed conditions held this long", low=0.0, runtime=True),
    "landed_push_down_m": Doc("after touchdown the altitude setpoint is this far below the touchdown z",
                              low=0.0, runtime=True),
    "done_delay_s": Doc("time from LANDED to DONE", low=0.0, runtime=True),
}


def parameter_specs() -> list[ParamSpec]:
    """Every PlannerParams field as a ROS parameter of landing_planner_node."""
    return specs(PlannerParams(), DOCS)
