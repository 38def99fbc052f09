# Parameters of the formation safety supervisor (collab_uav_control safety_supervisor).
# Use: safety_supervisor --ros-args --params-file config/safety_supervisor.yaml
# Thresholds and escalation: docs/safety.md. Times are seconds on the steady clock.
/**/safety_supervisor:
  ros__parameters:
    # --- which checks act (false: the check is reported but never changes the action)
    estimator_enabled: true      # set false in motion-capture mode (no relative estimator)
    partner_enabled: true
    liveliness_enabled: true
    battery_enabled: true
    emergency_enabled: true
    link_enabled: true
    separation_enabled: true
    geofence_enabled: true
    tilt_enabled: true
    security_enabled: true       # the bridge's SECURITY alarm (uncommanded drone state, case 23)
    # --- timing
    startup_grace_s: 5.0         # never-received inputs count as missing only after this
    recovery_s: 0.5              # an acting condition clears after this long healthy (hysteresis)
    escalation_spacing_s: 2.0    # MRS-style spacing between escalation steps (case 11c)
    # --- estimator (cases 10, 11, 12)
    estimator_land_after_s: 5.0  # T_lost
    estimator_timeout_s: 3.0     # its diagnostics come at 1 Hz and on every DEGRADED change
    # --- partner freshness (case 15)
    partner_timeout_s: 1.0
    future_tolerance_s: 0.05
    partner_land_after_s: 5.0
    # --- liveliness (case 17): diagnostic status-name prefixes of required nodes
    required_nodes: ['/front/front_autopilot', '/rear/rear_controller']
    heartbeat_timeout_s: 2.5
    # command streams whose DDS liveliness lease (0.25 s) is watched: a crash is seen in ~0.3 s
    liveliness_topics: ['/front/cmd_vel', '/rear/cmd_vel']
    lease_confirm_s: 0.05        # a lost lease acts once it has stayed lost this long
    node_lost_land_after_s: 2.0
    # --- battery (case 21)
    battery_warn_percent: 20.0
    battery_critical_percent: 10.0
    # --- emergency (case 20; also measured tilt, case 22)
    emergency_land_after_s: 0.3
    # --- link (case 19)
    link_lost_land_after_s: 2.0
    # --- separation (case 14): d_min, and load length 4.0 m + slack 0.5 m
    separation_min_m: 1.5
    separation_max_m: 4.5
    separation_land_after_s: 1.0
    # --- geofence (case 22): the room box in map (ENU)
    geofence_min_m: [-5.0, -5.0, -0.5]
    geofence_max_m: [5.0, 5.0, 3.0]
    geofence_land_after_s: 3.0
    # --- tilt (case 22)
    tilt_max_deg: 75.0
    tilt_error_max_deg: 20.0
    tilt_error_confirm_s: 0.5
    # --- node: inputs and outputs
    pose_source: mocap           # mocap (/mocap/<uav>/pose) or onboard (/front/odom, /rear/odom, /rear/relative_pose)
    decision_period_s: 0.02      # steady-clock decision timer
    status_period_s: 0.5         # /safety/status period (and at every transition)
    estimator_diagnostic: /rear/relative_estimator
    front_bridge_diagnostic: ardrone_bridge /front
    rear_bridge_diagnostic: ardrone_bridge /rear
    link_degraded_quality: 0.5
    battery_timeout_s: 5.0
    euler_angle_max_rad: 0.20943952
    land_repeat_period_s: 0.5
