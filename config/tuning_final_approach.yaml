# A focused search space for `tune` (precland_bringup.tune --space config/tuning_final_approach.yaml):
# the descent and the final approach, where the reality profile's error is made (the README's
# "Where the error is made": smallest 0.5 s before contact, grown blind over the last 0.3 m).
# Six parameters, so a study of 20-30 trials on 40+ seeds is more than a random draw. The altitude
# loop is in it: the DOB's z reference filter (3 / w s of lag: 0.75 s at 4 rad/s) and the
# planner's setpoint lead decide how fast the vehicle really descends, whatever rate the planner
# ramps its setpoint at (seed 86: 0.6 m/s through a 1.5 m/s final ramp).
# Tuning seeds only (0-4999); the README's evaluation seeds are 5000-5199.
space:
  landing_planner:
    final_descent_rate_mps: {low: 0.8, high: 3.0}
    final_approach_height_m: {low: 0.15, high: 0.6}
    descent_rate_max_mps: {low: 0.8, high: 2.5}
    descent_blind_stop_min_height_m: {low: 0.3, high: 0.8}
    setpoint_lead_max_m: {low: 0.3, high: 1.2}
  dob_controller:
    reference.bandwidth_radps[0]: {low: 3.0, high: 12.0}
# No score section: precland_bringup.tune.Score's defaults, the same as config/tuning.yaml's
# (error including failures, plus the u1, setpoint-step and first-contact-speed penalties; the
# touchdown-speed term keeps a faster final descent honest).
