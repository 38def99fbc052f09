"""Speed benchmark of the camera pipeline (segmentation + RPnP) and of the camera renderer.

Targets: segmentation + RPnP <= 3 ms median at 640x360 and <= 10 ms at
1280x720 on one core. Timings belong here, not in unit tests. (The simulator's camera renderer,
target >= 30 fps, is timed by ``python -m bench.camera``.)

Run: ``python -m bench.vision`` (prints a table; ``run()`` returns a dict).
Pin to one core for the "one core" figure, e.g. ``taskset -c 0 python -m ...``; OpenCV's own
threads are disabled here (cv2.setNumThreads(0)) for the same reason.
"""
from __future__ import annotations

import json
import time
from collections.abc import Callable

import cv2
import numpy as np
from collab_uav_estimation.rpnp import solve_rpnp
from collab_uav_estimation.segmentation import undistort_points
from collab_uav_estimation.target_pose import VisionPipeline
from collab_uav_common.vision_model import (
    load_camera_model,
    load_target_model,
    rotation_from_rpy,
)

__all__ = ['run']


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times) * 1e3)


def _frames(hd: bool, count: int) -> list[np.ndarray]:
    """Synthetic frames of the target at ~2-3 m (its own small drawing: this package does not
    depend on the simulator; the simulator's renderer is timed by bench.camera)."""
    camera = load_camera_model(hd=hd)
    target = load_target_model()
    rng = np.random.default_rng(2)
    h, w = camera.height, camera.width
    rows = np.linspace(60.0, 200.0, h, dtype=np.float32)[:, None, None]
    background = np.broadcast_to(rows, (h, w, 3)).astype(np.float32)
    background = np.clip(background + rng.normal(0, 8, (h, w, 3)), 0, 255).astype(np.uint8)
    circle = np.column_stack((np.cos(np.linspace(0, 2 * np.pi, 40, endpoint=False)),
                              np.sin(np.linspace(0, 2 * np.pi, 40, endpoint=False)),
                              np.zeros(40))) * target.radius
    frames = []
    for k in range(count):
        R_f = rotation_from_rpy(0.03, -0.02, 0.2 * np.sin(k / 4))
        p_f = np.array([2.5 + 0.5 * np.sin(k / 5), 0.2 * np.cos(k / 7), 0.05])
        # target -> camera: camera at the rear body (identity pose), target on the front body
        R_wt, p_wt = R_f @ target.R_body_target, p_f + R_f @ target.p_body_target
        R = camera.R_body_camera.T @ R_wt
        t = camera.R_body_camera.T @ (p_wt - camera.p_body_camera)
        image = background.copy()
        noise = rng.normal(0.0, 3.0, (h, w, 3))
        image = np.clip(image + noise, 0, 255).astype(np.uint8)
        for centre, bgr in zip(target.points, target.bgr):
            ring = (centre + circle) @ R.T + t
            px, _ = cv2.projectPoints(ring, np.zeros(3), np.zeros(3), camera.camera_matrix,
                                      camera.distortion)
            pts = np.rint(px.reshape(1, -1, 2) * 16).astype(np.int32)
            cv2.fillPoly(image, pts, tuple(int(v) for v in bgr), cv2.LINE_AA, shift=4)
        frames.append(image)
    return frames


def run(repeats: int = 200) -> dict[str, float]:
    """Median times [ms] of each stage at 640x360 and 1280x720 (wall clock, one thread)."""
    cv2.setNumThreads(0)
    out: dict[str, float] = {}
    for tag, hd in (('360p', False), ('720p', True)):
        frames = _frames(hd, 30)
        full = VisionPipeline.from_config(hd=hd, use_roi=False)
        tracked = VisionPipeline.from_config(hd=hd, use_roi=True)
        idx = iter(range(10**9))

        def next_frame() -> np.ndarray:
            return frames[next(idx) % len(frames)]

        out[f'segment_full_{tag}_ms'] = _median_ms(lambda: full.segmenter.detect(next_frame()),
                                                   repeats)
        out[f'pipeline_full_{tag}_ms'] = _median_ms(lambda: full.process(next_frame()), repeats)
        out[f'pipeline_roi_{tag}_ms'] = _median_ms(lambda: tracked.process(next_frame()),
                                                   repeats)
        result = full.process(frames[0])
        blobs = full.last_blobs
        pts = undistort_points(np.array([b.centroid for b in blobs]), full.estimator.camera)
        obj = full.estimator.target.points[[b.colour for b in blobs]]
        out[f'undistort_{tag}_ms'] = _median_ms(
            lambda: undistort_points(np.array([b.centroid for b in blobs]),
                                     full.estimator.camera), repeats)
        out[f'rpnp_only_{tag}_ms'] = _median_ms(
            lambda: solve_rpnp(obj, pts, refine=False, check_flip=False), repeats)
        out[f'rpnp_refined_{tag}_ms'] = _median_ms(
            lambda: solve_rpnp(obj, pts, refine=True, check_flip=False), repeats)
        out[f'rpnp_refined_flip_{tag}_ms'] = _median_ms(
            lambda: solve_rpnp(obj, pts, refine=True, check_flip=True), repeats)
        out[f'measurement_ok_{tag}'] = float(result.ok)
    return out


if __name__ == '__main__':
    for key, value in run().items():
        print(f'{key:32s} {value:9.3f}')
    print(json.dumps({'note': 'median over repeats; pin with taskset -c 0 for one core'}))
