# Fault injection: one flight through a sequence of faults, on the paper's on-board
# sensing (section 7.4 set-up: relative state from the rear camera fused with optical flow, front
# state from its own odometry, heights on the altimeters). Camera relative state, not motion
# capture, because then every injected fault reaches an estimator that flies the formation: the
# camera dropout and the outlier hit the relative observer, the flow bias the front odometry and
# the relative observer's bias state, the navdata loss the front odometry.
# Sonar faults are not in this flight; they have their own, config/scenarios/faults_sonar.yaml
# (reliability case 13, met: the vertical filter confirms a new floor level only after
# reanchor_samples samples, so spikes and cross-talk echoes are dropped; tests in
# tests/graph/test_reliability_sim.py).
# No kill_node here: `collab-uav mission` does kill a process on schedule
# (collab_uav_sim.faults.kills(); the graph tests' fault_flights.fly() does not), and in lockstep
# the simulator stops waiting for a vehicle whose command stream is lost (it flies the bridge
# watchdog: last command 0.25 s, then hover), but a killed controller would leave its UAV
# hovering for the rest of this flight and change what the other faults are judged on.
# Reliability case 17 kills the rear controller in its own flight
# (tests/graph/test_reliability_sim.py).
# Pass: the front UAV reaches its final reference, the load arrives near its target (x = 1.0 m)
# and the UAVs never come closer than d_min = 1.5 m (tests/graph/test_faults_mission.py).
# Fault kinds and their semantics: src/collab_uav_sim/collab_uav_sim/faults.py.
description: "Faults: camera dropout and outlier, optical-flow bias step, command and navdata loss, in one vision flight (sonar faults: faults_sonar)"
paper: {section: "7.4", axis: x}
duration_s: 18.0
seed: 1
mode: lockstep
front_state: odom
relative_state: camera
relative_reference_m: [2.5, 0.0, 0.0]
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
sim:
  uavs:
    - {name: front, attachment: [1.25, 0.0, 0.0]}
    - {name: rear, attachment: [-1.25, 0.0, 0.0]}
references:
  - {t_s: 0.0, position_m: [1.25, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 2.0, position_m: [2.25, 0.0, 1.0], yaw_rad: 0.0}
faults:
  # reliability case 10: the camera target is lost for 3 s (no frames at all)
  - {kind: camera_dropout, t_s: 4.0, duration_s: 3.0}
  # case 12: one frame renders the target 2 m further away than it is
  - {kind: camera_outlier, t_s: 11.0, offset_m: [2.0, 0.0, 0.0]}
  # an optical-flow bias step on the front drone (its odometry drifts faster from here on)
  - {kind: flow_bias_step, vehicle: front, t_s: 12.5, bias_mps: [0.03, 0.0]}
  # the rear drone's command link drops for 0.5 s (last command for 0.25 s, then hover)
  - {kind: command_loss, vehicle: rear, t_s: 14.0, duration_s: 0.5}
  # the front drone's navdata stops for 0.3 s
  - {kind: navdata_loss, vehicle: front, t_s: 15.0, duration_s: 0.3}
