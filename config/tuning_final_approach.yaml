# A focused search space for `tune` (precland_bringup.tune --space config/tuning_final_approach.yaml):
# the descent and the final approach, where the reality profile's error is made (the README's
# "Where the error is made": smallest 0.5 s before contact, grown blind over the last 0.3 m).
# Five parameters, so a study of 20-30 trials on 40+ seeds is more than a random draw.
# Tuning seeds only (0-4999); the README's evaluation seeds are 5000-5199.
space:
  landing_planner:
    final_descent_rate_mps: {low: 0.8, high: 3.0}
    final_approach_height_m: {low: 0.15, high: 0.6}
    descent_rate_max_mps: {low: 0.8, high: 2.5}
    descent_blind_stop_min_height_m: {low: 0.3, high: 0.8}
    turn_hold_height_m: {low: 0.3, high: 1.5}
# the score of config/tuning.yaml; the touchdown-speed term keeps a faster final descent honest
score:
  u1_hf_rms_target_n: 1.5
  u1_weight_m_per_n: 0.05
  step_target_deg: 5.0
  step_weight_m_per_deg: 0.01
  touchdown_speed_target_mps: 0.7
  touchdown_speed_weight_m_per_mps: 0.1
