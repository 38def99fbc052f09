# Reliability case 21 (S): a low battery in flight. The rear drone's battery reading drops to 15 %
# (below the supervisor's 20 % warn level, above its 10 % critical level) at 2.0 s, while the
# formation flies a 0.5 m step forward on motion capture. Expected (docs/safety.md, battery
# check): the supervisor holds the formation at once and, after its 2 s escalation spacing, lands
# both drones together (/front/land and /rear/land in one callback); the landing completes
# (flight_state landed for both) with the UAVs never closer than d_min = 1.5 m. Negative control:
# the same flight with the supervisor's battery_enabled:=false gives no action
# (tests/graph/test_reliability_sim_s.py). duration_s is an upper bound: the supervisor's delays
# are wall seconds and a lockstep run went 0.6x-4.8x real time here, so the test ends the flight
# when it has seen what it waits for (both drones landed; or, disabled, 5 s wall after the drop).
description: "Rear battery reading drops to 15 % in flight: coordinated land (reliability case 21)"
duration_s: 60.0
seed: 21
mode: lockstep
front_state: mocap
relative_state: mocap
relative_reference_m: [3.5, 0.0, 0.0]
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
references:
  - {t_s: 0.0, position_m: [1.75, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 0.5, position_m: [2.25, 0.0, 1.0], yaw_rad: 0.0}
faults:
  - {kind: battery_drop, vehicle: rear, t_s: 2.0, percent: 15.0}
