# The tracker's turn model (issue 17; off by default): bench/campaign.py --params-file
# bench/overlays/tracker_turn.yaml --with-baseline flies it beside the default Singer model.
/**/ir_beacon_tracker:
  ros__parameters:
    target_turn_time_constant_s: 8.0
