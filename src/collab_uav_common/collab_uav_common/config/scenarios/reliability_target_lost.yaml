# Reliability case 11 in simulation: the camera target is lost for longer than T_lost (the safety
# supervisor's estimator_land_after_s, 5 s of its steady clock). Relative state from the rear
# camera fused with optical flow (section 7.4 set-up); front on motion capture so that only the
# relative estimate is at stake. The supervisor runs with its estimator check on
# (tests/graph/test_reliability_estimator.py): DEGRADED → hold at once → coordinated land of both
# UAVs after T_lost; both land with the separation above d_min. The camera sees nothing from 3 s
# to the end of the flight. T_lost is wall time and lockstep runs as fast as the graph can: with no
# frames to render and solve it ran at 2x-3.5x real time here (0.3x before, with them; a 27 s loss
# once ended 4.4 s of wall time after the hold), so the loss lasts 77 s of sim time, enough at up
# to 8x real time; the test ends the flight 4 s (wall) after the coordinated land.
description: "Case 11: camera target lost for longer than T_lost: hold, then both UAVs land together"
duration_s: 80.0
seed: 1
mode: lockstep
front_state: mocap
relative_state: camera
relative_reference_m: [2.5, 0.0, 0.0]
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
sim:
  uavs:
    - {name: front, attachment: [1.25, 0.0, 0.0]}
    - {name: rear, attachment: [-1.25, 0.0, 0.0]}
references:
  - {t_s: 0.0, position_m: [1.25, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 1.0, position_m: [1.75, 0.0, 1.0], yaw_rad: 0.0}
faults:
  - {kind: camera_dropout, t_s: 3.0, duration_s: 77.0}
