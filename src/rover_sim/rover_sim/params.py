"""The simulator's ROS parameters: names, defaults and descriptions from the core dataclasses.

Every field of :class:`SimParams` (recursively, dotted: ``camera.latency_s``,
``plant.vehicle.mass_kg``) and of :class:`NodeParams` is one ROS parameter;
the default is the dataclass default, the description comes from
:data:`DOCS` (:func:`parameter_specs` fails on an undocumented one). Building
goes back through the dataclasses, so their ``__post_init__`` is the single
validation and a ParameterError names the dotted ROS parameter. The simulated
world is built once: every parameter is read-only after start-up except the
lockstep and real-time pacing ones (:data:`RUNTIME`). No rclpy here.
"""

from __future__ import annotations

from dataclasses import dataclass

from precland_common.core.frames import normalized_prefix
from precland_common.core.params import Doc, ParamSpec, build, flatten, specs
from precland_common.core.validation import (
    ParameterError,
    require_finite,
    require_non_negative,
    require_positive,
)

from rover_sim.core.sim import SimParams

BARRIERS = ("visible", "setpoint", "wrench")


@dataclass(frozen=True)
class NodeParams:
    mode: str = "lockstep"  # 'lockstep' or 'realtime'
    lockstep_barriers: tuple[str, ...] = BARRIERS
    lockstep_timeout_s: float = 3.0  # the dead-node limit, not a pace: below it lockstep waits
    lockstep_resend_s: float = 0.5  # a barrier's inputs again after this unanswered (wall clock); 0: never
    lockstep_pause_at_s: float = -1.0
    lockstep_startup_timeout_s: float = 10.0
    lockstep_wait_for: tuple[str, ...] = ("wrench",)
    lockstep_startup_settle_s: float = 0.5
    lockstep_wait_for_clock_readers: int = 0
    setpoint_rate_hz: float = 100.0
    clock_rate_hz: float = 0.0  # 0: every step
    duration_s: float = 0.0
    finish_after_rest_s: float = -1.0  # < 0: run to duration_s
    publish_ground_truth: bool = True
    realtime_max_catchup_steps: int = 40
    linger_s: float = 10.0
    frame_prefix: str = ""

    def __post_init__(self):
        if self.mode not in ("lockstep", "realtime"):
            raise ParameterError("mode", f"must be 'lockstep' or 'realtime', got {self.mode!r}")
        for name in ("lockstep_barriers", "lockstep_wait_for"):
            bad = [b for b in getattr(self, name) if b not in BARRIERS]
            if bad:
                raise ParameterError(name, f"unknown barrier(s) {bad}; known: {list(BARRIERS)}")
        require_positive("lockstep_timeout_s", self.lockstep_timeout_s)
        require_non_negative("lockstep_resend_s", self.lockstep_resend_s)
        require_finite("lockstep_pause_at_s", self.lockstep_pause_at_s)
        require_non_negative("lockstep_startup_timeout_s", self.lockstep_startup_timeout_s)
        require_non_negative("lockstep_startup_settle_s", self.lockstep_startup_settle_s)
        require_non_negative("lockstep_wait_for_clock_readers", self.lockstep_wait_for_clock_readers)
        require_positive("setpoint_rate_hz", self.setpoint_rate_hz)
        require_non_negative("clock_rate_hz", self.clock_rate_hz)
        require_non_negative("duration_s", self.duration_s)
        require_finite("finish_after_rest_s", self.finish_after_rest_s)
        require_positive("realtime_max_catchup_steps", self.realtime_max_catchup_steps)
        require_non_negative("linger_s", self.linger_s)
        normalized_prefix(self.frame_prefix)  # ParameterError naming frame_prefix


