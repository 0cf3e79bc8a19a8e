# The ideal profile of rover_sim: the reality profile's parameters at their defaults (those of
# config/rover_sim.yaml): the state estimate at 400 Hz without latency for every node, a lidar
# without outliers or short-range error, images stamped at their exposure.
#   ros2 run rover_sim rover_sim_node --ros-args --params-file config/rover_sim.yaml \
#       --params-file config/profiles/ideal.yaml
# (installed: share/rover_sim/config/profiles/). For rover_sim only: the tracker, planner and
# controller are never given these values.
/**/rover_sim:  # any namespace: rclpy matches the key against the full node name
  ros__parameters:
    companion_estimate.rate_hz: 400.0
    companion_estimate.latency_s: 0.0
    companion_estimate.velocity_error_std_mps: 0.0
    companion_estimate.vertical_velocity_error_std_mps: 0.0
    companion_estimate.velocity_error_time_constant_s: 2.0
    companion_estimate.position_correction_time_constant_s: 3.0
    companion_estimate.vertical_correction_time_constant_s: 1.0
    companion_estimate.attitude_error_std_deg: 0.0
    companion_estimate.attitude_error_time_constant_s: 5.0
    imu.rate_hz: 400.0
    imu.latency_s: 0.0
    lidar.latency_s: 0.0
    lidar.outlier_probability: 0.0
    lidar.short_range_m: 1.0
    lidar.short_range_bias_m: 0.0
    lidar.short_range_noise_std_m: 0.0
    camera.stamp_on_arrival: false
    camera.latency_s: 0.02
    camera.latency_per_landing_spread_s: 0.0
    camera.latency_jitter_s: 0.0
    camera.latency_drift_std_s: 0.0
    camera.latency_drift_time_constant_s: 30.0
    # Optics: no distortion, no blur, images instead of Pixy blocks, no sun glints.
    camera.distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
    camera.exposure_s: 0.0
    camera.pixy_blocks: false
    camera.pixy_min_area_px: 20
    camera.glint_rate_hz: 0.0
    camera.glint_duration_s: 0.1
    camera.glint_flux_dn_at_1m: 60000.0
    camera.glint_area_m: 6.0
    camera.glint_platform_fraction: 0.25
    # Calibration error and model mismatch: none (the estimators are told the truth).
    calibration.mount_spread_deg: 0.0
    calibration.focal_spread_frac: 0.0
    calibration.principal_point_spread_px: 0.0
    calibration.distortion_k1_spread: 0.0
    mismatch.mass_spread_frac: 0.0
    mismatch.inertia_spread_frac: 0.0
    mismatch.motor_time_constant_spread_frac: 0.0
    mismatch.thrust_gain_spread_frac: 0.0
    mismatch.thrust_expo_spread: 0.0
    plant.battery_sag_per_min: 0.0
    # No ground effect (the rotor geometry is then unused).
    plant.ground_effect: 0.0
    plant.rotor_radius_m: 0.127
    plant.rotor_plane_height_m: 0.15
    # A rigid, level platform.
    platform.tilt_amplitude_deg: 0.0
    platform.tilt_frequency_hz: 1.0
    platform.vibration_amplitude_m: 0.0
    platform.vibration_hz: 20.0
    # No throttle steps: the sinusoidal speed alone.
    rover.throttle_step_rate_hz: 0.0
    rover.throttle_step_mps: 0.0
    rover.accel_max_mps2: 2.0
