# ir_beacon_tracker_node parameters (README: src/ir_beacon_tracker/README.md).
# Defaults match the dataclasses in ir_beacon_tracker.core; values are validated at start-up.
/**/ir_beacon_tracker:  # any namespace: rclpy matches the key against the full node name
  ros__parameters:
    # mono8 level a beacon pixel must exceed (0-255) [DN]
    detector.threshold_dn: 40
    # smallest accepted blob area [px]
    detector.min_blob_area_px: 2
    # largest accepted blob area, far field or height unknown [px]
    detector.max_blob_area_px: 2500
    # close range: largest blob area x camera height^2, 0 = fixed [px m^2]
    detector.max_blob_area_px_m2: 1000.0
    # smallest blob area / bounding-box area (disc 0.785) [-]
    detector.min_fill_ratio: 0.35
    # largest sqrt(lambda_max/lambda_min) of the blob's second moments [-]
    detector.max_elongation: 3.0
    # frame refused above this fraction of pixels over threshold [-]
    detector.max_bright_fraction: 0.05
    # frame refused when it has more bright components than this [-]
    detector.max_candidates: 16
    # smallest accepted blob confidence (0-1) [-]
    detector.min_confidence: 0.05
    # R_BC optical -> body FLU, 9 numbers row-major (columns x_c, y_c, z_c)
    camera_mount.R_BC_rowmajor: [0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0]
    # camera centre in the body frame FLU [m]
    camera_mount.p_BC_B_m: [0.0, 0.0, -0.05]
    # centroid noise, each image axis [px]
    pixel_sigma_px: 0.5
    # attitude error of the odometry, each axis [rad]
    attitude_sigma_rad: 0.01
    # per-frame image stamp jitter the offset cannot explain (white); Pixy polled at 50 Hz: 0.006 [s]
    timestamp_sigma_s: 0.01
    # estimate the camera time offset t_d = image stamp - exposure online (images stamped on arrival);
    # false: t_d = time_offset_initial_s [-]
    time_offset_estimation: true
    # prior of the camera time offset t_d (stamped at exposure: 0; a Pixy stamped on arrival: 0.04) [s]
    time_offset_initial_s: 0.04
    # prior sigma of t_d; also its largest uncertainty [s]
    time_offset_sigma_s: 0.02
    # lower bound of t_d (the search grid starts here) [s]
    time_offset_min_s: -0.05
    # upper bound of t_d (max - min <= odom_history_s - 0.1) [s]
    time_offset_max_s: 0.15
    # how fast t_d may drift (random walk) [s/sqrt(s)]
    time_offset_random_walk_s_per_sqrt_s: 0.0005
    # lidar range noise [m]
    range_sigma_m: 0.03
    # largest |lidar stamp - image stamp| for a lidar sample to be used [s]
    range_max_age_s: 0.05
    # plane-height noise when the odometry altitude replaces the lidar [m]
    altitude_sigma_m: 0.5
    # map altitude of the beacon plane, used only without lidar [m]
    beacon_plane_z_m: 0.2
    # step from the ground to the platform top the lidar may see [m]
    platform_height_m: 0.2
    # platform length, to tell platform from ground under the lidar [m]
    platform_length_m: 0.95
    # platform width, to tell platform from ground under the lidar [m]
    platform_width_m: 0.75
    # target speed above which its direction orients the platform rectangle [m/s]
    heading_min_speed_mps: 0.3
    # std of the target acceleration (Singer model), horizontal [m/s^2]
    target_accel_sigma_horizontal_mps2: 0.5
    # std of the target acceleration (Singer model), vertical [m/s^2]
    target_accel_sigma_vertical_mps2: 0.1
    # correlation time of the target acceleration (along its track with the turn model) [s]
    target_accel_time_constant_s: 1.0
    # std of the target acceleration across its track (a turn's centripetal acceleration) [m/s^2]
    target_turn_accel_sigma_mps2: 1.0
    # correlation time of the acceleration across the track (how long a turn lasts), 0 = the Singer
    # model on every axis [s]
    target_turn_time_constant_s: 0.0
    # the vehicle's motion between frames: 'imu' integrates /quad/imu where it covers the interval
    # (else the odometry's velocity, counted in the status), 'odometry' always the odometry's velocity
    motion_input: imu
    # std of the IMU world-axes acceleration error (accelerometer bias + attitude error x g), each axis [m/s^2]
    imu_accel_error_sigma_mps2: 0.15
    # correlation time of that error [s]
    imu_accel_error_time_constant_s: 30.0
    # accelerometer white noise density [m/s^2/sqrt(Hz)]
    imu_accel_noise_mps2_per_sqrt_hz: 0.004
    # an interval with a longer gap between IMU samples (or from the last one to its end) is predicted from the odometry [s]
    imu_max_gap_s: 0.05
    # std of the odometry velocity error, each axis [m/s]
    vehicle_velocity_sigma_mps: 0.2
    # correlation time of the odometry velocity error [s]
    vehicle_velocity_time_constant_s: 2.0
    # prior sigma of the target velocity at filter start [m/s]
    initial_target_speed_sigma_mps: 3.0
    # a track lost at most this long ago gives the next its velocity as the prior (process model); 0 = off [s]
    velocity_prior_max_age_s: 3.0
    # chi-square gate on the 3-dof innovation d^2 (11.34 = 99 %) [-]
    gate_chi2: 11.34
    # consistent detections of a gated-out source before the filter may switch to it [-]
    switch_detections: 25
    # largest target braking; a switch implying harder braking is refused [m/s^2]
    target_max_accel_mps2: 1.0
    # fused detections needed before the first estimate is published [-]
    init_detections: 10
    # time allowed to collect init_detections [s]
    init_window_s: 0.5
    # filter reset (estimate stops) after this long without a fused detection [s]
    reset_timeout_s: 1.0
    # length of the odometry history kept for stamp interpolation [s]
    odom_history_s: 1.0
    # no interpolation across odometry gaps longer than this [s]
    odom_max_gap_s: 0.1
    # frames up to this much newer than the newest odometry are processed [s]
    odom_max_extrapolation_s: 0.005
    # frames kept waiting for odometry that covers their stamp [-]
    max_pending_frames: 3
    # image older than this (node clock, honours use_sim_time) is stale; 0 disables [s]
    max_image_age_s: 0.5
    # lockstep simulation only (landing_run sets it): each frame's answer is held until odometry
    # stamped at or after image stamp - this has arrived; < 0 = answer at once (a vehicle) [s]
    lockstep_answer_slack_s: -1.0
    # Plausibility envelope (precland_common.core.envelope, the same bounds in every node):
    # /quad/odom beyond it is rejected (odom_implausible), an estimate beyond it is never published.
    # inputs with |x|, |y| or |z| beyond this are rejected (a broken estimate) [m]
    envelope.max_abs_position_m: 10000.0
    # vehicle speeds beyond this are rejected [m/s]
    envelope.max_speed_mps: 60.0
    # body rates beyond this are rejected [rad/s]
    envelope.max_body_rate_radps: 35.0
    # altitude setpoints below this are rejected (not used by the tracker) [m]
    envelope.min_altitude_m: -100.0
    # altitude setpoints above this are rejected (not used by the tracker) [m]
    envelope.max_altitude_m: 500.0
    # target estimates farther than this are rejected [m]
    envelope.max_target_distance_m: 100.0
    # prefix of this vehicle's frame ids ('uav1/': uav1/camera_optical, uav1/base_link; map is shared); the images' frame_id must carry it [-]
    frame_prefix: ""
