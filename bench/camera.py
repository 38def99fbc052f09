"""Speed benchmark of the camera renderer (target: >= 30 fps on one core).

Run: ``python -m bench.camera`` (``run()`` returns a dict). Pin to one core with
``taskset -c 0`` for the "one core" figure; OpenCV threads are disabled here.
"""
from __future__ import annotations

import time

import cv2
import numpy as np
from collab_uav_sim.camera_render import CameraRenderer, RenderSettings

__all__ = ['run']


def run(repeats: int = 100) -> dict[str, float]:
    """Median render time [ms] and frame rate at 640x360 and 1280x720, noise and blur on."""
    cv2.setNumThreads(0)
    out: dict[str, float] = {}
    for tag, hd in (('360p', False), ('720p', True)):
        renderer = CameraRenderer.from_config(
            hd=hd, settings=RenderSettings(noise_sigma=2.0, blur_sigma=0.5),
            rng=np.random.default_rng(3))
        rng = np.random.default_rng(4)
        times = []
        for k in range(repeats + 1):
            R = np.eye(3)
            t = np.array([0.1 * np.sin(k / 5), 0.05, 2.2 + 0.3 * np.cos(k / 7)])
            start = time.perf_counter()
            renderer.render(R, t, rng)
            if k:  # first call warms up
                times.append(time.perf_counter() - start)
        ms = float(np.median(times) * 1e3)
        out[f'render_{tag}_ms'] = ms
        out[f'render_{tag}_fps'] = 1e3 / ms
    return out


if __name__ == '__main__':
    for key, value in run().items():
        print(f'{key:24s} {value:9.3f}')
