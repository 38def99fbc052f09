"""From marker centroids to the vision measurement of the front UAV (x, y, yaw in the rear frame).

Paper Sec. 6.1: the RPnP pose of the camera relative to the target plane is turned into the
relative position along X and Y and the relative yaw, the only components used as measurements of
the position filter (eq. (27)). Frames (REP 103): rear/base_link and front/base_link FLU, the rear
camera's optical frame (z forward, x right, y down; mounting in config/camera_front.yaml) and the
target frame (markers on z = 0; mounting on the front body in config/target.yaml).

With X_cam = R P_target + t (RPnP), the chain is
    T_rear_front = T_rear_cam * T_cam_target * T_target_front,
so R_rf = R_bc R R_bt^T and p_rf = R_bc (R p_t(front) + t) + p_bc, where p_t(front) = -R_bt^T p_bt
is the front body origin in the target frame. The relative yaw is the Z-Y-X yaw of R_rf
(reference/vision_filters.md §1.8). Optionally the rear UAV's roll and pitch level the result into
the rear body-yaw frame, which makes the yaw exactly psi_front - psi_rear.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np

from collab_uav_common.errors import ConfigError
from collab_uav_estimation.rpnp import (PnPError, PnPSolution, _so3_exp, pose_covariance,
                                        solve_rpnp)
from collab_uav_estimation.segmentation import Blob, MarkerSegmenter, undistort_points
from collab_uav_common.vision_model import (CameraModel, ColourModelSet, PoseParams,
                                                SegmentationParams, TargetModel,
                                                load_camera_model, load_colour_models,
                                                load_pose_params, load_segmentation_params,
                                                load_target_model, rotation_from_rpy)

__all__ = ['TargetMeasurement', 'TargetPoseResult', 'TargetPoseEstimator', 'VisionPipeline',
           'relative_pose_from_camera_pose', 'yaw_of_rotation']

_MAX_LABELLINGS = 720


def yaw_of_rotation(R: np.ndarray) -> float:
    """Z-Y-X yaw [rad] of a rotation matrix (child->parent), in (-pi, pi]."""
    return math.atan2(float(R[1, 0]), float(R[0, 0]))


def relative_pose_from_camera_pose(R_cam_target: np.ndarray, t_cam_target: np.ndarray,
                                   camera: CameraModel, target: TargetModel
                                   ) -> tuple[np.ndarray, np.ndarray]:
    """Front body pose in the rear body frame from the target pose in the rear camera frame.

    Parameters: R_cam_target (3,3), t_cam_target (3,) [m] with X_cam = R P + t; the camera and
    target models (mountings). Returns (R_rear_front (3,3), p_rear_front (3,) [m]).
    """
    R_bc, p_bc = camera.R_body_camera, camera.p_body_camera
    R_bt, p_bt = target.R_body_target, target.p_body_target
    front_in_target = -R_bt.T @ p_bt
    R_rf = R_bc @ R_cam_target @ R_bt.T
    p_rf = R_bc @ (R_cam_target @ front_in_target + t_cam_target) + p_bc
    return R_rf, p_rf


@dataclass(frozen=True)
class TargetMeasurement:
    """One vision measurement of the front UAV relative to the rear UAV.

    x, y, z : front body origin in the rear body frame (FLU, or rear body-yaw frame if levelled)
        [m]; the filter uses x and y.
    yaw : relative yaw front w.r.t. rear [rad], (-pi, pi].
    R_rear_front, p_rear_front : the full relative pose (rotation front->rear, position [m]).
    camera_in_target : rear camera centre in the target frame [m] (-R^T t).
    R_cam_target, t_cam_target : the PnP pose (X_cam = R P + t) [m].
    reprojection_rms_px : RMS reprojection residual [px].
    markers_used : indices (into target.markers) of the markers used.
    flip_ratio : planar-ambiguity measure (see :class:`PnPSolution`); near 1 = yaw unreliable.
    levelled : True if expressed in the rear body-yaw frame using the given roll/pitch.
    covariance : (4, 4) first-order covariance of (x, y, z, yaw) [m^2, m rad, rad^2] from the
        pose Jacobian, with the pixel noise max(pose.pixel_sigma_px, reprojection RMS).
    """

    x: float
    y: float
    z: float
    yaw: float
    R_rear_front: np.ndarray
    p_rear_front: np.ndarray
    camera_in_target: np.ndarray
    R_cam_target: np.ndarray
    t_cam_target: np.ndarray
    reprojection_rms_px: float
    markers_used: tuple[int, ...]
    flip_ratio: float
    levelled: bool = False
    covariance: np.ndarray | None = None


@dataclass(frozen=True)
class TargetPoseResult:
    """A measurement, or None and the reason it was rejected (``reason`` is 'ok' on success)."""

    measurement: TargetMeasurement | None
    reason: str

    @property
    def ok(self) -> bool:
        """True if a measurement was produced."""
        return self.measurement is not None


class TargetPoseEstimator:
    """Marker correspondences -> RPnP -> gated relative measurement.

    Parameters
    ----------
    target, camera : models (geometry, colours, mountings; intrinsics).
    params : gates (min markers, RMS gate [px], refinement).
    colour_names : colour-model names, index = Blob.colour; needed for :meth:`from_blobs`.
    """

    def __init__(self, target: TargetModel, camera: CameraModel, params: PoseParams | None = None,
                 colour_names: Sequence[str] | None = None) -> None:
        self.target = target
        self.camera = camera
        self.params = params or PoseParams()
        names = tuple(colour_names) if colour_names is not None else tuple(
            dict.fromkeys(target.colours))
        self.colour_names = names
        missing = [c for c in target.colours if c not in names]
        if missing:
            raise ValueError(f'markers use colours without a colour model: {missing}')
        # markers of each colour index
        self._markers_of_colour: dict[int, list[int]] = {}
        for i, c in enumerate(target.colours):
            self._markers_of_colour.setdefault(names.index(c), []).append(i)

    @property
    def markers_per_colour(self) -> tuple[int, ...]:
        """How many markers share each colour (for MarkerSegmenter.max_per_colour)."""
        return tuple(len(self._markers_of_colour.get(k, [])) for k in range(len(
            self.colour_names)))

    def from_normalized(self, marker_ids: Sequence[int], points_norm: np.ndarray,
                        rear_roll_pitch: tuple[float, float] | None = None) -> TargetPoseResult:
        """Measurement from known correspondences.

        Parameters
        ----------
        marker_ids : index into target.markers of each point.
        points_norm : (n, 2) normalized undistorted image coordinates.
        rear_roll_pitch : optional rear UAV roll and pitch [rad]; if given, the result is
            expressed in the rear body-yaw (levelled) frame.
        """
        ids = [int(i) for i in marker_ids]
        if len(ids) < self.params.min_markers:
            return TargetPoseResult(None, f'only {len(ids)} markers found '
                                          f'(need {self.params.min_markers})')
        if len(set(ids)) != len(ids) or min(ids) < 0 or max(ids) >= len(self.target.names):
            return TargetPoseResult(None, 'invalid marker ids')
        obj = self.target.points[ids]
        try:
            sol = solve_rpnp(obj, np.asarray(points_norm, dtype=float),
                             refine=self.params.refine, check_flip=True)
        except PnPError as err:
            return TargetPoseResult(None, f'pnp failed: {err}')
        return self._measurement(sol, tuple(ids), rear_roll_pitch)

    def from_blobs(self, blobs: Sequence[Blob],
                   rear_roll_pitch: tuple[float, float] | None = None) -> TargetPoseResult:
        """Measurement from segmented blobs: labelling by colour, undistortion, RPnP, gates.

        Where several markers share a colour, every assignment of that colour's blobs to its
        markers is tried (RPnP without refinement) and the lowest reprojection error wins; a
        near tie between the two best labellings is rejected as ambiguous.
        """
        by_colour: dict[int, list[Blob]] = {}
        for blob in blobs:
            if blob.colour in self._markers_of_colour:
                by_colour.setdefault(blob.colour, []).append(blob)
        n_found = sum(min(len(b), len(self._markers_of_colour[c])) for c, b in by_colour.items())
        if n_found < self.params.min_markers:
            return TargetPoseResult(None, f'only {n_found} markers found '
                                          f'(need {self.params.min_markers})')
        colours = sorted(by_colour)
        blob_list: list[Blob] = []
        spare: dict[int, list[Blob]] = {}  # smaller same-colour blobs, for outlier recovery
        options: list[list[tuple[int, ...]]] = []
        for c in colours:
            ranked = sorted(by_colour[c], key=lambda b: -b.area)
            m = len(self._markers_of_colour[c])
            blob_list.extend(ranked[:m])
            spare[c] = ranked[m:]
            options.append(list(itertools.permutations(self._markers_of_colour[c],
                                                       len(ranked[:m]))))
        pts = undistort_points(np.array([b.centroid for b in blob_list]), self.camera)
        labellings = [sum(combo, ()) for combo in itertools.product(*options)]
        if len(labellings) == 1:
            result = self.from_normalized(labellings[0], pts, rear_roll_pitch)
            if result.ok or 'reprojection rms' not in result.reason:
                return result
            recovered = self._recover_one_outlier(labellings[0], pts, spare, rear_roll_pitch)
            return recovered if recovered is not None else result
        if len(labellings) > _MAX_LABELLINGS:
            return TargetPoseResult(None, f'{len(labellings)} labellings: too many repeated '
                                          'colours')
        scored = []
        for ids in labellings:
            try:
                sol = solve_rpnp(self.target.points[list(ids)], pts, refine=False,
                                 check_flip=False)
            except PnPError:
                continue
            if self.target.is_planar and sol.camera_position[2] >= 0.0:
                continue  # mirror labelling: would need the camera behind the printed face
            scored.append((sol.reprojection_rms, ids))
        if not scored:
            return TargetPoseResult(None, 'pnp failed for every labelling')
        scored.sort(key=lambda s: s[0])
        if len(scored) > 1 and scored[1][0] < 1.5 * scored[0][0]:
            return TargetPoseResult(None, 'ambiguous labelling of repeated colours')
        return self.from_normalized(scored[0][1], pts, rear_roll_pitch)

    def _recover_one_outlier(self, ids: tuple[int, ...], pts: np.ndarray,
                             spare: dict[int, list[Blob]],
                             rear_roll_pitch: tuple[float, float] | None
                             ) -> TargetPoseResult | None:
        """After a failed RMS gate (unique colours): drop the worst point (leave-one-out), then
        try the colour's other blobs in its place (a background object of a marker colour, or a
        reflection, can be the largest blob). None if no subset passes the gate."""
        n = len(ids)
        if n - 1 < self.params.min_markers:
            return None
        best: tuple[float, int, PnPSolution] | None = None
        for drop in range(n):
            keep = [i for i in range(n) if i != drop]
            try:
                sol = solve_rpnp(self.target.points[[ids[i] for i in keep]], pts[keep],
                                 refine=False, check_flip=False)
            except PnPError:
                continue
            if best is None or sol.reprojection_rms < best[0]:
                best = (sol.reprojection_rms, drop, sol)
        if best is None or best[0] * self.camera.mean_focal > self.params.max_rms_px:
            return None
        _, drop, sol = best
        keep = [i for i in range(n) if i != drop]
        new_ids = [ids[i] for i in keep]
        new_pts = [pts[i] for i in keep]
        marker = ids[drop]
        colour = self.colour_names.index(self.target.colours[marker])
        if spare.get(colour):
            cam = sol.R @ self.target.points[marker] + sol.t
            predicted = cam[:2] / cam[2]
            alt = undistort_points(np.array([b.centroid for b in spare[colour]]), self.camera)
            dist_px = np.linalg.norm(alt - predicted, axis=1) * self.camera.mean_focal
            j = int(np.argmin(dist_px))
            if dist_px[j] <= self.params.max_rms_px:
                new_ids.append(marker)
                new_pts.append(alt[j])
        return self.from_normalized(new_ids, np.array(new_pts), rear_roll_pitch)

    def _measurement(self, sol: PnPSolution, ids: tuple[int, ...],
                     rear_roll_pitch: tuple[float, float] | None) -> TargetPoseResult:
        rms_px = sol.reprojection_rms * self.camera.mean_focal
        if not math.isfinite(rms_px) or rms_px > self.params.max_rms_px:
            return TargetPoseResult(None, f'reprojection rms {rms_px:.2f} px > gate '
                                          f'{self.params.max_rms_px:.2f} px')
        if float(sol.t[2]) <= 0.0:
            return TargetPoseResult(None, 'target behind the camera')
        if self.target.is_planar and float(sol.camera_position[2]) >= 0.0:
            # the markers are printed on the -z face (target.yaml): a pose from behind is a
            # mirror solution or a mislabelling
            return TargetPoseResult(None, 'pose sees the target from behind')
        level = None
        if rear_roll_pitch is not None:
            roll, pitch = rear_roll_pitch
            level = rotation_from_rpy(roll, pitch, 0.0)  # body -> body-yaw frame
        levelled = level is not None
        R_rf, p_rf = self._relative(sol.R, sol.t, level)
        covariance = self._covariance(sol, ids, rms_px, level, p_rf, yaw_of_rotation(R_rf))
        m = TargetMeasurement(
            x=float(p_rf[0]), y=float(p_rf[1]), z=float(p_rf[2]), yaw=yaw_of_rotation(R_rf),
            R_rear_front=R_rf, p_rear_front=p_rf, camera_in_target=sol.camera_position,
            R_cam_target=sol.R, t_cam_target=sol.t, reprojection_rms_px=float(rms_px),
            markers_used=ids, flip_ratio=sol.flip_ratio, levelled=levelled,
            covariance=covariance)
        return TargetPoseResult(m, 'ok')

    def _relative(self, R: np.ndarray, t: np.ndarray, level: np.ndarray | None
                  ) -> tuple[np.ndarray, np.ndarray]:
        R_rf, p_rf = relative_pose_from_camera_pose(R, t, self.camera, self.target)
        if level is not None:
            R_rf, p_rf = level @ R_rf, level @ p_rf
        return R_rf, p_rf

    def _covariance(self, sol: PnPSolution, ids: tuple[int, ...], rms_px: float,
                    level: np.ndarray | None, p_rf: np.ndarray, yaw: float) -> np.ndarray:
        """Propagate the 6x6 pose covariance to (x, y, z, yaw) with a numerical Jacobian."""
        sigma = max(self.params.pixel_sigma_px, rms_px) / self.camera.mean_focal
        cov6 = pose_covariance(sol.R, sol.t, self.target.points[list(ids)], sigma)
        jac = np.zeros((4, 6))
        eps = 1e-6
        for k in range(6):
            delta = np.zeros(6)
            delta[k] = eps
            R_k = _so3_exp(delta[:3]) @ sol.R
            R_rf, p = self._relative(R_k, sol.t + delta[3:], level)
            jac[:3, k] = (p - p_rf) / eps
            jac[3, k] = math.remainder(yaw_of_rotation(R_rf) - yaw, 2 * math.pi) / eps
        return jac @ cov6 @ jac.T

    def predicted_roi(self, measurement: TargetMeasurement, margin_px: float
                      ) -> tuple[tuple[int, int, int, int], int] | None:
        """Pixel box (x0, y0, x1, y1) around the target's markers at a (predicted) pose, and the
        number of markers predicted fully inside the image; None if the target is not ahead."""
        cam = self.target.points @ measurement.R_cam_target.T + measurement.t_cam_target
        if np.any(cam[:, 2] <= 0.05):
            return None
        px, _ = cv2.projectPoints(cam.reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                  self.camera.camera_matrix, self.camera.distortion)
        px = px.reshape(-1, 2)
        r_px = self.camera.mean_focal * self.target.radius / float(np.min(cam[:, 2]))
        inside = int(np.count_nonzero(
            (px[:, 0] > r_px + 1) & (px[:, 1] > r_px + 1)
            & (px[:, 0] < self.camera.width - r_px - 2)
            & (px[:, 1] < self.camera.height - r_px - 2)))
        pad = margin_px + r_px
        x0, y0 = px.min(axis=0) - pad
        x1, y1 = px.max(axis=0) + pad
        x0, y0 = max(int(x0), 0), max(int(y0), 0)
        x1, y1 = min(int(math.ceil(x1)), self.camera.width), min(int(math.ceil(y1)),
                                                                 self.camera.height)
        if x1 - x0 < 2 or y1 - y0 < 2:
            return None
        return (x0, y0, x1, y1), inside


class VisionPipeline:
    """Frame -> segmentation -> labelled centroids -> RPnP -> measurement, with ROI tracking.

    After a successful frame the next search is restricted to a box around the markers at the
    last pose (``segmentation.roi_margin_px``); if that fails, or finds fewer markers than the
    last pose predicts inside the image, the full frame is searched again. ``last_blobs`` holds
    the last frame's blobs: per colour the largest first, plus up to two spare blobs used to
    replace an outlier.
    """

    def __init__(self, target: TargetModel, camera: CameraModel, colour_models: ColourModelSet,
                 segmentation: SegmentationParams | None = None, pose: PoseParams | None = None,
                 use_roi: bool = True) -> None:
        self.estimator = TargetPoseEstimator(target, camera, pose, colour_models.names)
        # two spare blobs per colour let the estimator replace a wrong largest blob
        self.segmenter = MarkerSegmenter(colour_models, segmentation,
                                         max_per_colour=[m + 2 for m in
                                                         self.estimator.markers_per_colour])
        self.use_roi = use_roi
        self._last: TargetMeasurement | None = None
        self.last_blobs: list[Blob] = []

    @classmethod
    def from_config(cls, target: str = 'target', camera: str = 'camera_front', hd: bool = False,
                    use_roi: bool = True, pixel_sigma_px: float | None = None) -> VisionPipeline:
        """Build from ``config/<target>.yaml`` and ``config/<camera>.yaml`` (names or paths).

        ``pixel_sigma_px`` [px] overrides the target file's centroid-noise floor
        (``pose.pixel_sigma_px``) used for the fix covariance; None keeps the file's value. The
        simulator passes its own, measured, centroid noise: the file's floor is the real camera's
        and would make the simulated fix covariance far too large (docs/estimation.md).
        """
        pose = load_pose_params(target)
        if pixel_sigma_px is not None:
            sigma = float(pixel_sigma_px)
            if not (math.isfinite(sigma) and sigma > 0.0):
                raise ConfigError('pixel_sigma_px must be a positive number, got '
                                  f'{pixel_sigma_px!r}', source=str(target),
                                  key='pose.pixel_sigma_px')
            pose = replace(pose, pixel_sigma_px=sigma)
        return cls(load_target_model(target), load_camera_model(camera, hd=hd),
                   load_colour_models(target), load_segmentation_params(target),
                   pose, use_roi=use_roi)

    def reset(self) -> None:
        """Forget the tracked ROI."""
        self._last = None

    def process(self, image_bgr: np.ndarray, rear_roll_pitch: tuple[float, float] | None = None
                ) -> TargetPoseResult:
        """Measure the target in one BGR frame (uint8, H x W x 3, the camera model's size).

        A frame of another size is not measured (the intrinsics would not apply): the result
        carries the reason. A frame that is not an 8-bit BGR image raises SegmentationError.
        """
        cam = self.estimator.camera
        shape = getattr(image_bgr, 'shape', None)
        if shape is not None and len(shape) == 3 and shape[:2] != (cam.height, cam.width):
            self._last = None
            return TargetPoseResult(None, f'image size {shape[1]}x{shape[0]} does not match the '
                                          f'camera model {cam.width}x{cam.height}')
        prediction = None
        if self.use_roi and self._last is not None:
            prediction = self.estimator.predicted_roi(self._last,
                                                      self.segmenter.params.roi_margin_px)
        if prediction is None:
            result = self._attempt(image_bgr, None, rear_roll_pitch)
        else:
            roi, expected = prediction
            result = self._attempt(image_bgr, roi, rear_roll_pitch)
            used = len(result.measurement.markers_used) if result.measurement else 0
            # the target moved out of the window (or a marker was lost): search the full frame
            if used < expected or not result.ok:
                blobs_roi = self.last_blobs
                full = self._attempt(image_bgr, None, rear_roll_pitch)
                used_full = len(full.measurement.markers_used) if full.measurement else 0
                if full.ok and used_full >= used:
                    result = full
                else:
                    self.last_blobs = blobs_roi
        self._last = result.measurement
        return result

    def _attempt(self, image_bgr: np.ndarray, roi: tuple[int, int, int, int] | None,
                 rear_roll_pitch: tuple[float, float] | None) -> TargetPoseResult:
        blobs = self.segmenter.detect(image_bgr, roi=roi)
        self.last_blobs = blobs
        return self.estimator.from_blobs(blobs, rear_roll_pitch)

