# Reliability case 8 (S): NaN and Inf in the controllers' state input in flight. Motion capture
# feeds both controllers (the front autopilot its own pose, the rear controller both poses), so a
# corrupt pose reaches both. From 0.5 s to 4.5 s, 2 % of the motion-capture samples of both UAVs
# (seeded draws) carry NaN, +Inf or -Inf in every field; from 4.5 s to 4.8 s every sample is NaN
# (a burst: about five control periods in a row). The front reference steps 1 m forward at 1.0 s,
# so the faults hit a formation in motion. Pass (tests/graph/test_reliability_sim_s.py): no
# non-finite value in any cmd_vel, the controllers count the rejected samples in /diagnostics,
# and 2 s after the last bad sample the tracking errors are back within baseline + 10 % (the
# baseline: this scenario flown without its faults, same seed).
description: "NaN/Inf motion capture (2 % of samples, then a 0.3 s NaN burst) on both UAVs (reliability case 8)"
duration_s: 9.0
seed: 9
mode: lockstep
front_state: mocap
relative_state: mocap
relative_reference_m: [3.5, 0.0, 0.0]
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
references:
  - {t_s: 0.0, position_m: [1.75, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 1.0, position_m: [2.75, 0.0, 1.0], yaw_rad: 0.0}
faults:
  - {kind: sensor_nan, sensors: [mocap], t_s: 0.5, duration_s: 4.0, probability: 0.02, value: mixed}
  - {kind: sensor_nan, sensors: [mocap], t_s: 4.5, duration_s: 0.3, probability: 1.0, value: nan}
