# dob_controller_node parameters. Values equal the core defaults; every name
# is documented in src/dob_controller/README.md. Channel order of every
# 4-vector: [z, roll, pitch, yaw].
/**/dob_controller:  # any namespace: rclpy matches the key against the full node name
  ros__parameters:
    controller: dob            # dob | pid (baseline)
    rate_hz: 400.0             # control rate = observer step; Gamma / rate_hz must stay < 1
    state_timeout_s: 0.1       # no valid /quad/odom for this long: stop commanding
    setpoint_timeout_s: 0.5    # no setpoint for this long: hold level attitude + last altitude
    setpoint_max_tilt_deg: 45.0
    frame_prefix: ""           # this vehicle's frame ids: 'uav1/' -> uav1/base_link, uav1/dob_channels (map is shared); read-only
    vehicle:                   # Table 2 of the paper + motor limits
      mass_kg: 2.68
      inertia_x_kgm2: 0.0175
      inertia_y_kgm2: 0.0140
      inertia_z_kgm2: 0.0223
      arm_length_m: 0.225
      force_to_torque_m: 0.016
      motor_force_min_n: 0.0
      motor_force_max_n: 14.0
    dob:
      lambda_per_s: [1.0, 4.0, 4.0, 4.0]
      k_per_s: [10.0, 20.0, 20.0, 20.0]
      gamma_per_s: [60.0, 120.0, 120.0, 120.0]
      normalisation: per_channel     # per_channel | vector (eq. (13) as printed)
      attitude_model: rigid_body     # rigid_body | paper (eq. (3))
      actuator_lag_s: 0.03           # rotor lag modelled by the observer; 0 = paper
      disturbance_filter_hz: [2.0, 0.0, 0.0, 0.0]  # low-pass of the d_hat the law cancels (Hz); 0 = paper. z: u1 noise 3.3 -> ~1 N RMS > 5 Hz (issue 14)
    pid:
      angle_p_per_s: [1.0, 6.5, 6.5, 2.8]
      rate_p_per_s: [4.0, 25.0, 25.0, 15.0]
      rate_i_per_s2: [2.0, 20.0, 20.0, 10.0]
      rate_d: [0.0, 0.3, 0.3, 0.0]
      integrator_limit: [3.0, 5.0, 5.0, 3.0]
    reference:
      bandwidth_radps: [4.8, 40.0, 40.0, 20.0]  # z tuned with the planner's descent (README, tuning)
    envelope:                  # inputs outside these bounds are rejected (a broken sensor, not flight)
      max_abs_position_m: 10000.0
      max_speed_mps: 60.0
      max_body_rate_radps: 35.0
      min_altitude_m: -100.0
      max_altitude_m: 500.0
      max_target_distance_m: 100.0
