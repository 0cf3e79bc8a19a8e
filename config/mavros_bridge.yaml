# mavros_bridge_node: MAVLink link to a PX4 / ArduPilot flight controller.
# Units are in the names; see src/mavros_bridge/README.md for every parameter.
/**/mavros_bridge:  # any namespace: rclpy matches the key against the full node name
  ros__parameters:
    # Link. PX4 SITL: udpin:0.0.0.0:14540. ArduPilot SITL: tcp:127.0.0.1:5762 or udpin:0.0.0.0:14550.
    # Telemetry radio / USB / TELEM2 UART: serial:/dev/ttyACM0:921600 (needs pyserial).
    connection_url: "udpin:0.0.0.0:14540"
    serial_baud: 921600
    system_id: 1
    component_id: 191            # MAV_COMP_ID_ONBOARD_COMPUTER
    target_system_id: 0          # 0: lock on to the first autopilot heartbeat
    target_component_id: 1
    heartbeat_rate_hz: 1.0
    link_timeout_s: 3.0
    poll_rate_hz: 50.0
    # MAVLink 2 signing: key file with 64 hex digits, 32 raw bytes or a passphrase (SHA-256).
    signing_key_file: ""
    signing_link_id: 0
    signing_accept_unsigned: false
    # Telemetry.
    telemetry_timeout_s: 0.5
    range_field_of_view_rad: 0.05
    range_noise_std_m: 0.02      # the rangefinder's 1-sigma noise: /quad/range variance = its square (0 = unknown)
    # This vehicle's frame ids: 'uav1/' -> /quad/odom and /tf map -> uav1/base_link, /quad/range in
    # uav1/lidar_link, inputs expected in uav1/base_link, uav1/quad_enu (map is shared). Read-only.
    frame_prefix: ""
    # Plausibility: telemetry and inputs beyond these are rejected and counted (not flight limits).
    envelope:
      max_abs_position_m: 10000.0  # |x|, |y|, |z| of positions (FCU local frame, map)
      max_speed_mps: 60.0
      max_body_rate_radps: 35.0    # also the IMU gyro bound
      min_altitude_m: -100.0       # altitude setpoints
      max_altitude_m: 500.0
      max_target_distance_m: 100.0 # /landing_target/odom
    telemetry_max_accel_mps2: 160.0  # IMU specific force per axis (~16 g)
    telemetry_max_range_m: 200.0     # downward range readings
    # FCU time -> ROS time: bound of one sample, time to confirm an FCU clock step.
    time_outlier_s: 0.05
    time_step_confirm_s: 1.0
    stream_rate_attitude_hz: 100.0
    stream_rate_position_hz: 50.0
    stream_rate_imu_hz: 100.0
    stream_rate_range_hz: 20.0
    # Each stream is requested (SET_MESSAGE_INTERVAL) until the FCU acknowledges it, again after a
    # back-off when refused or unanswered, and again when it falls silent (FCU reboot, lost request).
    stream_retry_initial_s: 1.0
    stream_retry_max_s: 10.0
    stream_silence_periods: 5.0  # periods without a message = silent
    stream_silence_min_s: 1.0
    # SET_ATTITUDE_TARGET stream.
    setpoint_rate_hz: 50.0
    setpoint_timeout_s: 0.2
    thrust_mode: "auto"          # auto: normalized on PX4, climb_rate on ArduCopter
    hover_thrust_n: 26.2908      # 2.68 kg * 9.81 m/s^2 (Table 2)
    hover_throttle: 0.5          # = MPC_THR_HOVER (PX4) or MOT_THST_HOVER (ArduCopter)
    climb_rate_gain_per_s: 1.0
    max_climb_rate_mps: 2.5      # = ArduCopter WPNAV_SPEED_UP / 100
    max_descent_rate_mps: 1.5    # = ArduCopter WPNAV_SPEED_DN / 100
    max_thrust_n: 56.0           # /quad/wrench_cmd u1 beyond this (4 x 14 N motors) is rejected
    # Stale input while the FCU flies our setpoints: level attitude + zero climb for up to
    # failsafe_level_s, and the mode of failsafe_action (hold: BRAKE / AUTO.LOITER; land; level; none).
    failsafe_action: "hold"
    failsafe_level_s: 1.0
    # LANDING_TARGET.
    landing_target_frame: "auto" # auto: local_ned on PX4, body_frd on ArduPilot
    landing_target_max_age_s: 0.5
    # Arm / mode services.
    command_ack_timeout_s: 2.0
    command_reason_wait_s: 0.5   # a refused arm/mode waits this long for the FCU's STATUSTEXT reason
    offboard_mode: ""            # "" = OFFBOARD (PX4) / GUIDED_NOGPS (ArduCopter)
    land_mode: ""                # "" = PRECLAND (PX4) / LAND (ArduCopter)
    hold_mode: ""                # "" = LOITER (PX4) / BRAKE (ArduCopter)
