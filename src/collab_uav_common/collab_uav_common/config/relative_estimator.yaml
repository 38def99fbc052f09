# Parameters of the rear UAV relative estimator and its camera pipeline (collab_uav_estimation).
# Use: relative_estimator --ros-args -r __ns:=/rear --params-file config/relative_estimator.yaml
#      python -m collab_uav_estimation.target_pose_node --ros-args -r __ns:=/rear --params-file ...
# Observer noise levels live in config/estimation.yaml (relative_position, relative_yaw, ...).
/**/relative_estimator:
  ros__parameters:
    trigger: clock               # clock (simulation) | timer | fix (publish after each camera fix)
    control_period_s: 0.065      # s
    front_sonar_topic: /front/sonar_height
    front_imu_topic: /front/imu
    publish_prior: false         # true in lockstep simulation: period 0 needs an answer
    prior_position_m: [2.5, 0.0, 0.0]   # m, used only with publish_prior before the first fix
    estimation_file: ''
    diagnostics_period_s: 1.0
/**/target_pose_estimator:
  ros__parameters:
    target_file: target          # config/target.yaml (markers, colour models, gates)
    camera_file: camera_front    # config/camera_front.yaml (intrinsics, mounting)
    camera_hd: false
    use_roi: true
    level_with_imu: true
    pixel_sigma_px: 0.0          # px, centroid-noise floor of the fix covariance; 0 = target.yaml
                                 # pose.pixel_sigma_px (real camera). Simulated missions override
                                 # it: sim.yaml sensors.camera.centroid_sigma_px (estimation_specs)
    frame_period_s: 0.0333333333
    diagnostics_period_s: 1.0
