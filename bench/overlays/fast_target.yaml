# Issue 17 (fast targets), a trial on top of config/landing_planner.yaml (src/landing_planner
# README, "Improved mode"): the predicted touchdown miss with the position loop closing the error,
# a time hysteresis on leaving the close region, and no turn hold for a target faster than 6 m/s
# (at 10 m/s a turn lasts longer than the hold; waiting low loses the beacon). Chosen on tuning
# seeds 200-235 at 10 m/s and checked on 40-139 at 2 m/s (README, "Fast rovers").
#   bench/campaign.py --params-file bench/overlays/fast_target.yaml --with-baseline
#   ./dev land --speed 10 --params-file bench/overlays/fast_target.yaml
/**/landing_planner:
  ros__parameters:
    touchdown_miss_model: "closed_loop"
    horizontal_close_exit_hold_s: 0.2
    turn_hold_max_target_speed_mps: 6.0
