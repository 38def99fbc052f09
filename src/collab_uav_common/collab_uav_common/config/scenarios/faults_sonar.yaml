# Reliability case 13: ultrasound glitches and interference in flight. The front UAV flies
# on its own odometry (height from its sonar through the vertical filter), the rear on motion
# capture; the front reference steps 1 m forward at 2 s. From 4 s: +-1 m sonar spikes in 10 Hz
# bursts on the front drone for 3 s, then 3 s of cross-talk as if both drones pinged on the same
# ultrasound frequency. Pass (tests/graph/test_reliability_sim.py): front altitude estimate error
# <= 0.3 m, no uncommanded climb > 0.5 m of either UAV.
description: "Sonar faults: +-1 m spikes in 10 Hz bursts, then same-frequency cross-talk (reliability case 13)"
duration_s: 12.0
seed: 1
mode: lockstep
front_state: odom
relative_state: mocap
relative_reference_m: [3.5, 0.0, 0.0]
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
references:
  - {t_s: 0.0, position_m: [1.75, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 2.0, position_m: [2.75, 0.0, 1.0], yaw_rad: 0.0}
faults:
  - {kind: sonar_glitch, vehicle: front, t_s: 4.0, duration_s: 3.0, amplitude_m: 1.0, rate_hz: 10.0}
  - {kind: sonar_interference, same_frequency: true, t_s: 7.0, duration_s: 3.0, probability: 0.15}
