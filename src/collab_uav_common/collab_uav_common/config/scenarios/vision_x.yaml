# Paper section 7.4 (Fig. 8, Table 7): a unit step of the front UAV's reference along x with the
# relative state estimated on board: rear UAV front camera (markers on the front UAV, RPnP) fused
# with optical flow in the relative observer, relative reference 2.5 m (the camera sees the small
# target only up to about 4 m). The front UAV flies on its own odometry (integrated optical flow:
# its position drifts, as in the paper); heights are held on the altimeters. Motion capture is
# ground truth only. Needs the estimators: collab_uav_tools.specs.estimation.
description: "Vision, x axis: unit step of the front reference, relative reference 2.5 m, relative state from the camera, front state from odometry"
paper: {section: "7.4", table: 7, figure: 8, axis: x}
duration_s: 30.0
seed: 1
mode: lockstep
front_state: odom
relative_state: camera
relative_reference_m: [2.5, 0.0, 0.0]
initial: {airborne: true, height_m: 1.0, yaw_rad: 0.0}
# The world origin is the load centre at start. For 2.5 m between the UAVs the attachments move to
# +-1.25 m on the (4 m) load: the front UAV starts at (1.25, 0, 1) m, the rear at (-1.25, 0, 1) m.
sim:
  uavs:
    - {name: front, attachment: [1.25, 0.0, 0.0]}
    - {name: rear, attachment: [-1.25, 0.0, 0.0]}
references:
  - {t_s: 0.0, position_m: [1.25, 0.0, 1.0], yaw_rad: 0.0}
  - {t_s: 5.0, position_m: [2.25, 0.0, 1.0], yaw_rad: 0.0}
