# Alias of vision_x (paper section 7.4): collab-uav mission --scenario vision
description: "Vision (section 7.4), x axis: unit step of the front reference, relative reference 2.5 m, camera relative state, front odometry"
paper: {section: "7.4", table: 7, figure: 8, axis: x}
duration_s: 30.0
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
  - {t_s: 5.0, position_m: [2.25, 0.0, 1.0], yaw_rad: 0.0}
