# Parameters of the per-UAV state estimator (collab_uav_estimation state_estimator).
# Use: state_estimator --ros-args -r __ns:=/front --params-file config/state_estimator.yaml
# Filter noise levels live in config/estimation.yaml (section state, vertical).
/**/state_estimator:
  ros__parameters:
    trigger: clock               # clock: one odom per /clock period (simulation); timer: real flights
    control_period_s: 0.065      # s, = estimation.yaml state.control_period
    initial_position_m: [0.0, 0.0, 0.0]   # m, map; the mission sets the UAV's start position
    publish_prior: true          # publish the prior until the first IMU sample (lockstep t = 0)
    mocap_topic: ''              # '' = dead reckoning (paper 7.4); /mocap/<ns>/pose to fuse it
    estimation_file: ''
    model_file: ''
    diagnostics_period_s: 1.0
