# step_x flown on the physical plant (config/plant.yaml, docs/simulator.md §2) instead of the
# identified design model, with the disturbances an indoor flight has: the rotor wakes on the load
# and ultrasound cross-talk. Everything else is step_x's (below). Opt-in while the plant is
# being validated: the paper scenarios still fly the design model.
# Paper section 7.2 (Fig. 6, Table 5): a unit step of the front UAV's reference forward (x) while the rear UAV
# holds the relative position 3.5 m behind it. Relative state from motion capture.
# Copy this file and edit it to make a scenario of your own: collab-uav mission --scenario FILE
description: "Step analysis, x axis: unit step of the front reference, relative reference 3.5 m, motion-capture relative state"
paper: {section: "7.2", table: 5, figure: 6, axis: x}
duration_s: 30.0
seed: 1
mode: lockstep
front_state: mocap
relative_state: mocap
relative_reference_m: [3.5, 0.0, 0.0]
sim:
  plant: {file: plant, downwash: {enabled: true}, ultrasound_crosstalk: {enabled: true}}
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
# The world origin is the load centre at start: the front UAV starts at (1.75, 0, 1) m, the rear UAV
# at (-1.75, 0, 1) m (config/sim.yaml).
references:
  - {t_s: 0.0, position_m: [1.75, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 5.0, position_m: [2.75, 0.0, 1.0], yaw_rad: 0.0}
