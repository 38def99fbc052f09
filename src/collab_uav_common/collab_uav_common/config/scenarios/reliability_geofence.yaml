# Reliability case 22 (S), geofence breach that is not undone: the formation starts near the
# room's +x wall (load centre at x = 3.0 m: front UAV at 4.75 m, rear at 1.25 m) and the
# operator sends the front UAV to x = 7.75 m, 2.75 m past the geofence (the room box
# [-5, 5] x [-5, 5] x [-0.5, 3] m of tools/safety_specs.py), then, at 4.0 s, back to 4.5 m (the
# front crosses x = 5 m at about 1.4 s; the hold comes well before 4.0 s even at 3x real time).
# Expected (docs/safety.md, geofence check): the supervisor holds within 0.2 s (wall) of the first
# motion-capture pose outside and lands both drones if they are not back inside within 3 s. The
# hold freezes the front UAV's reference where it is, outside the fence, so the operator's
# reference back inside is not followed and the formation lands
# (tests/graph/test_reliability_sim_s.py). duration_s is an upper bound: the test ends the flight
# 1 s (wall) after the land.
description: "Front reference 2.75 m past the room's geofence, back inside later: hold, then land (reliability case 22)"
duration_s: 60.0
seed: 22
mode: lockstep
front_state: mocap
relative_state: mocap
relative_reference_m: [3.5, 0.0, 0.0]
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
sim:
  load: {initial_xy: [3.0, 0.0]}
references:
  - {t_s: 0.0, position_m: [4.75, 0.0, 1.0], yaw_rad: 0.0}
  # (3 s of level flight first, so every test subscriber is matched before the breach)
  - {t_s: 3.3, position_m: [7.75, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 7.0, position_m: [4.5, 0.0, 1.0], yaw_rad: 0.0}