DOCS = {
    # node
    "mode": "'lockstep': publish /clock and advance one step per received command (barriers); "
            "'realtime': step on a wall-clock timer with the latest command",
    "lockstep_barriers": "which outputs lockstep waits for: 'visible' (tracker, per image), "
                         "'setpoint' (planner, at setpoint_rate_hz), 'wrench' (controller, every step); "
                         "a barrier whose topic has no publisher is skipped",
    "lockstep_timeout_s": "dead-node limit: a barrier peer silent this long (wall clock) is declared dead "
                          "(counted, reported) and not waited for until it publishes again; one that "
                          "leaves the graph is declared dead at once. Below it lockstep always waits, so "
                          "a slow process never changes the flight",
    "lockstep_resend_s": "a barrier unanswered this long (wall clock) gets its inputs again, byte for "
                         "byte, each this long until the dead-node limit: /quad/odom for the wrench, the "
                         "newest /quad/odom_companion and /clock for the setpoint (a best-effort message "
                         "can be lost: a reader that matched late, a starved receiver); a peer that had "
                         "them takes the copy as a repeat of the same stamp and sends its answer again. "
                         "Counted in /sim/events (lockstep_resends, lockstep_resends_by_barrier); 0: never",
    "lockstep_pause_at_s": "hold before the step that reaches this sim time until /sim/resume "
                           "(std_srvs/Trigger) is called ('paused' in /sim/events); the start script "
                           "starts the landing there, at an exact sim time; < 0: never",
    "lockstep_startup_timeout_s": "wall-clock wait before the first step for publishers of lockstep_wait_for",
    "lockstep_wait_for": "barrier topics that must have a publisher before the first step",
    "lockstep_startup_settle_s": "once they have, wait this much longer (wall clock) so both sides of "
                                 "every connection have matched before the first (best-effort) odometry",
    "lockstep_wait_for_clock_readers": "matched /clock subscriptions required too before the first step "
                                       "(the start script counts its nodes and its recorder, so the bag "
                                       "starts at t = 0); 0: none",
    "setpoint_rate_hz": "rate of the planner's /setpoint/attitude_altitude the 'setpoint' barrier expects",
    "clock_rate_hz": "lockstep /clock rate: one at each multiple of 1 / clock_rate_hz of sim time, which "
                     "must divide the control rate (plant.control_rate_hz / clock_rate_hz a whole "
                     "number) and be a whole multiple of setpoint_rate_hz (the planner steps on the "
                     "clock); 0: every step. Nodes on sim time see their clock in these increments "
                     "(message stamps stay exact). The start script uses setpoint_rate_hz (100 Hz): "
                     "a quarter of the messages",
    "duration_s": "stop after this much simulated time and exit 0 (0 = run until Ctrl-C)",
    "finish_after_rest_s": "finish (as at duration_s) once the vehicle has stayed on a surface this long "
                           "of sim time after its last touchdown: the landing is then scored and cannot "
                           "change, and every run of a scenario ends at the same step (the start script: "
                           "5 s); < 0: run to duration_s",
    "publish_ground_truth": "publish /sim/quad/ground_truth and /sim/rover/ground_truth (each built only "
                            "while it has a subscriber)",
    "realtime_max_catchup_steps": "realtime mode: most steps one timer tick runs to catch up the wall clock",
    "linger_s": "after duration_s, keep serving until a /sim/events subscriber has been matched for "
                "0.5 s (it then has the transient-local outcome), at most this long; then exit 0",
    "frame_prefix": "prefix of this vehicle's frame ids ('uav1/': uav1/base_link, uav1/camera_optical, "
                    "uav1/rover_truth; map is shared); /tf map -> <prefix>base_link (the /quad/odom "
                    "estimate) and map -> <prefix>rover_truth (ground truth) at the ground-truth rate",
    # scenario
    "seed": "seed of every random draw (sensor noise, rover path, wind, eq. (28) noise)",
    "initial_x_m": "vehicle start position, map x (east)",
    "initial_y_m": "vehicle start position, map y (north)",
    "initial_z_m": "vehicle start height; 0 = standing on the ground (or on the platform under it)",
    "initial_yaw_deg": "vehicle start yaw from east, counter-clockwise",
    "truth_rate_hz": "rate of the ground-truth topics",
    # plant
    "plant.vehicle.mass_kg": "vehicle mass (Table 2)",
    "plant.vehicle.inertia_x_kgm2": "J_x (Table 2)",
    "plant.vehicle.inertia_y_kgm2": "J_y (Table 2)",
    "plant.vehicle.inertia_z_kgm2": "J_z (Table 2)",
    "plant.vehicle.arm_length_m": "L, rotor arm length (Table 2)",
    "plant.vehicle.force_to_torque_m": "c_d, yaw torque per unit rotor force (eq. (1))",
    "plant.vehicle.motor_force_min_n": "lowest rotor force (idle)",
    "plant.vehicle.motor_force_max_n": "highest rotor force",
    "plant.motor_time_constant_s": "first-order rotor force lag",
    "plant.linear_drag_per_s": "linear drag coefficient: a = -k (v - v_wind)",
    "plant.physics_rate_hz": "RK4 rate; a whole multiple of plant.control_rate_hz",
    "plant.control_rate_hz": "control/step rate: one wrench per step, /quad/odom rate",
    "plant.crash_speed_mps": "touchdown vertical speed above which the landing gear fails (crash)",
    "plant.tip_over_tilt_deg": "touchdown tilt above which the vehicle tips over (crash)",
    "plant.crash_slip_speed_mps": "touchdown horizontal speed relative to the surface that tips it over",
    "plant.side_impact_depth_m": "below a raised surface's top by more than this at contact = hit its side",
    "plant.thrust_gain": "delivered rotor force per commanded force at full command (1: exact; the "
                         "controller is not told)",
    "plant.thrust_expo": "thrust-curve curvature: delivered = F_max ((1 - e) c + e c^2), c = command / F_max "
                         "(0: linear)",
    "plant.battery_sag_per_min": "fraction of rotor force lost per minute of flight at a fixed command",
    "plant.ground_effect": "ground effect: rotor forces times 1 + this x (T_IGE / T_OGE - 1), the "
                           "Cheeseman-Bennett ratio 1 / (1 - (R / 4z)^2) over the surface under the "
                           "vehicle (held below z = R/2, 1 above z = 4R); 0: off, 1: the model (the "
                           "controller is not told)",
    "plant.rotor_radius_m": "propeller radius R of the ground-effect model (10-inch propellers)",
    "plant.rotor_plane_height_m": "rotor plane above the body origin (the landing gear's feet), along "
                                  "body z: z of the ground-effect model",
    "calibration.mount_spread_deg": "per landing, the true camera mount is rotated by a uniform draw within "
                                    "+- this about each camera axis; the tracker keeps the nominal mount",
    "calibration.focal_spread_frac": "per landing, fx and fy each scaled by 1 + a uniform draw within +- "
                                     "this; CameraInfo keeps the nominal ones",
    "calibration.principal_point_spread_px": "per landing, cx and cy each shifted by a uniform draw within "
                                             "+- this; CameraInfo keeps the nominal ones",
    "calibration.distortion_k1_spread": "per landing, the lens's k1 moved from camera.distortion[0] by a "
                                        "uniform draw within +- this; CameraInfo keeps the nominal one",
    "mismatch.mass_spread_frac": "per landing, the true mass is the nominal times 1 + a uniform draw "
                                 "within +- this; the controller keeps its own mass",
    "mismatch.inertia_spread_frac": "per landing, each principal inertia scaled likewise",
    "mismatch.motor_time_constant_spread_frac": "per landing, the rotor lag scaled likewise",
    "mismatch.thrust_gain_spread_frac": "per landing, plant.thrust_gain scaled likewise",
    "mismatch.thrust_expo_spread": "per landing, plant.thrust_expo moved by a uniform draw within +- this",
    # rover
    "rover.wheelbase_m": "L_r of eq. (5) (Table 4)",
    "rover.speed_mps": "mean rover speed (paper: close to 2 m/s)",
    "rover.speed_variation_mps": "amplitude of the sinusoidal speed variation",
    "rover.speed_period_s": "period of the speed variation",
    "rover.leg_length_min_m": "shortest straight leg of the path",
    "rover.leg_length_max_m": "longest straight leg of the path",
    "rover.turn_angle_min_deg": "smallest heading change of a turn between legs",
    "rover.turn_angle_max_deg": "largest heading change of a turn between legs",
    "rover.turn_steering_deg": "steering angle delta_r held during turns (radius L_r / tan(delta_r))",
    "rover.max_steering_deg": "steering limit (bounds rover.turn_steering_deg)",
    "rover.turn_lateral_accel_max_mps2": "turns are widened so v^2 / R stays below this (m/s^2)",
    "rover.platform_length_m": "platform length along the heading (Table 4)",
    "rover.platform_width_m": "platform width (Table 4)",
    "rover.platform_height_m": "platform top height (Table 4)",
    "rover.platform_offset_x_m": "platform centre ahead of the rear-axle midpoint",
    "rover.initial_x_m": "rover start (rear-axle midpoint), map x",
    "rover.initial_y_m": "rover start (rear-axle midpoint), map y",
    "rover.initial_heading_deg": "rover start heading from east, counter-clockwise",
    "rover.straight_only": "drive one endless straight line (no turns)",
    "rover.throttle_step_rate_hz": "throttle steps of a human driver: mean rate of the Poisson-distributed "
                                   "steps (sim time); 0: off, the speed is the sinusoid alone",
    "rover.throttle_step_mps": "at a throttle step the commanded speed becomes the sinusoid's plus a "
                               "uniform draw within +- this, clamped to [0, 20] m/s; 0: off",
    "rover.accel_max_mps2": "with throttle steps on, the rover follows the commanded speed at most this fast",
    # platform motion
    "platform.tilt_amplitude_deg": "bound of the platform top's roll and of its pitch: each a sum of three "
                                   "sinusoids of a third of this, drawn per landing; 0: level",
    "platform.tilt_frequency_hz": "centre frequency of the tilt's sinusoids (each at this x U(0.5, 1.5))",
    "platform.vibration_amplitude_m": "amplitude of the platform top's vertical vibration; 0: none",
    "platform.vibration_hz": "frequency of the vertical vibration (at most a quarter of the step rate)",
    # wind and eq. (28)
    "wind.enabled": "apply wind (mean + Gauss-Markov turbulence + (1 - cos) gusts) through the drag",
    "wind.mean_speed_mps": "mean wind speed",
    "wind.mean_direction_deg": "direction the mean wind blows towards, from east, counter-clockwise",
    "wind.turbulence_std_mps": "turbulence standard deviation per axis",
    "wind.turbulence_time_constant_s": "turbulence correlation time",
    "wind.gust_rate_per_s": "mean number of discrete gusts per second",
    "wind.gust_peak_mps": "peak speed of a discrete gust",
    "wind.gust_duration_s": "duration of a discrete gust",
    "paper_disturbance.enabled": "apply eq. (28) (accelerations on z, roll, pitch, yaw)",
    "paper_disturbance.noise_std_z_mps2": "std of eq. (28)'s white noise on the altitude channel",
    "paper_disturbance.noise_std_att_radps2": "std of eq. (28)'s white noise on each attitude channel",
    # sensors
    "imu.rate_hz": "/quad/imu rate (divides plant.control_rate_hz; the flight controller's own IMU "
                   "runs at the control rate)",
    "imu.accel_noise_std_mps2": "accelerometer white noise per sample",
    "imu.accel_bias_std_mps2": "accelerometer turn-on bias std (drawn once per run)",
    "imu.gyro_noise_std_radps": "gyro white noise per sample",
    "imu.gyro_bias_std_radps": "gyro turn-on bias std (drawn once per run)",
    "imu.latency_s": "measurement to delivery delay of /quad/imu (whole steps; stamp = measurement time)",
    "estimate.horizontal_drift_std_m": "/quad/odom horizontal position error: slow GPS-grade wander std",
    "estimate.horizontal_drift_time_constant_s": "correlation time of the horizontal wander",
    "estimate.horizontal_noise_std_m": "/quad/odom horizontal position white noise",
    "estimate.vertical_drift_std_m": "/quad/odom height error: slow drift std (baro/lidar-fused)",
    "estimate.vertical_drift_time_constant_s": "correlation time of the height drift",
    "estimate.vertical_noise_std_m": "/quad/odom height white noise",
    "estimate.velocity_noise_std_mps": "/quad/odom velocity error std",
    "estimate.velocity_noise_time_constant_s": "correlation time of the velocity error (0 = white)",
    "estimate.attitude_noise_std_deg": "/quad/odom (and /quad/imu orientation) attitude error std per axis",
    "estimate.attitude_noise_time_constant_s": "correlation time of the attitude error (0 = white)",
    "estimate.rate_noise_std_radps": "/quad/odom body-rate white noise",
    "estimate.rate_bias_std_radps": "/quad/odom residual body-rate bias std (drawn once)",
    "estimate.latency_s": "delay of /quad/odom (whole steps; stamp = the estimate's time; lockstep "
                          "waits for the wrench stamped with the odometry it published)",
    "companion_estimate.rate_hz": "/quad/odom_companion rate: /quad/odom's samples as the companion "
                                  "computer gets them over MAVLink (must divide plant.control_rate_hz)",
    "companion_estimate.latency_s": "/quad/odom_companion delay on top of estimate.latency_s (whole steps; "
                                    "stamp = the estimate's time)",
    "companion_estimate.velocity_error_std_mps":
        "/quad/odom_companion horizontal velocity error std per axis (Gauss-Markov, on top of /quad/odom's)",
    "companion_estimate.vertical_velocity_error_std_mps": "/quad/odom_companion vertical velocity error std",
    "companion_estimate.velocity_error_time_constant_s":
        "correlation time of the companion velocity error (0 = white)",
    "companion_estimate.position_correction_time_constant_s":
        "the companion horizontal position error is the integral of its velocity error, pulled back to "
        "zero with this time constant (GPS fusion)",
    "companion_estimate.vertical_correction_time_constant_s":
        "the same for the companion height error (lidar/baro fusion)",
    "companion_estimate.attitude_error_std_deg":
        "/quad/odom_companion attitude error std per axis (Gauss-Markov, on top of /quad/odom's)",
    "companion_estimate.attitude_error_time_constant_s":
        "correlation time of the companion attitude error (0 = white)",
    "lidar.rate_hz": "/quad/range rate",
    "lidar.noise_std_m": "range white noise",
    "lidar.min_range_m": "readings below are reported as this value",
    "lidar.max_range_m": "beyond this the reading is +inf (no return)",
    "lidar.latency_s": "measurement to delivery delay (whole steps)",
    "lidar.field_of_view_rad": "beam divergence reported in the Range message",
    "lidar.outlier_probability": "probability per sample of a spurious near return: uniform between "
                                 "lidar.min_range_m and the true range",
    "lidar.short_range_m": "below this range a bias and extra noise grow linearly to "
                           "lidar.short_range_bias_m / lidar.short_range_noise_std_m at zero range "
                           "(LidarLite v3: 'nonlinearity present below 1 m')",
    "lidar.short_range_bias_m": "range bias at zero range (+: reads long), 0 at lidar.short_range_m",
    "lidar.short_range_noise_std_m": "extra white noise std at zero range, 0 at lidar.short_range_m",
    "camera.rate_hz": "image rate",
    "camera.width_px": "image width",
    "camera.height_px": "image height",
    "camera.fx_px": "focal length x (160 / tan(30 deg))",
    "camera.fy_px": "focal length y (100 / tan(17.5 deg))",
    "camera.cx_px": "principal point x",
    "camera.cy_px": "principal point y",
    "camera.latency_s": "exposure to delivery delay (whole steps; the mean with jitter or drift)",
    "camera.stamp_on_arrival": "header.stamp = delivery instant (a Pixy sends no exposure time, so a "
                               "companion stamps on arrival); false: the exposure instant",
    "camera.latency_per_landing_spread_s": "the latency moved once per landing by a uniform draw within "
                                           "+- this (the pipeline's lag the tracker is not told; issue 13: "
                                           "0.02 around 0.04); 0: no draw",
    "camera.latency_jitter_s": "per-frame latency jitter, uniform within +- this (Pixy polled over I2C "
                               "at 50 Hz: 0.01); delivery rounded to whole steps, in order",
    "camera.latency_drift_std_s": "slowly drifting part of the latency: Gauss-Markov std",
    "camera.latency_drift_time_constant_s": "correlation time of the latency drift",
    "camera.mount_offset_B_m": "camera position in base_link (FLU)",
    "camera.mount_R_BC": "camera_optical -> base_link rotation, row-major 3x3 (default: looking down, "
                         "image x = -y_B, image y = -x_B)",
    "camera.beacon_radius_m": "radius of the beacon's emitting area (sets the blob size close up)",
    "camera.beacon_flux_dn_at_1m": "total blob signal at 1 m (DN px^2), falls off with 1/d^2",
    "camera.blob_min_sigma_px": "optics blur: smallest blob standard deviation",
    "camera.background_dn": "background level",
    "camera.noise_std_dn": "read noise std",
    "camera.noise_bank_frames": "number of pre-drawn noise frames",
    "camera.distractor_count": "number of distractor IR sources on the ground",
    "camera.beacon_enabled": "false: the beacon never shows in the image (fallback-landing tests)",
    "camera.occlusion_start_s": "sim time at which the beacon is hidden; negative: never",
    "camera.occlusion_duration_s": "how long the beacon stays hidden (s)",
    "camera.distractor_area_m": "side of the square around the origin the distractors are scattered in",
    "camera.distractor_flux_dn_at_1m": "total signal of a distractor at 1 m (DN px^2)",
    "camera.distortion": "lens distortion, OpenCV plumb_bob [k1, k2, p1, p2, k3] (normalised units): "
                         "the calibrated coefficients, which CameraInfo carries and the image is rendered "
                         "with (plus calibration.distortion_k1_spread); all 0: none",
    "camera.exposure_s": "shutter open over +- half this around the frame's instant: sources smear along "
                         "their image path (vehicle velocity and body rates, rover motion); 0: sharp",
    "camera.pixy_blocks": "publish what a Pixy reports instead of the image: per blob an integer centre "
                          "and size (firmware rules), drawn as a uniform block on black",
    "camera.pixy_threshold_dn": "pixy_blocks: level a pixel must exceed to belong to a block",
    "camera.pixy_min_area_px": "pixy_blocks: blobs with fewer pixels are not reported (Pixy 'Min block "
                               "area', default 20)",
    "camera.glint_rate_hz": "sun glints born per second (Poisson); 0: none",
    "camera.glint_duration_s": "how long one glint lasts",
    "camera.glint_flux_dn_at_1m": "total signal of a glint at 1 m (DN px^2), falls off with 1/d^2",
    "camera.glint_area_m": "ground glints appear in a square of this side around the point below the vehicle",
    "camera.glint_platform_fraction": "share of the glints that sit on the rover's platform top (and move "
                                      "with it)",
    "rover_gps.rate_hz": "/rover/gps rate",
    "rover_gps.drift_std_m": "horizontal slow-wander std",
    "rover_gps.drift_time_constant_s": "correlation time of the wander",
    "rover_gps.noise_std_m": "horizontal white noise",
    "rover_gps.vertical_noise_std_m": "vertical white noise",
    "rover_gps.latency_s": "measurement to delivery delay (whole steps)",
}


