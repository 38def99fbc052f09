# AR.Drone 2.0 front camera, 640x360 stream (rear UAV: rear/front_camera_optical).
#
# Provenance of the intrinsics and distortion: the ardrone_autonomy default calibration
# ("from ARDrone package"), found identical in several public repositories
# (reference/vision_filters.md §0, tag V; full digits checked against public code that cites
# "From ARDRone package", 2026-12-14). Not a calibration of our own cameras: calibrate yours
# (e.g. camera_calibration / cv2.calibrateCamera) and replace these numbers. cy = 135.88 is far
# from the image centre (180) in that published calibration; it is kept as published.
# Distortion model: OpenCV plumb-bob [k1, k2, p1, p2, k3] on normalized coordinates.
camera:
  frame_id: rear/front_camera_optical    # z forward, x right, y down (REP 103 optical frame)
  width: 640          # [px]
  height: 360         # [px]
  fx: 569.883158064802   # [px]
  fy: 568.007065238522   # [px]
  cx: 331.403348466206   # [px]
  cy: 135.879365106014   # [px]
  distortion: [-0.526629354780687, 0.274357114262035, 0.0211426202132638, -0.0063942451330052, 0.0]
  # Camera mounting on the rear UAV body (rear/base_link, FLU): position of the optical centre [m]
  # and orientation of the optical frame as roll, pitch, yaw [deg] (intrinsic Z-Y-X, as in
  # static_transform_publisher). [-90, 0, -90] is the plain optical frame: z_c = x_b (forward),
  # x_c = -y_b (right), y_c = -z_b (down). Position estimated for the AR.Drone 2.0 hull (camera at
  # the nose, ~0.12 m ahead of the body centre, level with it): measure on your airframe.
  mounting:
    translation: [0.12, 0.0, 0.0]
    rpy_deg: [-90.0, 0.0, -90.0]
  # 1280x720 stream (HD recording mode). Assumption: same optics, intrinsics scaled by 2 (not
  # calibrated; the 640x360 stream is a downscale of the same sensor crop).
  hd:
    width: 1280
    height: 720
    scale: 2.0
