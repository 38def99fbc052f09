# Parameters of the front UAV LQR position autopilot (collab_uav_control front_autopilot).
# Use: front_autopilot --ros-args -r __ns:=/front --params-file config/front_autopilot.yaml
# Write floats with a decimal point (3.0, not 3); the node accepts integers for floats anyway.
/**/front_autopilot:
  ros__parameters:
    state_source: mocap          # odom (on-board state estimator) or mocap (motion capture)
    mocap_topic: /mocap/front/pose
    control_period_s: 0.065      # paper section 7.1
    input_timeout_s: 0.4         # stale state (steady clock) → hover
    reference_filter_tau_s: [0.0, 0.0, 0.0, 0.0]   # intermediary filters x, y, z, yaw (section 7.3); 0 = off
    yaw_gain: 1.0
    mocap_velocity_tau_s: 0.1
    model_file: ''               # empty: the packaged config/ardrone_model.yaml
    lqr_file: ''                 # empty: the packaged config/lqr.yaml (Tables 1 and 2)
    diagnostics_period_s: 1.0
    # DDS deadline on the state inputs (case 16): a miss marks the input stale at once.
    # Every publisher of this project offers 0.1 s; a third-party motion-capture driver that
    # offers no deadline is incompatible (an ERROR in /diagnostics): set 0.0 for it.
    input_deadline_s: 0.4
