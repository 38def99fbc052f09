"""Colour segmentation (collab_uav_estimation.segmentation): lookup table against the exact rule,
blobs and centroids, ROI, undistortion, colour-model fitting and its command line."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from collab_uav_estimation import fit_colours
from collab_uav_estimation.segmentation import (MarkerSegmenter, SegmentationError,
                                                bgr_to_ycbcr, build_colour_lut, classify_pixels,
                                                evaluate_colour_models, fit_colour_models,
                                                undistort_points)
from collab_uav_common.vision_model import (SegmentationParams, colour_models_from_mapping,
                                                load_camera_model, load_colour_models,
                                                load_target_model)
from collab_uav_sim.camera_render import CameraRenderer, RenderSettings


def _rendered_set(seed: int, count: int, gains: tuple[float, float] = (0.7, 1.3)
                  ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Frames + label masks over 1-4 m, yaw +-20 deg, tilt +-8 deg, brightness gains."""
    rng = np.random.default_rng(seed)
    renderer = CameraRenderer.from_config(
        settings=RenderSettings(noise_sigma=3.0, blur_sigma=0.6),
        rng=np.random.default_rng(seed + 1000))
    frames, masks = [], []
    for _ in range(count):
        R = Rotation.from_euler('yx', [rng.uniform(-20, 20), rng.uniform(-8, 8)],
                                degrees=True).as_matrix()
        t = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.1, 0.2), rng.uniform(1.0, 4.0)])
        out = renderer.render(R, t, rng, lighting_gain=rng.uniform(*gains), with_labels=True)
        frames.append(out.image)
        masks.append(out.labels)
    return frames, masks


def test_bgr_to_ycbcr_matches_opencv() -> None:
    pixels = np.random.default_rng(0).integers(0, 256, (1, 500, 3), dtype=np.uint8)
    ours = bgr_to_ycbcr(pixels)
    ycrcb = cv2.cvtColor(pixels, cv2.COLOR_BGR2YCrCb).astype(float)
    np.testing.assert_allclose(ours[..., 0], ycrcb[..., 0], atol=1.0)
    np.testing.assert_allclose(ours[..., 1], ycrcb[..., 2], atol=1.0)
    np.testing.assert_allclose(ours[..., 2], ycrcb[..., 1], atol=1.0)


def test_lookup_table_equals_the_exact_mahalanobis_rule_at_bin_centres() -> None:
    models = load_colour_models()
    lut = build_colour_lut(models)
    levels = 1 << models.lut_bits
    idx = np.random.default_rng(1).integers(0, levels, (2000, 3))
    width = 256 // levels
    centres = (idx * width + (width - 1) / 2.0)
    assert np.array_equal(lut[idx[:, 0], idx[:, 1], idx[:, 2]].astype(np.uint8),
                          classify_pixels(centres, models))
    # and the per-frame lookup (calcBackProject) reads that table
    seg = MarkerSegmenter(models)
    img = (idx * width + 1).astype(np.uint8).reshape(1, -1, 3)
    assert np.array_equal(seg.classify(img).ravel(), lut[idx[:, 0], idx[:, 1], idx[:, 2]])


def test_default_models_recall_markers_and_reject_background_on_rendered_frames() -> None:
    frames, masks = _rendered_set(seed=21, count=12)
    stats = evaluate_colour_models(load_colour_models(), frames, masks)
    assert stats['recall'] >= 0.99
    assert stats['background_fpr'] < 1e-4
    assert stats['wrong_colour'] < 1e-3


@pytest.mark.parametrize('features', ['ycbcr', 'cbcr'])
def test_fitted_models_classify_held_out_frames(features: str) -> None:
    names = load_target_model().colours
    train_f, train_m = _rendered_set(seed=1, count=16)
    test_f, test_m = _rendered_set(seed=2, count=10)
    models = fit_colour_models(train_f, train_m, names=names, features=features)
    assert models.names == names
    stats = evaluate_colour_models(models, test_f, test_m)
    assert stats['recall'] >= 0.99
    assert stats['background_fpr'] < 1e-3
    assert stats['wrong_colour'] < 1e-3


def test_fit_pools_markers_that_share_a_colour() -> None:
    frames, masks = _rendered_set(seed=3, count=4)
    shared = ['a', 'a', 'b', 'b', 'c', 'c']
    models = fit_colour_models(frames, masks, marker_colours=shared)
    assert models.names == ('a', 'b', 'c')


def test_fit_rejects_inconsistent_input() -> None:
    frames, masks = _rendered_set(seed=3, count=2)
    with pytest.raises(SegmentationError):
        fit_colour_models(frames, masks[:1])
    with pytest.raises(SegmentationError, match='no marker pixels'):
        fit_colour_models(frames, [np.zeros_like(m) for m in masks])


def _disc_image(centres: list[tuple[float, float]], colours: list[tuple[int, int, int]],
                radius: float, size: tuple[int, int] = (360, 640)) -> np.ndarray:
    """Grey image with anti-aliased discs drawn at 16x resolution (sub-pixel centres)."""
    h, w = size
    img = np.full((h, w, 3), 120, np.uint8)
    for (x, y), bgr in zip(centres, colours):
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), int(round(radius * 16)), bgr,
                   -1, cv2.LINE_AA, shift=4)
    return img


