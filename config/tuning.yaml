# Search space and score of `tune` (precland_bringup.tune): what Optuna may change, within which
# bounds, and how a trial is scored. Every name is a ROS parameter of config/<node>.yaml; an array
# element is name[i] (the rest of the array keeps its config value). log: sample on a log scale.
# Tuning runs on tuning seeds only (0-4999); the README's evaluation seeds are 5000-5199.
space:
  landing_planner:
    position_gain_per_s: {low: 1.0, high: 4.0}
    velocity_gain_per_s: {low: 2.0, high: 10.0}
    descent_rate_max_mps: {low: 0.6, high: 2.0}
    descent_stop_error_m: {low: 0.2, high: 1.0}
    target_velocity_filter_tau_s: {low: 0.0, high: 0.5}
    horizontal_close_radius_m: {low: 0.15, high: 0.45}
    velocity_integral_gain_per_s2: {low: 0.0, high: 3.0}
    vehicle_prediction_max_s: {low: 0.0, high: 0.1}
    tilt_filter_tau_s: {low: 0.0, high: 0.03}
  ir_beacon_tracker:
    target_accel_time_constant_s: {low: 0.3, high: 3.0, log: true}
    pixel_sigma_px: {low: 0.2, high: 2.0, log: true}
  dob_controller:
    dob.k_per_s[0]: {low: 4.0, high: 20.0}
    dob.gamma_per_s[0]: {low: 20.0, high: 120.0, log: true}
# score (lower is better), per trial over its landings:
#   mean error including failures (m; a failure counts as its touchdown distance, or the platform
#   half-diagonal with no touchdown)
#   + u1_weight_m_per_n   * max(0, mean u1 RMS above 5 Hz - u1_hf_rms_target_n)
#   + step_weight_m_per_deg * max(0, mean largest attitude-setpoint step per 10 ms - step_target_deg)
#   + touchdown_speed_weight_m_per_mps * max(0, mean first-contact vertical speed - touchdown_speed_target_mps)
score:
  u1_hf_rms_target_n: 1.5
  u1_weight_m_per_n: 0.05
  step_target_deg: 5.0
  step_weight_m_per_deg: 0.01
  touchdown_speed_target_mps: 0.7
  touchdown_speed_weight_m_per_mps: 0.1
