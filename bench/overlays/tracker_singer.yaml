# The tracker's Singer model on every axis (its motion model before issue 17's turn model):
# bench/campaign.py --params-file bench/overlays/tracker_singer.yaml --with-baseline compares the two.
/**/ir_beacon_tracker:
  ros__parameters:
    target_turn_time_constant_s: 0.0
