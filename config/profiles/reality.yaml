# The reality profile of rover_sim (issue 13): the sensors as the real parts deliver them. Pass it
# after the node's own file:
#   ros2 run rover_sim rover_sim_node --ros-args --params-file config/rover_sim.yaml \
#       --params-file config/profiles/reality.yaml
# (installed: share/rover_sim/config/profiles/; the start script and the campaign: --profile).
# For rover_sim only: the tracker, planner and controller are never given these values.
# Each value's source; "assumed" where no datasheet or firmware gives a figure.
/**/rover_sim:  # any namespace: rclpy matches the key against the full node name
  ros__parameters:
    # /quad/odom_companion: the EKF output the tracker and planner get over MAVLink.
    # PX4's onboard MAVLink mode streams ODOMETRY and LOCAL_POSITION_NED at 30 Hz and
    # ATTITUDE_QUATERNION at 50 Hz (src/modules/mavlink/mavlink_main.cpp, configure_streams);
    # 40 Hz is the rate in that range that divides the 400 Hz step.
    companion_estimate.rate_hz: 40.0
    # Issue 13: the EKF output reaches the companion 10-30 ms late; the middle.
    companion_estimate.latency_s: 0.02
    # Issue 13: 0.1-0.3 m/s; below the GPS velocity noise the EKFs fuse (ArduPilot EKF3
    # EK3_VELNE_M_NSE 0.3 m/s, AP_NavEKF3.cpp; PX4 EKF2_GPS_V_NOISE 0.5 m/s, ekf2_params.c).
    companion_estimate.velocity_error_std_mps: 0.2
    # Assumed: the height is lidar/baro-aided, tighter than GPS's vertical velocity
    # (EK3_VELD_M_NSE 0.5 m/s).
    companion_estimate.vertical_velocity_error_std_mps: 0.1
    # Issue 13: velocity errors correlated over seconds.
    companion_estimate.velocity_error_time_constant_s: 2.0
    # Assumed: gives a 0.38 m stationary position error, of the order of the GPS position noise
    # the EKFs fuse (EK3_POSNE_M_NSE and EKF2_GPS_P_NOISE: 0.5 m).
    companion_estimate.position_correction_time_constant_s: 3.0
    # Assumed: the lidar, fused at its rate, pulls the height back faster (0.08 m std).
    companion_estimate.vertical_correction_time_constant_s: 1.0
    # Assumed (no published figure): a slowly varying tilt/heading error of half a degree.
    companion_estimate.attitude_error_std_deg: 0.5
    companion_estimate.attitude_error_time_constant_s: 5.0
    # /quad/imu as the tracker gets it on a vehicle: the bridge requests HIGHRES_IMU at 100 Hz
    # (config/mavros_bridge.yaml stream_rate_imu_hz), over the same MAVLink link as the EKF output
    # above, so as late. Each sample is the IMU at that instant (no averaging over the 10 ms:
    # conservative, the per-sample noise stays that of a 400 Hz sample).
    imu.rate_hz: 100.0
    imu.latency_s: 0.02
    # LidarLite v3 (Garmin, "Operation Manual and Technical Specifications"): ~4 ms per acquisition
    # (270 Hz typical), then the flight controller's MAVLink path to the companion as above.
    lidar.latency_s: 0.02
    # Assumed: 1 % spurious near returns (dust, the landing gear, the platform's edge).
    lidar.outlier_probability: 0.01
    # The manual: +-2.5 cm typical below 5 m, "nonlinearity present below 1 m" ...
    lidar.short_range_m: 1.0
    # ... without a figure. Assumed: up to twice that accuracy at zero range, reading long.
    lidar.short_range_bias_m: 0.05
    lidar.short_range_noise_std_m: 0.02
    # Issue 13: a Pixy sends no exposure time, so the companion stamps frames on arrival, 20-60 ms
    # after the exposure (the camera timing model: core/camera.py, README "Camera timing").
    camera.stamp_on_arrival: true
    camera.latency_s: 0.04
    camera.latency_per_landing_spread_s: 0.02
    # ArduPilot polls the IR-LOCK at 50 Hz (libraries/AP_IRLock/AP_IRLock_I2C.cpp,
    # register_periodic_callback(20000, ...)): a frame waits 0-20 ms for the next poll.
    camera.latency_jitter_s: 0.01
    # Assumed: the companion's load changes slowly.
    camera.latency_drift_std_s: 0.005
    camera.latency_drift_time_constant_s: 30.0
    # Optics (core/camera.py docstring). Lens: ArduPilot's characterisation of the IR-LOCK with its
    # standard lens (libraries/AP_IRLock/AP_IRLock_I2C.cpp, pixel_to_1M_plane: undistorted =
    # distorted / (1 - 4.43e-6 du^2 - 4.79e-6 dv^2), du, dv in pixels from the centre: the corners
    # 16 % nearer the centre than a pinhole images them), fitted in this camera's intrinsics over
    # the image (0.35 px rms). These are also the calibrated coefficients CameraInfo carries.
    camera.distortion: [-0.36, 0.18, 0.0, 0.0, 0.0]
    # Assumed: 5 ms. No exposure is published for the Pixy's OV9715 under IR-LOCK firmware; at
    # 50 fps it is at most 20 ms, and a bright beacon behind the IR filter needs a few ms.
    camera.exposure_s: 0.005
    # A Pixy sends blocks, not images: integer centre and size by the firmware's rules
    # (charmedlabs/pixy src/common/src/blobs.cpp), pixy_threshold_dn at 40 (assumed: the tracker's
    # threshold). pixy_min_area_px: IR-LOCK's own firmware setting is not published; the generic
    # Pixy default "Min block area" of 20 px (src/device/main_m4/src/conncomp.cpp) hides this
    # simulator's beacon beyond 4.5 m, where IR-LOCK sees its beacon at 15 m (../shared/ANCHORS.md).
    # Assumed: 2 px, the tracker's own minimum: seen to 10-12 m (the firmware's three-row rule).
    camera.pixy_blocks: true
    camera.pixy_min_area_px: 2
    # Sun glints. Assumed (no published rate; three of the paper's five flights were by day): one
    # a second somewhere in a 6 m square under the vehicle (most fall outside the view), a quarter
    # of them on the platform top; each as bright as the beacon at the same distance, lasting
    # 0.1 s (a curved or rippled surface reflects the sun over a few degrees, which the view of a
    # vehicle 3 m up moving at 2 m/s sweeps in about that time).
    camera.glint_rate_hz: 1.0
    camera.glint_duration_s: 0.1
    camera.glint_flux_dn_at_1m: 60000.0
    camera.glint_area_m: 6.0
    camera.glint_platform_fraction: 0.25
    # Calibration error, drawn per landing; the tracker keeps the nominal camera (issue 13 item 3).
    # Assumed: a hand-measured bracket is good to about a degree (issue 13: 1.5 deg cost +3.7 cm).
    calibration.mount_spread_deg: 1.0
    # Issue 13: 2 % focal length.
    calibration.focal_spread_frac: 0.02
    # Assumed: a Pixy is used with the principal point at the image centre; a lens seated a few
    # hundredths of a millimetre off centre moves it by a few pixels.
    calibration.principal_point_spread_px: 5.0
    # Assumed: users take a generic calibration (as ArduPilot's above) for their lens, which varies
    # from lens to lens and with its focus; +-0.03 on k1 moves the corners by ~2 % of the radius.
    calibration.distortion_k1_spread: 0.03
    # Model mismatch, drawn per landing; the controller keeps its own vehicle parameters.
    # Issue 13: mass +-10 %, inertia +-20 %, motor time constant +-30 %.
    mismatch.mass_spread_frac: 0.1
    mismatch.inertia_spread_frac: 0.2
    mismatch.motor_time_constant_spread_frac: 0.3
    # Assumed: propeller and ESC variation of the static thrust at full command.
    mismatch.thrust_gain_spread_frac: 0.05
    # Assumed: ArduCopter linearises thrust with MOT_THST_EXPO 0.65 by default while fitted values
    # of real propulsion sets range roughly 0.5-0.8: a +-0.15 error of the linearisation.
    mismatch.thrust_expo_spread: 0.15
    # Assumed: a 4S LiPo sags ~0.1 V per cell over a few minutes of hover; thrust at a fixed
    # command goes with voltage squared: ~2 % per minute.
    plant.battery_sag_per_min: 0.02
    # Ground effect: the Cheeseman-Bennett ratio 1 / (1 - (R / 4z)^2) (Cheeseman & Bennett 1955,
    # ARC R&M 3021; the single-rotor model, held below z = R/2), the controller not told.
    plant.ground_effect: 1.0
    # Table 2 names no propeller. Assumed: 10-inch propellers (R = 0.127 m), what a 450-class frame
    # (0.225 m arms, Table 2) carries for a 2.7 kg vehicle.
    plant.rotor_radius_m: 0.127
    # Assumed: on a 450-class frame with its landing gear the propellers turn ~0.15 m above the feet.
    plant.rotor_plane_height_m: 0.15
    # The platform on a driven rover, drawn per landing (roll, pitch, vertical vibration). No
    # measurement of the paper's rover exists. Assumed: a small rover (Table 4: 0.25 m wheelbase)
    # driven at 2 m/s on grass or asphalt rocks its deck on its suspension by 2-3 deg at ~1 Hz
    # (bounded at 3 deg, ~1.2 deg RMS per axis) ...
    platform.tilt_amplitude_deg: 3.0
    platform.tilt_frequency_hz: 1.0
    # ... and its plate vibrates by a few mm at 10-30 Hz (wheels, drive train, ground texture).
    # Assumed: 2 mm at 10 Hz, 0.8 g peak; above 1 g (2 mm at 20 Hz is 3.2 g) a vehicle resting on
    # its gear would leave the plate every cycle, which the contact model does not follow (refused).
    platform.vibration_amplitude_m: 0.002
    platform.vibration_hz: 10.0
    # The paper's rover "can be controlled remotely through a radio transmitter" (Section IV-B-2): a
    # person drives it, and changes its speed in throttle steps, not in a smooth sinusoid. Assumed:
    # one step every ~5 s on average (Poisson), the command then within +-0.5 m/s of the 2 m/s
    # schedule ...
    rover.throttle_step_rate_hz: 0.2
    rover.throttle_step_mps: 0.5
    # ... followed at 2 m/s^2: a small electric car-like rover's few m/s^2 (0-2 m/s in 1 s).
    rover.accel_max_mps2: 2.0