# May change while the simulator runs (they pace it, they do not shape the world).
RUNTIME = frozenset({"lockstep_timeout_s", "lockstep_resend_s", "realtime_max_catchup_steps", "linger_s"})
UNITS = {"seed": "-", "lockstep_barriers": "-", "lockstep_wait_for": "-", "mode": "-",
         "camera.mount_R_BC": "-", "camera.noise_bank_frames": "-", "camera.distractor_count": "-",
         "camera.distortion": "-", "camera.pixy_threshold_dn": "DN", "camera.glint_platform_fraction": "-",
         "calibration.distortion_k1_spread": "-",
         "realtime_max_catchup_steps": "-", "lockstep_wait_for_clock_readers": "-",
         "lidar.outlier_probability": "-", "plant.ground_effect": "-", "frame_prefix": "-"}


def parameter_specs() -> list[ParamSpec]:
    """Every ROS parameter of rover_sim_node: NodeParams fields, then SimParams fields (dotted)."""
    docs = {name: Doc(text, runtime=name in RUNTIME, unit=UNITS.get(name)) for name, text in DOCS.items()}
    return specs(NodeParams(), docs) + specs(SimParams(), docs)


def build_all(values: dict) -> tuple[NodeParams, SimParams]:
    """(NodeParams, SimParams) from flat ROS values; ParameterError names the parameter."""
    node, sim = build(NodeParams(), values), build(SimParams(), values)
    clock_period_steps(node, sim)
    return node, sim


