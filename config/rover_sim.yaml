# rover_sim_node parameters (every one; defaults = the core dataclasses).
# Override any of them on the command line: --ros-args -p rover.speed_mps:=4.0
/**/rover_sim:  # any namespace: rclpy matches the key against the full node name
  ros__parameters:
    # --- node / scenario
    mode: 'lockstep'
    lockstep_barriers: ['visible', 'setpoint', 'wrench']
    lockstep_timeout_s: 3.0
    lockstep_resend_s: 0.5
    lockstep_pause_at_s: -1.0
    lockstep_startup_timeout_s: 10.0
    lockstep_wait_for: ['wrench']
    lockstep_startup_settle_s: 0.5
    lockstep_wait_for_clock_readers: 0
    setpoint_rate_hz: 100.0
    clock_rate_hz: 0.0
    duration_s: 0.0
    finish_after_rest_s: -1.0
    publish_ground_truth: true
    realtime_max_catchup_steps: 40
    linger_s: 10.0
    frame_prefix: ""
    # --- plant
    plant.vehicle.mass_kg: 2.68
    plant.vehicle.inertia_x_kgm2: 0.0175
    plant.vehicle.inertia_y_kgm2: 0.014
    plant.vehicle.inertia_z_kgm2: 0.0223
    plant.vehicle.arm_length_m: 0.225
    plant.vehicle.force_to_torque_m: 0.016
    plant.vehicle.motor_force_min_n: 0.0
    plant.vehicle.motor_force_max_n: 14.0
    plant.motor_time_constant_s: 0.03
    plant.linear_drag_per_s: 0.1
    plant.physics_rate_hz: 400.0
    plant.control_rate_hz: 400.0
    plant.crash_speed_mps: 3.0
    plant.tip_over_tilt_deg: 35.0
    plant.crash_slip_speed_mps: 2.5
    plant.side_impact_depth_m: 0.03
    # The rotors as they are (1, 0, 0: exactly the commanded force; the reality profile draws them).
    plant.thrust_gain: 1.0
    plant.thrust_expo: 0.0
    plant.battery_sag_per_min: 0.0
    # Ground effect (0: off; 1: the Cheeseman-Bennett ratio, rotor radius and rotor-plane height below).
    plant.ground_effect: 0.0
    plant.rotor_radius_m: 0.127
    plant.rotor_plane_height_m: 0.15
    # --- rover
    rover.wheelbase_m: 0.25
    rover.speed_mps: 2.0
    rover.speed_variation_mps: 0.2
    rover.speed_period_s: 7.0
    rover.leg_length_min_m: 15.0
    rover.leg_length_max_m: 30.0
    rover.turn_angle_min_deg: 20.0
    rover.turn_angle_max_deg: 60.0
    rover.turn_steering_deg: 4.0
    rover.max_steering_deg: 30.0
    rover.turn_lateral_accel_max_mps2: 1.5
    rover.platform_length_m: 0.95
    rover.platform_width_m: 0.75
    rover.platform_height_m: 0.2
    rover.platform_offset_x_m: 0.125
    rover.initial_x_m: 0.0
    rover.initial_y_m: 0.0
    rover.initial_heading_deg: 0.0
    rover.straight_only: false
    # Throttle steps of a human driver (rate or step 0: off, the speed is the sinusoid alone).
    rover.throttle_step_rate_hz: 0.0
    rover.throttle_step_mps: 0.0
    rover.accel_max_mps2: 2.0
    # --- platform (motion of the platform top, drawn per landing; 0 amplitudes: rigid and level)
    platform.tilt_amplitude_deg: 0.0
    platform.tilt_frequency_hz: 1.0
    platform.vibration_amplitude_m: 0.0
    platform.vibration_hz: 20.0
    # --- wind
    wind.enabled: false
    wind.mean_speed_mps: 0.0
    wind.mean_direction_deg: 0.0
    wind.turbulence_std_mps: 0.5
    wind.turbulence_time_constant_s: 2.0
    wind.gust_rate_per_s: 0.05
    wind.gust_peak_mps: 2.0
    wind.gust_duration_s: 2.0
    # --- paper_disturbance
    paper_disturbance.enabled: false
    paper_disturbance.noise_std_z_mps2: 0.05
    paper_disturbance.noise_std_att_radps2: 0.02
    # --- imu
    imu.rate_hz: 400.0
    imu.accel_noise_std_mps2: 0.02
    imu.accel_bias_std_mps2: 0.05
    imu.gyro_noise_std_radps: 0.002
    imu.gyro_bias_std_radps: 0.002
    imu.latency_s: 0.0
    # --- estimate
    estimate.horizontal_drift_std_m: 0.5
    estimate.horizontal_drift_time_constant_s: 60.0
    estimate.horizontal_noise_std_m: 0.02
    estimate.vertical_drift_std_m: 0.03
    estimate.vertical_drift_time_constant_s: 30.0
    estimate.vertical_noise_std_m: 0.01
    estimate.velocity_noise_std_mps: 0.05
    estimate.velocity_noise_time_constant_s: 0.2
    estimate.attitude_noise_std_deg: 0.3
    estimate.attitude_noise_time_constant_s: 0.5
    estimate.rate_noise_std_radps: 0.003
    estimate.rate_bias_std_radps: 0.001
    estimate.latency_s: 0.0
    # --- companion_estimate (/quad/odom_companion; these defaults: the same stream as /quad/odom)
    companion_estimate.rate_hz: 400.0
    companion_estimate.latency_s: 0.0
    companion_estimate.velocity_error_std_mps: 0.0
    companion_estimate.vertical_velocity_error_std_mps: 0.0
    companion_estimate.velocity_error_time_constant_s: 2.0
    companion_estimate.position_correction_time_constant_s: 3.0
    companion_estimate.vertical_correction_time_constant_s: 1.0
    companion_estimate.attitude_error_std_deg: 0.0
    companion_estimate.attitude_error_time_constant_s: 5.0
    # --- lidar
    lidar.rate_hz: 100.0
    lidar.noise_std_m: 0.02
    lidar.min_range_m: 0.0
    lidar.max_range_m: 40.0
    lidar.latency_s: 0.0
    lidar.field_of_view_rad: 0.008
    lidar.outlier_probability: 0.0
    lidar.short_range_m: 1.0
    lidar.short_range_bias_m: 0.0
    lidar.short_range_noise_std_m: 0.0
    # --- camera
    camera.rate_hz: 50.0
    camera.width_px: 320
    camera.height_px: 200
    camera.fx_px: 277.1281292110204
    camera.fy_px: 317.15948023632126
    camera.cx_px: 159.5
    camera.cy_px: 99.5
    camera.latency_s: 0.02
    camera.stamp_on_arrival: false     # true: stamp = delivery (Pixy via a companion), see README
    camera.latency_per_landing_spread_s: 0.0  # per landing, uniform +- this (issue 13: 0.02)
    camera.latency_jitter_s: 0.0       # uniform +- this per frame (Pixy polled at 50 Hz: 0.01)
    camera.latency_drift_std_s: 0.0
    camera.latency_drift_time_constant_s: 30.0
    camera.mount_offset_B_m: [0.0, 0.0, -0.05]
    camera.mount_R_BC: [0.0, -1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0]
    camera.beacon_radius_m: 0.02
    camera.beacon_flux_dn_at_1m: 60000.0
    camera.blob_min_sigma_px: 0.8
    camera.background_dn: 8.0
    camera.noise_std_dn: 2.0
    camera.noise_bank_frames: 4
    camera.distractor_count: 0
    camera.beacon_enabled: true
    camera.occlusion_start_s: -1.0     # hide the beacon from this sim time (< 0: never) ...
    camera.occlusion_duration_s: 0.0   # ... for this long
    camera.distractor_area_m: 30.0
    camera.distractor_flux_dn_at_1m: 40000.0
    # Optics (core/camera.py docstring; all off: a sharp, undistorted image; reality profile).
    camera.distortion: [0.0, 0.0, 0.0, 0.0, 0.0]  # plumb_bob k1, k2, p1, p2, k3: the calibrated lens
    camera.exposure_s: 0.0             # motion blur over +- half this around the frame's instant
    camera.pixy_blocks: false          # true: publish the Pixy's integer blocks as the image
    camera.pixy_threshold_dn: 40
    camera.pixy_min_area_px: 20        # Pixy firmware default "Min block area"
    camera.glint_rate_hz: 0.0          # transient sun glints per second (Poisson)
    camera.glint_duration_s: 0.1
    camera.glint_flux_dn_at_1m: 60000.0
    camera.glint_area_m: 6.0
    camera.glint_platform_fraction: 0.25
    # --- rover_gps
    rover_gps.rate_hz: 5.0
    rover_gps.drift_std_m: 1.0
    rover_gps.drift_time_constant_s: 60.0
    rover_gps.noise_std_m: 0.3
    rover_gps.vertical_noise_std_m: 0.5
    rover_gps.latency_s: 0.2
    # --- node / scenario
    # Drawn once per landing and never told to the tracker or controller (0: none; reality profile).
    calibration.mount_spread_deg: 0.0
    calibration.focal_spread_frac: 0.0
    calibration.principal_point_spread_px: 0.0
    calibration.distortion_k1_spread: 0.0
    mismatch.mass_spread_frac: 0.0
    mismatch.inertia_spread_frac: 0.0
    mismatch.motor_time_constant_spread_frac: 0.0
    mismatch.thrust_gain_spread_frac: 0.0
    mismatch.thrust_expo_spread: 0.0
    truth_rate_hz: 100.0
    seed: 1
    initial_x_m: -6.0
    initial_y_m: 0.0
    initial_z_m: 0.0
    initial_yaw_deg: 0.0
    use_sim_time: false
