# LQR weights of the paper (AST 2020), Table 1 (front UAV) and Table 2 (rear UAV).
# Q: diagonal of the state weight, in the model's state order (config/ardrone_model.yaml,
#    collab_uav_control/model.py): x/y [position, velocity, attitude, attitude-rate state],
#    z [height, vertical-speed state].  R: weight of the (normalised) command.
# The sign convention does not matter here: Q and R are invariant under the per-axis sign
# transform between the paper (NED/FRD) and the code (REP 103).
# The rear weights apply to the relative model (front minus rear).
front:
  x: {Q: [3.0, 1.0, 1.0, 0.0], R: 520.0}
  y: {Q: [3.0, 1.0, 1.0, 0.0], R: 220.0}
  z: {Q: [3.0, 1.0], R: 25.0}
rear:
  x: {Q: [3.0, 1.0, 1.0, 0.0], R: 430.0}
  y: {Q: [3.0, 1.0, 1.0, 0.0], R: 180.0}
  z: {Q: [3.0, 1.0], R: 20.0}