def setpoint_period_steps(node: NodeParams, sim: SimParams) -> int:
    """Control steps between the planner's setpoints (the 'setpoint' barrier's steps)."""
    return max(1, round(sim.plant.control_rate_hz / node.setpoint_rate_hz))


def clock_period_steps(node: NodeParams, sim: SimParams) -> int:
    """Control steps per /clock message (clock_rate_hz 0: 1). ParameterError unless whole, and
    unless every setpoint step (setpoint_rate_hz) is on the clock's grid: the planner steps on
    /clock, so a setpoint step between two ticks would wait the dead-node limit."""
    if node.clock_rate_hz == 0.0:
        return 1
    steps = sim.plant.control_rate_hz / node.clock_rate_hz
    if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-9:
        raise ParameterError("clock_rate_hz", f"must divide the control rate "
                                              f"{sim.plant.control_rate_hz:g} Hz by a whole number, "
                                              f"got {node.clock_rate_hz:g} Hz")
    if "setpoint" in node.lockstep_barriers and setpoint_period_steps(node, sim) % round(steps) != 0:
        raise ParameterError("clock_rate_hz", f"{node.clock_rate_hz:g} Hz misses setpoint steps: "
                                              f"setpoint_rate_hz {node.setpoint_rate_hz:g} Hz must be "
                                              f"on its grid (clock_rate_hz a whole multiple of it)")
    return round(steps)


def defaults() -> dict:
    """Every ROS parameter of the node with its default."""
    out = flatten(NodeParams())
    out.update(flatten(SimParams()))
    return out
