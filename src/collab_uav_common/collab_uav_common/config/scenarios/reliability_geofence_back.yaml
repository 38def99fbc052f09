# Reliability case 22 (S), a geofence breach undone within 3 s: the formation hovers at 2.7 m
# and the operator raises the rear UAV above the front one for 1 s (relative reference
# z = -1.6 m: the front UAV 1.6 m below the rear), then drives it back down (z = +1.0 m for
# 0.7 s) and level again. The rear rises to about 3.12 m, above the 3.0 m ceiling of the room's
# geofence (tools/safety_specs.py), for about 0.7 s of sim time, and comes back inside by itself:
# on hold the front UAV freezes its reference (it is inside) and the rear keeps following its
# relative reference. Expected (docs/safety.md): hold within 0.2 s (wall) of the first pose
# outside, no action again once back inside, and no land (tests/graph/test_reliability_sim_s.py;
# duration_s is an upper bound: the test ends the flight 4 s (wall) after the first pose outside).
description: "Rear UAV briefly above the geofence ceiling, back inside within 3 s: hold, no land (reliability case 22)"
duration_s: 60.0
seed: 23
mode: lockstep
front_state: mocap
relative_state: mocap
relative_reference_m: [3.5, 0.0, 0.0]
initial: {airborne: true, height_m: 2.7, yaw_rad: 0.0}
references:
  - {t_s: 0.0, position_m: [1.75, 0.0, 2.7], yaw_rad: 0.0}
relative_references:
  - {t_s: 0.0, position_m: [3.5, 0.0, 0.0]}
  # (3 s of level flight first, so every test subscriber is matched before the breach: a
  # subscriber still in discovery at 0.5 s missed it once on a loaded machine)
  - {t_s: 3.5, position_m: [3.5, 0.0, -1.6]}
  - {t_s: 4.5, position_m: [3.5, 0.0, 1.0]}
  - {t_s: 5.2, position_m: [3.5, 0.0, 0.0]}