def test_detect_finds_one_blob_per_colour_with_subpixel_centroids() -> None:
    target = load_target_model()
    models = load_colour_models()
    seg = MarkerSegmenter(models)
    rng = np.random.default_rng(4)
    centres = [(100 + 80 * i + rng.uniform(-0.5, 0.5), 150 + rng.uniform(-0.5, 0.5))
               for i in range(6)]
    img = _disc_image(centres, [tuple(int(v) for v in c) for c in target.bgr], radius=9.3)
    blobs = seg.detect(img)
    assert [b.colour_name for b in blobs] == list(models.names)
    for blob, centre in zip(blobs, centres):
        assert np.hypot(blob.centroid[0] - centre[0], blob.centroid[1] - centre[1]) < 0.15
        assert 0.6 < blob.fill < 0.9


def test_detect_gates_speckle_and_keeps_the_largest_blob_per_colour() -> None:
    target = load_target_model()
    seg = MarkerSegmenter(load_colour_models())
    red = tuple(int(v) for v in target.bgr[0])
    img = _disc_image([(200.0, 100.0), (400.0, 200.0)], [red, red], radius=4.0)
    img[50, 50] = red          # single-pixel speckle
    img = cv2.circle(img, (300, 300), 12, red, -1)  # the largest red blob
    blobs = seg.detect(img)
    assert len(blobs) == 1
    assert blobs[0].centroid == pytest.approx((300.0, 300.0), abs=0.05)


def test_blobs_touching_the_image_edge_are_rejected() -> None:
    target = load_target_model()
    seg = MarkerSegmenter(load_colour_models())
    red = tuple(int(v) for v in target.bgr[0])
    img = _disc_image([(3.0, 100.0)], [red], radius=8.0)
    assert seg.detect(img) == []
    keep = MarkerSegmenter(load_colour_models(), SegmentationParams(reject_border=False))
    assert len(keep.detect(img)) == 1


def test_roi_restricts_the_search_and_keeps_full_image_coordinates() -> None:
    target = load_target_model()
    seg = MarkerSegmenter(load_colour_models())
    colours = [tuple(int(v) for v in c) for c in target.bgr[:2]]
    img = _disc_image([(150.3, 120.6), (500.2, 250.1)], colours, radius=8.0)
    full = seg.detect(img)
    inside = seg.detect(img, roi=(100, 80, 220, 170))
    assert len(full) == 2 and len(inside) == 1
    assert inside[0].centroid == pytest.approx(full[0].centroid, abs=1e-9)
    assert seg.detect(img, roi=(600, 300, 600, 300)) == []


def test_bad_images_raise_segmentation_error() -> None:
    seg = MarkerSegmenter(load_colour_models())
    for bad in (np.zeros((10, 10), np.uint8), np.zeros((10, 10, 3), np.float32),
                np.zeros((0, 10, 3), np.uint8), 'image'):
        with pytest.raises(SegmentationError):
            seg.detect(bad)  # type: ignore[arg-type]
    with pytest.raises(SegmentationError, match='roi'):
        seg.detect(np.zeros((10, 10, 3), np.uint8), roi=(1, 2))  # type: ignore[arg-type]


def test_undistort_points_inverts_the_projection_over_the_whole_image() -> None:
    camera = load_camera_model()
    rng = np.random.default_rng(6)
    norm = np.column_stack((rng.uniform(-0.55, 0.55, 300), rng.uniform(-0.3, 0.4, 300)))
    px, _ = cv2.projectPoints(np.column_stack((norm, np.ones(300))), np.zeros(3), np.zeros(3),
                              camera.camera_matrix, camera.distortion)
    np.testing.assert_allclose(undistort_points(px.reshape(-1, 2), camera), norm, atol=2e-6)
    assert undistort_points(np.zeros((0, 2)), camera).shape == (0, 2)
    with pytest.raises(SegmentationError):
        undistort_points(np.array([[np.nan, 1.0]]), camera)


def test_fit_colours_command_line_writes_loadable_models(tmp_path: Path) -> None:
    frames, masks = _rendered_set(seed=8, count=6)
    (tmp_path / 'img').mkdir()
    (tmp_path / 'lab').mkdir()
    for i, (f, m) in enumerate(zip(frames, masks)):
        cv2.imwrite(str(tmp_path / 'img' / f'{i:02d}.png'), f)
        cv2.imwrite(str(tmp_path / 'lab' / f'{i:02d}.png'), m)
    out = tmp_path / 'models.yaml'
    status = fit_colours.main(['--images', str(tmp_path / 'img'), '--labels',
                               str(tmp_path / 'lab'), '--out', str(out)])
    assert status == 0
    models = colour_models_from_mapping(yaml.safe_load(out.read_text())['colour_models'])
    assert models.names == load_target_model().colours
    # a missing label file is a clean error, not a traceback
    (tmp_path / 'img' / 'extra.png').write_bytes(cv2.imencode('.png', frames[0])[1].tobytes())
    assert fit_colours.main(['--images', str(tmp_path / 'img'), '--labels',
                             str(tmp_path / 'lab'), '--out', str(out)]) == 2
