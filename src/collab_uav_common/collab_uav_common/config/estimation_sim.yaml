# Estimation filter parameters for SIMULATED flights: config/estimation.yaml with the relative
# observer tuned to the simulator's sensor models (config/sim.yaml). Simulated missions use it
# (collab_uav_tools.specs.estimation passes estimation_file); real drones use
# config/estimation.yaml. Only the keys listed in tests/unit/test_estimation_files.py may differ
# from estimation.yaml (that test keeps the two files from drifting apart).
# Plain nested mapping, one section per filter; every key is optional (the dataclass default
# applies) and an unknown key is an error. Noise levels are standard deviations, SI units.
# Design, equations and tuning: docs/estimation.md.

# Vertical complementary filter: sonar + accelerometer (reference vision_filters.md §4.2).
vertical:
  imu_period: 0.005            # s, IMU prediction period (navdata 200 Hz)
  sonar_period: 0.04           # s, sonar update period (25 Hz); gains are designed for it
  accel_noise_std: 0.1         # m/s^2 per IMU sample
  accel_bias_walk_std: 0.005   # m/s^2/sqrt(s)
  sonar_noise_std: 0.02        # m
  jump_threshold: 0.15         # m, a faster change is a floor/obstacle change (tum_ardrone)
  jump_window: 0.06            # s, jump test against the previous sample within this time
  reanchor_samples: 5          # samples after a floor change averaged into the new datum
  max_vertical_speed: 2.0      # m/s, widens the jump test after a gap
  min_range: 0.05              # m
  max_range: 6.0               # m
  max_tilt: 0.6                # rad
  initial_velocity_std: 0.5    # m/s
  initial_bias_std: 0.3        # m/s^2
  gravity: 9.80665             # m/s^2
  max_gap: 1.0                 # s
  kalman_gain_variance_ratio: 4.0

# Per-axis Kalman filters at the control period (paper Sec. 7.1), fed to the LQRs.
state:
  control_period: 0.065        # s
  input_noise_std: 0.05        # normalised command
  position_process_std: 0.01   # m/sqrt(s)
  velocity_process_std: 0.2    # m/s/sqrt(s)
  angle_process_std: 0.05      # rad/sqrt(s)
  rate_process_std: 0.5        # rad/s/sqrt(s)
  velocity_noise_std: 0.05     # m/s, optical flow
  angle_noise_std: 0.005       # rad, IMU roll/pitch
  rate_noise_std: 0.02         # rad/s, gyro
  height_noise_std: 0.02       # m, vertical filter height
  vertical_velocity_noise_std: 0.05  # m/s, vertical filter velocity
  position_noise_std: 0.01     # m, motion capture (only when fused)
  yaw_noise_std: 0.02          # rad, reported yaw variance
  initial_position_std: 0.05   # m
  max_gap: 1.0                 # s

# Relative position observer, paper eqs 26-28 (reference vision_filters.md §3.2), docs/estimation.md §2.
# Values match the simulator's sensor models (config/sim.yaml) at 2.5 m.
relative_position:
  input_period: 0.0166666667   # s, optical-flow prediction period (sim: 60 Hz)
  fix_period: 0.0333333333     # s, camera period the steady-state gains are designed for
  input_noise_std: 0.03        # m/s per flow sample (sim optical_flow.noise)
  # Steady-state gains (eq 27, DARE): designed for these two values.
  bias_walk_std: 0.2           # m/s/sqrt(s): a leader step changes its velocity by 0.14 m/s in 0.7 s
  measurement_noise_std: 0.01  # m: 5x the sim RPnP x/y error at 2.5 m (1.4/2.1 mm), margin for 2 cm fixes
  # Reported covariance: Joseph form for the gain used, with the noise that really drives it.
  yaw_rate_noise_density: 0.00255  # rad/sqrt(s): gyro 0.01 rad/s held 0.065 s (sim imu, period mode)
  fix_covariance_scale: 1.0    # the pipeline covariance is used as it comes (calibrate pose.pixel_sigma_px)
  fix_correlated_fraction: 0.7 # RPnP error is pose-dependent (marker rasterisation): lag-1 autocorr. 0.7
  adaptive_bias_noise: true    # innovation covariance matching of the bias walk (leader manoeuvres)
  bias_walk_rest_std: 0.01     # m/s/sqrt(s), flow-bias drift (sim 0.005) and hover jitter
  adaptation_time_constant: 0.3  # s
  max_bias_walk_std: 2.0       # m/s/sqrt(s)
  initial_bias_std: 0.5        # m/s
  latency: 0.1                 # s (informative: fixes carry their image stamp)
  latency_compensation: true
  buffer_duration: 0.5         # s
  degraded_timeout: 0.1        # s
  gate_probability: 0.999
  reacquire_count: 5
  reacquire_spread: 0.25       # m
  kalman_gain_variance_ratio: 4.0
  wrap_angle: false

# Relative yaw observer (same structure; gyro input, RPnP yaw measurement, small gain).
relative_yaw:
  input_period: 0.0333333333
  fix_period: 0.0333333333
  input_noise_std: 0.02        # rad/s per gyro sample
  bias_walk_std: 0.05          # rad/s/sqrt(s), leader yaw accelerations + gyro bias
  measurement_noise_std: 0.1396263402  # rad (8 deg): RPnP yaw of a small planar target
  initial_bias_std: 0.3        # rad/s
  latency: 0.1
  latency_compensation: true
  buffer_duration: 0.5
  degraded_timeout: 0.1
  gate_probability: 0.999
  reacquire_count: 5
  reacquire_spread: 0.2617993878  # rad (15 deg)
  kalman_gain_variance_ratio: 4.0
  wrap_angle: true

# Relative height = front height - rear height (both vertical filters), low-passed.
relative_height:
  time_constant: 0.2           # s
  height_noise_std: 0.03       # m
  vertical_velocity_noise_std: 0.05  # m/s
  max_gap: 1.0                 # s
