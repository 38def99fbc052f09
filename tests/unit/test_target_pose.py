"""Target pose (collab_uav_estimation.target_pose): frame chain, gates, labelling, and the whole
camera pipeline on frames from the simulator's renderer."""
from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from collab_uav_estimation.segmentation import Blob
from collab_uav_estimation.target_pose import (TargetPoseEstimator, VisionPipeline,
                                               relative_pose_from_camera_pose, yaw_of_rotation)
from collab_uav_common.vision_model import (PoseParams, load_camera_model,
                                                load_target_model, rotation_from_rpy)
from collab_uav_sim.camera_render import CameraRenderer, RenderSettings, pose_target_in_camera


def _world_scene(rng: np.random.Generator, distance: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rear and front UAV world poses: front `distance` ahead (body to body), small lateral and
    vertical offsets, relative yaw +-15 deg, front tilt +-8 deg, rear tilt +-3 deg."""
    yaw_r = rng.uniform(-math.pi, math.pi)
    R_r = rotation_from_rpy(*np.radians(rng.uniform(-3, 3, 2)), yaw_r)
    p_r = np.array([rng.uniform(-2, 2), rng.uniform(-2, 2), 1.0])
    offset = np.array([distance, rng.uniform(-0.15, 0.15), rng.uniform(-0.05, 0.1)])
    level_r = rotation_from_rpy(0.0, 0.0, yaw_r)
    p_f = p_r + level_r @ offset
    R_f = rotation_from_rpy(*np.radians(rng.uniform(-8, 8, 2)),
                            yaw_r + math.radians(rng.uniform(-15, 15)))
    return p_r, R_r, p_f, R_f


def _truth(p_r: np.ndarray, R_r: np.ndarray, p_f: np.ndarray, R_f: np.ndarray
           ) -> tuple[np.ndarray, float]:
    return R_r.T @ (p_f - p_r), yaw_of_rotation(R_r.T @ R_f)


def _estimator(**pose: object) -> TargetPoseEstimator:
    return TargetPoseEstimator(load_target_model(), load_camera_model(),
                               replace(PoseParams(), **pose))


def _exact_points(est: TargetPoseEstimator, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    cam = est.target.points @ R.T + t
    return cam[:, :2] / cam[:, 2:3]


def test_frame_chain_recovers_the_relative_pose_of_the_simulator() -> None:
    target, camera = load_target_model(), load_camera_model()
    rng = np.random.default_rng(0)
    for _ in range(20):
        p_r, R_r, p_f, R_f = _world_scene(rng, rng.uniform(1, 4))
        R, t = pose_target_in_camera(p_r, R_r, p_f, R_f, camera.R_body_camera,
                                     camera.p_body_camera, target.R_body_target,
                                     target.p_body_target)
        R_rf, p_rf = relative_pose_from_camera_pose(R, t, camera, target)
        np.testing.assert_allclose(p_rf, R_r.T @ (p_f - p_r), atol=1e-12)
        np.testing.assert_allclose(R_rf, R_r.T @ R_f, atol=1e-12)


def test_exact_correspondences_give_exact_x_y_yaw() -> None:
    est = _estimator()
    rng = np.random.default_rng(1)
    for _ in range(10):
        p_r, R_r, p_f, R_f = _world_scene(rng, rng.uniform(1.5, 4))
        R, t = pose_target_in_camera(p_r, R_r, p_f, R_f, est.camera.R_body_camera,
                                     est.camera.p_body_camera, est.target.R_body_target,
                                     est.target.p_body_target)
        result = est.from_normalized(range(6), _exact_points(est, R, t))
        assert result.ok and result.reason == 'ok'
        m = result.measurement
        rel, yaw = _truth(p_r, R_r, p_f, R_f)
        assert m.x == pytest.approx(rel[0], abs=1e-8)
        assert m.y == pytest.approx(rel[1], abs=1e-8)
        assert m.yaw == pytest.approx(yaw, abs=1e-8)
        assert m.markers_used == tuple(range(6))
        np.testing.assert_allclose(m.camera_in_target, -R.T @ t, atol=1e-8)


def test_levelled_measurement_uses_rear_roll_and_pitch() -> None:
    est = _estimator()
    roll, pitch = math.radians(4.0), math.radians(-6.0)
    R_r = rotation_from_rpy(roll, pitch, 0.3)
    p_r = np.zeros(3)
    p_f = rotation_from_rpy(0, 0, 0.3) @ np.array([2.5, 0.1, 0.05])
    R_f = rotation_from_rpy(0.02, -0.03, 0.3 + 0.2)
    R, t = pose_target_in_camera(p_r, R_r, p_f, R_f, est.camera.R_body_camera,
                                 est.camera.p_body_camera, est.target.R_body_target,
                                 est.target.p_body_target)
    m = est.from_normalized(range(6), _exact_points(est, R, t), rear_roll_pitch=(roll, pitch))
    assert m.measurement is not None and m.measurement.levelled
    assert (m.measurement.x, m.measurement.y, m.measurement.z) == pytest.approx((2.5, 0.1, 0.05),
                                                                                abs=1e-8)
    assert m.measurement.yaw == pytest.approx(0.2, abs=1e-8)


def test_outlier_is_rejected_by_the_reprojection_gate_with_a_reason() -> None:
    est = _estimator(max_rms_px=3.0)
    R, t = np.eye(3), np.array([0.0, 0.05, 2.4])
    uv = _exact_points(est, R, t)
    uv[2] += np.array([25.0, -15.0]) / est.camera.mean_focal  # one wrong blob, ~30 px off
    result = est.from_normalized(range(6), uv)
    assert result.measurement is None
    assert 'reprojection rms' in result.reason and 'gate' in result.reason


def test_too_few_markers_and_bad_ids_are_rejected_with_a_reason() -> None:
    est = _estimator()
    uv = _exact_points(est, np.eye(3), np.array([0.0, 0.0, 2.0]))
    few = est.from_normalized([0, 1, 2], uv[:3])
    assert not few.ok and 'only 3 markers' in few.reason
    dup = est.from_normalized([0, 0, 1, 2], uv[:4])
    assert not dup.ok and 'invalid' in dup.reason


def _blobs_for(est: TargetPoseEstimator, R: np.ndarray, t: np.ndarray,
               colour_of_marker: list[int], names: tuple[str, ...]) -> list[Blob]:
    cam = est.target.points @ R.T + t
    px, _ = cv2.projectPoints(cam.reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                              est.camera.camera_matrix, est.camera.distortion)
    return [Blob(colour=c, colour_name=names[c], centroid=(float(p[0]), float(p[1])), area=100,
                 bbox=(0, 0, 10, 10), fill=0.78) for c, p in zip(colour_of_marker,
                                                                   px.reshape(-1, 2))]


def test_repeated_colours_are_labelled_by_permutation_search() -> None:
    target = replace(load_target_model(), colours=('a', 'b', 'c', 'a', 'b', 'c'))
    est = TargetPoseEstimator(target, load_camera_model(), colour_names=('a', 'b', 'c'))
    assert est.markers_per_colour == (2, 2, 2)
    R = Rotation.from_euler('yx', [12, -4], degrees=True).as_matrix()
    t = np.array([0.1, 0.05, 2.0])
    blobs = _blobs_for(est, R, t, [0, 1, 2, 0, 1, 2], ('a', 'b', 'c'))
    shuffled = [blobs[i] for i in (5, 3, 0, 4, 1, 2)]
    result = est.from_blobs(shuffled)
    assert result.ok
    assert sorted(result.measurement.markers_used) == list(range(6))
    np.testing.assert_allclose(result.measurement.t_cam_target, t, atol=1e-6)


def test_blobs_of_unique_colours_are_labelled_by_colour() -> None:
    est = _estimator()
    R, t = np.eye(3), np.array([-0.1, 0.0, 3.0])
    names = est.colour_names
    blobs = _blobs_for(est, R, t, list(range(6)), names)[::-1]
    result = est.from_blobs(blobs[:5])
    assert result.ok and sorted(result.measurement.markers_used) == [1, 2, 3, 4, 5]
    np.testing.assert_allclose(result.measurement.t_cam_target, t, atol=1e-6)


@pytest.fixture(scope='module')
def rendered_sweep() -> dict[float, list[tuple[object, object, tuple]]]:
    """Frames rendered over 1-4 m (body to body) with the pipeline's results and the truth."""
    renderer = CameraRenderer.from_config(
        settings=RenderSettings(noise_sigma=3.0, blur_sigma=0.5, gain_jitter=0.15),
        rng=np.random.default_rng(77))
    pipeline = VisionPipeline.from_config(use_roi=False)  # independent scenes: no tracking
    rng = np.random.default_rng(78)
    sweep: dict[float, list[tuple[object, object, tuple]]] = {}
    for distance in (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0):
        pipeline.reset()
        runs = []
        for _ in range(60 if distance == 2.5 else 30):
            scene = _world_scene(rng, distance)
            frame = renderer.render_from_poses(*scene, rng=rng)
            result = pipeline.process(frame.image)
            runs.append((frame, result, scene, list(pipeline.last_blobs)))
        sweep[distance] = runs
    return sweep


def test_all_visible_markers_are_found_from_1_to_4_m(rendered_sweep: dict) -> None:
    names = load_target_model().colours
    frames = complete = 0
    for runs in rendered_sweep.values():
        for frame, _, _, blobs in runs:
            frames += 1
            found: dict[str, tuple[float, float]] = {}
            for b in blobs:  # largest blob of each colour first
                found.setdefault(b.colour_name, b.centroid)
            complete += all(
                names[i] in found and np.hypot(*(np.array(found[names[i]])
                                                 - frame.centroids_px[i])) < 1.0
                for i in np.flatnonzero(frame.visible))
    assert complete >= 0.99 * frames


def test_measurements_exist_whenever_four_markers_are_visible(rendered_sweep: dict) -> None:
    eligible = ok = 0
    for runs in rendered_sweep.values():
        for frame, result, _, _ in runs:
            if frame.visible.sum() >= 4:
                eligible += 1
                ok += result.ok
    assert ok >= 0.99 * eligible


def test_horizontal_position_error_below_3_cm_median_at_2_5_m(rendered_sweep: dict) -> None:
    errors, yaw_errors = [], []
    for _, result, scene, _ in rendered_sweep[2.5]:
        assert result.ok, result.reason
        rel, yaw = _truth(*scene)
        m = result.measurement
        errors.append(math.hypot(m.x - rel[0], m.y - rel[1]))
        yaw_errors.append(abs(math.remainder(m.yaw - yaw, 2 * math.pi)))
    assert np.median(errors) < 0.03
    assert np.degrees(np.median(yaw_errors)) < 2.0


def test_roi_tracking_gives_the_full_frame_result_on_a_smooth_trajectory() -> None:
    renderer = CameraRenderer.from_config(settings=RenderSettings(noise_sigma=3.0),
                                          rng=np.random.default_rng(5))
    tracked = VisionPipeline.from_config(use_roi=True)
    full = VisionPipeline.from_config(use_roi=False)
    R_r, p_r = np.eye(3), np.zeros(3)
    for k in range(40):
        s = k / 39.0
        # approaching from 3.5 m to 1.8 m while sliding sideways and yawing
        p_f = np.array([3.5 - 1.7 * s, 0.4 * math.sin(4 * s), 0.05 * math.cos(3 * s)])
        R_f = rotation_from_rpy(0.05 * math.sin(5 * s), 0.04, 0.25 * math.sin(3 * s))
        image = renderer.render_from_poses(p_r, R_r, p_f, R_f, rng=np.random.default_rng(k)).image
        a, b = tracked.process(image), full.process(image)
        assert a.ok and b.ok
        assert a.measurement.markers_used == b.measurement.markers_used
        assert a.measurement.x == pytest.approx(b.measurement.x, abs=1e-9)
        assert a.measurement.y == pytest.approx(b.measurement.y, abs=1e-9)
        assert a.measurement.x == pytest.approx(p_f[0], abs=0.03)


def test_measurement_covariance_matches_monte_carlo_spread() -> None:
    """At 2.5 m with 0.5 px centroid noise the predicted std of x, y, yaw is within 35 % of
    the observed spread (first-order propagation is adequate at this noise level)."""
    est = _estimator(pixel_sigma_px=0.5)
    camera = est.camera
    R = Rotation.from_euler('yx', [8, -3], degrees=True).as_matrix()
    t = np.array([0.05, 0.05, 2.2])
    exact = _exact_points(est, R, t)
    reference = est.from_normalized(range(6), exact).measurement
    assert reference is not None and reference.covariance.shape == (4, 4)
    rng = np.random.default_rng(12)
    samples = []
    for _ in range(300):
        noisy = exact + rng.normal(0.0, 0.5, exact.shape) / camera.mean_focal
        m = est.from_normalized(range(6), noisy).measurement
        samples.append((m.x, m.y, m.yaw))
    observed = np.std(np.array(samples), axis=0)
    predicted = np.sqrt(np.diag(reference.covariance)[[0, 1, 3]])
    np.testing.assert_allclose(predicted, observed, rtol=0.35)


def test_pipeline_refuses_frames_of_the_wrong_size_and_bad_images() -> None:
    from collab_uav_estimation.segmentation import SegmentationError

    pipeline = VisionPipeline.from_config()
    result = pipeline.process(np.zeros((720, 1280, 3), np.uint8))
    assert not result.ok and 'does not match the camera model' in result.reason
    empty = pipeline.process(np.full((360, 640, 3), 128, np.uint8))
    assert not empty.ok and 'only 0 markers' in empty.reason
    with pytest.raises(SegmentationError):
        pipeline.process(np.zeros((360, 640), np.uint8))


def test_non_planar_variant_with_two_markers_out_of_plane_is_measured() -> None:
    """The documented alternative layout (2 markers 10 cm towards the camera) runs through the
    same renderer and pipeline, with cm-level position and sub-degree yaw at 2.5 m."""
    base = load_target_model()
    points = base.points.copy()
    points[[1, 4], 2] = -0.10  # middle column on 10 cm posts (z points away from the camera)
    target = replace(base, points=points)
    assert not target.is_planar
    camera = load_camera_model()
    renderer = CameraRenderer(camera.camera_matrix, camera.distortion, camera.width,
                              camera.height, target.points, target.radius, target.bgr,
                              settings=RenderSettings(noise_sigma=3.0, draw_board=False),
                              R_body_camera=camera.R_body_camera,
                              p_body_camera=camera.p_body_camera,
                              R_body_target=target.R_body_target,
                              p_body_target=target.p_body_target,
                              rng=np.random.default_rng(1))
    from collab_uav_common.vision_model import (load_colour_models,
                                                    load_segmentation_params)
    pipeline = VisionPipeline(target, camera, load_colour_models(), load_segmentation_params(),
                              use_roi=False)
    rng = np.random.default_rng(2)
    pos, yaw_err = [], []
    for _ in range(20):
        scene = _world_scene(rng, 2.5)
        result = pipeline.process(renderer.render_from_poses(*scene, rng=rng).image)
        assert result.ok, result.reason
        rel, yaw = _truth(*scene)
        pos.append(math.hypot(result.measurement.x - rel[0], result.measurement.y - rel[1]))
        yaw_err.append(abs(math.remainder(result.measurement.yaw - yaw, 2 * math.pi)))
    assert np.median(pos) < 0.03
    assert np.degrees(np.median(yaw_err)) < 1.0


def test_a_larger_background_object_of_a_marker_colour_is_rejected_as_outlier() -> None:
    """A red disc in the background, larger than the red marker, is the largest red blob; the
    RMS gate fails, leave-one-out drops it and the smaller red blob (the marker) is used."""
    renderer = CameraRenderer.from_config(settings=RenderSettings(noise_sigma=2.0),
                                          rng=np.random.default_rng(3))
    pipeline = VisionPipeline.from_config(use_roi=False)
    p_f = np.array([2.5, 0.1, 0.05])
    frame = renderer.render_from_poses(np.zeros(3), np.eye(3), p_f, np.eye(3),
                                       rng=np.random.default_rng(4))
    image = frame.image.copy()
    red = tuple(int(v) for v in load_target_model().bgr[0])
    cv2.circle(image, (560, 300), 14, red, -1, cv2.LINE_AA)
    result = pipeline.process(image)
    assert result.ok, result.reason
    assert sorted(result.measurement.markers_used) == list(range(6))
    assert result.measurement.x == pytest.approx(2.5, abs=0.03)
    assert result.measurement.y == pytest.approx(0.1, abs=0.03)
