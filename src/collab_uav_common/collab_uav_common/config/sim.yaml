# collab_uav simulator: physics, AR.Drone 2.0 vehicles, load and sensors.
# SI units; world frame ENU (z up, z = 0 is the floor), body frames FLU. Read by
# collab_uav_sim.sim_config.load_sim_config(). Sources of every number: docs/simulator.md.
physics:
  gravity: 9.80665                # m/s^2
  control_period: 0.065           # s, one Simulation.step (paper §7.1 sample time)
  substeps: 4                     # RK4 steps per control period (16.25 ms each)
  baumgarte_frequency: 10.0       # rad/s, constraint stabilisation (plus projection every step)
  baumgarte_damping: 1.0
  wind:
    enabled: false
    mean: [0.0, 0.0, 0.0]         # m/s, world ENU
    gust_sigma: 0.3               # m/s, stationary std of each horizontal gust component
    gust_time_constant: 2.0       # s, first-order (Ornstein-Uhlenbeck) gust correlation time

vehicle:                          # AR.Drone 2.0 with indoor hull (every UAV unless overridden)
  mass: 0.42                      # kg (Parrot spec: 420 g with indoor hull, 380 g outdoor)
  inertia: [2.2e-3, 2.9e-3, 5.3e-3]   # kg m^2, body FLU principal moments (unverified identification)
  euler_angle_max: 0.20943952     # rad (12 deg), control:euler_angle_max
  control_vz_max: 0.7             # m/s, control:control_vz_max
  control_yaw: 1.7453293          # rad/s (100 deg/s), control:control_yaw
  vz_feedback_gain: 8.0           # 1/s, thrust PI loop on the inner-loop vertical speed: P gain
  vz_integral_gain: 16.0          # 1/s^2, its integral gain (carries the load; s^2+8s+16: w 4, zeta 1)
  drag: model                     # 'model': derived from the identified theta->u, phi->v TFs
  tilt_force_gain: model          # 'model' (matches the DevKit DC gain) or a number (1.0 = physical)
  takeoff_altitude: 1.0           # m, the firmware climbs to about 1 m and hovers
  takeoff_climb_rate: 0.5         # m/s
  landing_descent_rate: 0.4       # m/s
  emergency_tilt: 1.0             # rad, motors cut above this tilt (crash)
  inner_loop_model: ardrone_model # config/<name>.yaml for InnerLoopParams; '' = DevKit defaults

load:                             # light rigid carbon rod (Fig. 2: longer than the UAV separation)
  mass: 0.1                       # kg
  length: 4.0                     # m, along the load body x axis
  radius: 0.01                    # m, thin-walled tube
  initial_xy: [0.0, 0.0]          # m, world position of the load centre (height follows from the
                                  # flight state: UAVs on the floor or at takeoff_altitude, links vertical)
  initial_yaw: 0.0                # rad

uavs:                             # one entry per UAV (1..4); order = Simulation UAV index
  - name: front
    attachment: [1.75, 0.0, 0.0]  # m, rho_i in the load body frame
    link_length: 0.5              # m
    ultrasound_frequency: 25.0    # Hz (pic:ultrasound_freq 8 = 25 Hz, 7 = 22.22 Hz)
  - name: rear
    attachment: [-1.75, 0.0, 0.0]
    link_length: 0.5
    ultrasound_frequency: 22.22   # the paper set one UAV to another frequency (§7.1)

initial_flight_state: landed      # landed | hovering (hovering starts airborne at takeoff_altitude)

sensors:
  navdata_mode: period            # IMU rate. period: one navdata sample per 0.065 s control period,
                                  # at the period's time (the paper's DevKit polls navdata every
                                  # period; lockstep camera runs are then exact) | demo: 15 Hz, what
                                  # the drone sends with general:navdata_demo | full: 200 Hz
  imu:
    attitude_noise: 0.003         # rad, white, per axis
    attitude_bias_sigma: 0.005    # rad, constant per run (roll/pitch trim error)
    yaw_drift: 0.002              # rad/sqrt(s), yaw random walk (gyro integration)
    gyro_noise: 0.01              # rad/s
    gyro_bias_sigma: 0.005        # rad/s, constant per run
    accel_noise: 0.08             # m/s^2
    accel_bias_sigma: 0.1         # m/s^2, constant per run (datasheet: +-50 mg)
  optical_flow:
    rate_hz: 60.0                 # vertical camera frame rate
    noise: 0.03                   # m/s, white
    bias_initial_sigma: 0.02      # m/s
    bias_random_walk: 0.005       # m/s/sqrt(s)
    min_altitude: 0.15            # m, no valid flow below this height
  ultrasound:
    noise: 0.005                  # m
    min_range: 0.2                # m
    max_range: 6.0                # m
    interference: true            # cross-talk between UAVs on the same ultrasound frequency
    interference_probability: 0.15   # per sample and per other UAV on the same frequency
  battery:
    rate_hz: 1.0
    initial_percent: 100.0
    flight_endurance: 720.0       # s from 100 % to 0 % while airborne (about 12 min)
    idle_endurance: 7200.0        # s while landed
  mocap:
    period: 0.065                 # s (Qualisys at the control period, paper §7.1)
    position_noise: 0.001         # m
    attitude_noise: 0.002         # rad
  camera:                         # front camera frames (collab_uav_sim.camera_render, 640x360)
    centroid_sigma_px: 0.06       # px, per axis: RMS of (segmented blob centroid - projected
                                  # marker centre) over 6000 markers of 1000 frames rendered at
                                  # random poses around the 2.5 m geometry (+-15 cm, +-3 deg):
                                  # 0.059 / 0.061 px (0.058 px with the pixel noise off: mostly
                                  # rasterisation, a function of the pose). The fix error it
                                  # implies through the pose Jacobian matches the measured one
                                  # (0.062 / 0.057 px). Simulated missions pass it to
                                  # target_pose_estimator as pixel_sigma_px (target.yaml's 0.5 px
                                  # is the real camera's). Re-measured by a unit test
                                  # (tests/unit/test_observer_sim_in_loop.py); docs/estimation.md.
