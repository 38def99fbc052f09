# Parameters of the rear UAV relative-position LQR (collab_uav_control rear_controller).
# Use: rear_controller --ros-args -r __ns:=/rear --params-file config/rear_controller.yaml
/**/rear_controller:
  ros__parameters:
    state_source: mocap          # camera (on-board relative observer) or mocap (motion capture)
    front_mocap_topic: /mocap/front/pose
    rear_mocap_topic: /mocap/rear/pose
    relative_reference_m: [3.5, 0.0, 0.0]   # until rear/relative_reference gives one (section 7.1)
    control_period_s: 0.065
    input_timeout_s: 0.4          # stale state (steady clock) → hover; <= 0.5 s with the 20 ms check (case 18)
    reference_filter_tau_s: [0.0, 0.0, 0.0]
    yaw_gain: 1.0                # K_psi of eq. (25)
    mocap_velocity_tau_s: 0.1
    mocap_max_skew_s: 0.001
    model_file: ''
    lqr_file: ''
    diagnostics_period_s: 1.0
    # DDS deadline on the state inputs (case 16): a miss marks the input stale at once.
    # Every publisher of this project offers 0.1 s; a third-party motion-capture driver that
    # offers no deadline is incompatible (an ERROR in /diagnostics): set 0.0 for it.
    input_deadline_s: 0.4
