# 6-marker colour target carried by the front UAV, seen by the rear UAV's front camera.
#
# Target frame (front/target): origin at the board centre, x right and y down as seen from the rear
# camera, z = 0 on the marker plane, z pointing forward (away from the rear UAV). At zero relative
# pose the target frame is parallel to the rear camera's optical frame.
#
# Layout: planar 2 x 3 grid, 0.40 m x 0.20 m between marker centres, discs of 3 cm radius on a
# 0.48 m x 0.26 m light board. The paper (Sec. 6.1) puts the 6 markers in one plane; planar is the
# default. Trade-offs (reference/vision_filters.md §1.7, synthetic study):
#   - a larger baseline helps yaw: 0.50 x 0.25 m gives about 2x better yaw than 0.30 x 0.15 m;
#     0.40 x 0.20 m is a compromise that still fits within the AR.Drone 2.0 hull width
#     (roughly 0.45 m outdoor hull, 0.52 m indoor hull: approximate, not measured here) and keeps
#     the board light (foam board, estimated ~20 g);
#   - moving 2 markers ~10 cm out of plane (z != 0) makes yaw ~4x better and removes the planar
#     flip ambiguity, at the cost of a 3-D structure on the drone; RPnP handles both (set the z of
#     two markers here and re-fit nothing else);
#   - position (x, y) is well determined either way (cm level); yaw from a small planar target is
#     the weak measurement (flip ambiguity), hence the flip_ratio quality flag.
# Colours: six distinct saturated colours, one per marker, so labelling is by colour. Repeated
# colours are supported (permutation search by reprojection error) but not used by default.
target:
  frame_id: front/target
  marker_radius: 0.03          # [m]
  board:                        # light backing board drawn by the simulator's camera renderer
    width: 0.48                 # [m] along target x
    height: 0.26                # [m] along target y
    bgr: [225, 228, 230]
  markers:                      # position [x, y, z] in the target frame [m]; bgr = printed colour
    - {name: red,     colour: red,     position: [-0.20, -0.10, 0.0], bgr: [30, 30, 220]}
    - {name: green,   colour: green,   position: [ 0.00, -0.10, 0.0], bgr: [40, 190, 30]}
    - {name: blue,    colour: blue,    position: [ 0.20, -0.10, 0.0], bgr: [210, 60, 20]}
    - {name: yellow,  colour: yellow,  position: [-0.20,  0.10, 0.0], bgr: [30, 210, 230]}
    - {name: magenta, colour: magenta, position: [ 0.00,  0.10, 0.0], bgr: [200, 40, 210]}
    - {name: cyan,    colour: cyan,    position: [ 0.20,  0.10, 0.0], bgr: [210, 200, 30]}
  # Target frame in the front UAV body frame (front/base_link, FLU): board at the back of the hull,
  # slightly above the body centre. rpy [-90, 0, -90] (intrinsic Z-Y-X, deg) makes x_t = -y_b,
  # y_t = -z_b, z_t = x_b (the marker plane faces backwards). Estimated: measure on your airframe.
  mounting:
    translation: [-0.22, 0.0, 0.05]
    rpy_deg: [-90.0, 0.0, -90.0]

# Colour models for the YCbCr Mahalanobis segmentation (paper Sec. 6.1). One Gaussian per colour
# name; mean and covariance in [Y, Cb, Cr] order (8-bit, BT.601 full range as OpenCV's
# COLOR_BGR2YCrCb, chroma offset 128) for features "ycbcr", or [Cb, Cr] for "cbcr". A pixel is
# colour k if d2_k < threshold_d2 and d2_k is the smallest (chi-square: 3 dof 99.7 % = 14.2).
# Retrain for your markers and lighting with
#   collab-uav fit-colours --images DIR --labels DIR --out FILE
# (label PNGs: pixel value k = marker k, 1-based in the order of target.markers, 0 = background),
# then paste the printed colour_models block here.
# Default models: fitted with fit_colours on 40 frames rendered by collab_uav_sim.camera_render
# (printed colours above, brightness gain 0.65-1.35, noise sigma 3, blur 0.6 px, 1-4 m). They suit
# the simulator; for real markers and lighting, retrain.
colour_models:
  features: ycbcr
  threshold_d2: 14.16
  lut_bits: 6
  models:
    red:
      mean: [87.39, 96.37, 221.78]
      covariance:
      - [326.03, -111.01, 322.92]
      - [-111.01, 43.18, -111.24]
      - [322.92, -111.24, 336.03]
    green:
      mean: [130.69, 77.93, 57.27]
      covariance:
      - [917.37, -350.72, -495.45]
      - [-350.72, 139.42, 189.71]
      - [-495.45, 189.71, 274.6]
    blue:
      mean: [67.95, 211.39, 94.67]
      covariance:
      - [238.83, 265.28, -112.51]
      - [265.28, 315.64, -128.69]
      - [-112.51, -128.69, 59.85]
    yellow:
      mean: [197.32, 34.55, 147.19]
      covariance:
      - [1487.27, -689.79, -6.42]
      - [-689.79, 325.53, 1.92]
      - [-6.42, 1.92, 11.04]
    magenta:
      mean: [113.6, 182.39, 201.66]
      covariance:
      - [621.78, 311.22, 374.76]
      - [311.22, 165.56, 190.38]
      - [374.76, 190.38, 237.0]
    cyan:
      mean: [157.93, 161.53, 38.13]
      covariance:
      - [1228.78, 215.09, -700.21]
      - [215.09, 46.61, -124.26]
      - [-700.21, -124.26, 406.31]

segmentation:
  open_kernel: 3                # [px] square opening against speckle; 0 disables
  reject_border: true           # drop blobs touching the image edge (clipped disc: biased)
  min_area_px: 6                # [px] smallest blob (a 3 cm disc at 4 m is ~60 px at 640x360)
  max_area_px: 40000            # [px]
  min_fill: 0.35                # blob area / bounding-box area (a disc is 0.785)
  max_aspect: 4.0               # bounding-box aspect ratio
  roi_margin_px: 40             # [px] margin around a predicted target bounding box

pose:
  min_markers: 4
  max_rms_px: 3.0               # reprojection RMS gate [px]
  refine: true                  # Levenberg-Marquardt refinement after RPnP (numpy, own code)
  pixel_sigma_px: 0.5           # centroid noise floor [px] for the measurement covariance
