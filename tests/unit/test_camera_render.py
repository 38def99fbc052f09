"""Camera renderer (collab_uav_sim.camera_render): geometry against cv2.projectPoints,
visibility, determinism, labels, image formats."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from collab_uav_sim.camera_render import (CameraRenderer, RenderSettings,
                                          pose_target_in_camera)

QUIET = RenderSettings(noise_sigma=0.0, draw_body=False)


def _pose(yaw_deg: float, tilt_deg: float, t: tuple[float, float, float]
          ) -> tuple[np.ndarray, np.ndarray]:
    R = Rotation.from_euler('yx', [yaw_deg, tilt_deg], degrees=True).as_matrix()
    return R, np.array(t, dtype=float)


def _blank_twin(renderer: CameraRenderer) -> CameraRenderer:
    """Same renderer, markers painted in the board colour: the image without marker contrast."""
    return CameraRenderer(renderer.camera_matrix, renderer.distortion, renderer.width,
                          renderer.height, renderer.marker_points, renderer.marker_radius,
                          np.tile(renderer.board_bgr, (len(renderer.marker_points), 1)),
                          renderer.board_size, tuple(renderer.board_bgr), settings=QUIET)


@pytest.mark.parametrize('yaw, tilt, t', [
    (0.0, 0.0, (0.0, 0.1, 1.5)),
    (15.0, -8.0, (0.25, 0.05, 2.5)),
    (-12.0, 6.0, (-0.6, 0.25, 1.6)),   # near the image corner: strong distortion
    (5.0, 3.0, (0.3, -0.2, 4.0)),
])
def test_rendered_disc_centroids_match_projected_marker_centres(yaw: float, tilt: float,
                                                                t: tuple) -> None:
    renderer = CameraRenderer.from_config(settings=QUIET)
    blank = _blank_twin(renderer)
    R, tv = _pose(yaw, tilt, t)
    frame = renderer.render(R, tv)
    plain = blank.render(R, tv)
    weight = np.abs(frame.image.astype(float) - plain.image.astype(float)).sum(axis=2)
    expected, _ = cv2.projectPoints(renderer.marker_points @ R.T + tv, np.zeros(3), np.zeros(3),
                                    renderer.camera_matrix, renderer.distortion)
    expected = expected.reshape(-1, 2)
    np.testing.assert_allclose(frame.centroids_px, expected, atol=1e-9)
    assert frame.visible.sum() >= 4
    half = int(np.ceil(renderer.camera_matrix[0, 0] * renderer.marker_radius / tv[2] * 1.6)) + 3
    for i in np.flatnonzero(frame.visible):
        cx, cy = np.rint(expected[i]).astype(int)
        win = weight[cy - half:cy + half + 1, cx - half:cx + half + 1]
        ys, xs = np.mgrid[cy - half:cy + half + 1, cx - half:cx + half + 1]
        centroid = np.array([(win * xs).sum(), (win * ys).sum()]) / win.sum()
        assert np.linalg.norm(centroid - expected[i]) < 0.5


def test_same_seed_gives_identical_frames_and_another_seed_differs() -> None:
    settings = RenderSettings(noise_sigma=3.0, gain_jitter=0.2)
    R, t = _pose(10, 3, (0.1, 0.1, 2.5))
    a = CameraRenderer.from_config(settings=settings, rng=np.random.default_rng(4))
    b = CameraRenderer.from_config(settings=settings, rng=np.random.default_rng(4))
    img_a = a.render(R, t, np.random.default_rng(9)).image
    img_b = b.render(R, t, np.random.default_rng(9)).image
    img_c = b.render(R, t, np.random.default_rng(10)).image
    assert np.array_equal(img_a, img_b)
    assert not np.array_equal(img_a, img_c)


def test_target_behind_camera_or_facing_away_is_not_drawn() -> None:
    renderer = CameraRenderer.from_config(settings=QUIET)
    empty = renderer._background
    behind = renderer.render(np.eye(3), np.array([0.0, 0.0, -2.0]))
    assert not behind.visible.any()
    assert behind.bbox is None
    assert np.array_equal(behind.image, empty)
    assert np.isnan(behind.centroids_px).all()
    # rotated 180 deg about the vertical: the camera sees the back of the board
    away = renderer.render(Rotation.from_euler('y', 180, degrees=True).as_matrix(),
                           np.array([0.0, 0.0, 2.0]))
    assert not away.visible.any()
    assert np.array_equal(away.image, empty)


def test_markers_out_of_frame_are_not_visible() -> None:
    renderer = CameraRenderer.from_config(settings=QUIET)
    # target shifted right so that only the left column stays in the image
    frame = renderer.render(np.eye(3), np.array([1.0, 0.1, 1.5]))
    assert frame.visible[[0, 3]].all()
    assert not frame.visible[[1, 2, 4, 5]].any()
    far_left = renderer.render(np.eye(3), np.array([-6.0, 0.0, 1.5]))
    assert not far_left.visible.any()


def test_label_mask_marks_each_visible_disc_with_its_index() -> None:
    renderer = CameraRenderer.from_config(settings=QUIET)
    frame = renderer.render(*_pose(5, 2, (0.0, 0.1, 2.0)), with_labels=True)
    assert frame.labels is not None and frame.labels.shape == (360, 640)
    for i in range(6):
        ys, xs = np.nonzero(frame.labels == i + 1)
        area_expected = np.pi * (renderer.camera_matrix[0, 0] * renderer.marker_radius / 2.0) ** 2
        assert xs.size == pytest.approx(area_expected, rel=0.25)
        assert np.hypot(xs.mean() - frame.centroids_px[i, 0],
                        ys.mean() - frame.centroids_px[i, 1]) < 0.5


def test_render_from_poses_uses_both_mountings() -> None:
    renderer = CameraRenderer.from_config(settings=QUIET)
    R_r = Rotation.from_euler('zyx', [30, 2, -3], degrees=True).as_matrix()
    R_f = Rotation.from_euler('zyx', [38, -4, 1], degrees=True).as_matrix()
    p_r = np.array([1.0, 2.0, 1.0])
    p_f = p_r + R_r @ np.array([2.5, 0.2, 0.1])
    a = renderer.render_from_poses(p_r, R_r, p_f, R_f)
    R, t = pose_target_in_camera(p_r, R_r, p_f, R_f, renderer.R_body_camera,
                                 renderer.p_body_camera, renderer.R_body_target,
                                 renderer.p_body_target)
    assert np.array_equal(a.image, renderer.render(R, t).image)
    # front 2.5 m ahead: camera-to-target depth = 2.5 - camera offset + target offset
    expected_depth = 2.5 - renderer.p_body_camera[0] + renderer.p_body_target[0]
    assert t[2] == pytest.approx(expected_depth, abs=0.05)
    assert a.visible.all()


def test_hd_option_renders_1280x720_with_scaled_geometry() -> None:
    sd = CameraRenderer.from_config(settings=QUIET)
    hd = CameraRenderer.from_config(settings=QUIET, hd=True)
    R, t = _pose(0, 0, (0.0, 0.1, 2.0))
    a, b = sd.render(R, t), hd.render(R, t)
    assert b.image.shape == (720, 1280, 3) and b.image.dtype == np.uint8
    assert a.image.shape == (360, 640, 3)
    np.testing.assert_allclose((b.centroids_px + 0.5) / 2.0 - 0.5, a.centroids_px, atol=1e-6)


def test_pixel_noise_has_the_requested_spread() -> None:
    renderer = CameraRenderer.from_config(settings=RenderSettings(noise_sigma=4.0))
    noisy = renderer.render(np.eye(3), np.array([0.0, 0.0, -1.0]), np.random.default_rng(1))
    diff = noisy.image.astype(float) - renderer._background.astype(float)
    assert np.std(diff) == pytest.approx(4.0, rel=0.1)


def test_front_uav_to_the_left_and_above_appears_left_and_up_in_the_image() -> None:
    """REP 103 check of the mountings: body +y (left) -> smaller u, body +z (up) -> smaller v."""
    renderer = CameraRenderer.from_config(settings=QUIET)
    eye = np.eye(3)
    ahead = renderer.render_from_poses(np.zeros(3), eye, np.array([2.5, 0.0, 0.0]), eye)
    left = renderer.render_from_poses(np.zeros(3), eye, np.array([2.5, 0.3, 0.0]), eye)
    up = renderer.render_from_poses(np.zeros(3), eye, np.array([2.5, 0.0, 0.2]), eye)
    assert np.all(left.centroids_px[:, 0] < ahead.centroids_px[:, 0] - 50)
    assert np.all(up.centroids_px[:, 1] < ahead.centroids_px[:, 1] - 30)
    # the red marker (target x = -0.2, y = -0.1: left, top as seen from behind) is top-left
    red, green, yellow = ahead.centroids_px[[0, 1, 3]]
    assert red[0] < green[0] - 40 and red[1] < yellow[1] - 40


def test_bad_poses_and_configs_raise_typed_errors(tmp_path) -> None:
    from collab_uav_common.errors import ConfigError
    from collab_uav_sim.camera_render import CameraRenderError

    renderer = CameraRenderer.from_config(settings=QUIET)
    with pytest.raises(CameraRenderError):
        renderer.render(np.full((3, 3), np.nan), np.zeros(3))
    with pytest.raises(CameraRenderError):
        renderer.render(np.eye(2), np.zeros(3))
    broken = tmp_path / 'target.yaml'
    broken.write_text('target: {markers: []}\n')
    with pytest.raises(ConfigError):
        CameraRenderer.from_config(target=str(broken))
