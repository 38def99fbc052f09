"""Fit the marker colour models from labelled frames (command line).

Usage::

    collab-uav fit-colours --images DIR --labels DIR --out FILE
        [--features ycbcr|cbcr] [--target target] [--threshold D2] [--trim 0.05] [--ridge 2]

Input:

* ``--images DIR``: on-board frames (PNG/JPG/BMP, BGR as read by OpenCV). Use 20-50 frames that
  span the flight distances, angles, lighting and auto-exposure states (a model fitted under one
  lighting fails under another: reference/vision_filters.md §2.2).
* ``--labels DIR``: one 8-bit single-channel PNG per image with the **same file stem**; pixel
  value k (1..6) = marker k in the order of ``target.markers`` in ``config/target.yaml``, 0 =
  background. Paint the discs slightly inside their edge; the fit also erodes each mask by 1 px.

Output: ``--out FILE`` (YAML) holding a ``colour_models`` block (paste it into target.yaml, or
point the vision node at the file) and, as comments, recall / background false-positive rate on
the training frames. Markers sharing a colour name in target.yaml are pooled into one model.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
import yaml

from collab_uav_estimation.segmentation import (SegmentationError, evaluate_colour_models,
                                                fit_colour_models)
from collab_uav_common.vision_model import colour_models_to_mapping, load_target_model

_IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff')


def _read_pairs(images: Path, labels: Path) -> tuple[list[np.ndarray], list[np.ndarray],
                                                     list[str]]:
    frames, masks, names = [], [], []
    for path in sorted(images.iterdir()):
        if path.suffix.lower() not in _IMAGE_SUFFIXES:
            continue
        label_path = labels / (path.stem + '.png')
        if not label_path.is_file():
            raise SegmentationError(f'no label PNG {label_path} for image {path}')
        frame = cv2.imread(str(path), cv2.IMREAD_COLOR)
        mask = cv2.imread(str(label_path), cv2.IMREAD_UNCHANGED)
        if frame is None:
            raise SegmentationError(f'cannot read image {path}')
        if mask is None or mask.ndim != 2 or mask.dtype != np.uint8:
            raise SegmentationError(f'{label_path}: expected an 8-bit single-channel PNG')
        if mask.shape != frame.shape[:2]:
            raise SegmentationError(f'{label_path}: size {mask.shape} differs from the image')
        frames.append(frame)
        masks.append(mask)
        names.append(path.name)
    if not frames:
        raise SegmentationError(f'no images in {images}')
    return frames, masks, names


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog='collab-uav fit-colours',
                                     description=__doc__.split('\n', 1)[0])
    parser.add_argument('--images', required=True, type=Path, help='folder of frames')
    parser.add_argument('--labels', required=True, type=Path, help='folder of label PNGs')
    parser.add_argument('--out', required=True, type=Path, help='output YAML file')
    parser.add_argument('--features', choices=('ycbcr', 'cbcr'), default='ycbcr')
    parser.add_argument('--target', default='target', help='target config (name or path)')
    parser.add_argument('--threshold', type=float, default=None,
                        help='d2 threshold (default: chi-square 99.7 %%)')
    parser.add_argument('--trim', type=float, default=0.05, help='robust-fit outlier fraction')
    parser.add_argument('--ridge', type=float, default=2.0, help='covariance ridge [levels^2]')
    args = parser.parse_args(argv)
    try:
        target = load_target_model(args.target)
        frames, masks, _ = _read_pairs(args.images, args.labels)
        colour_names = list(dict.fromkeys(target.colours))
        models = fit_colour_models(frames, masks, features=args.features,
                                   marker_colours=list(target.colours),
                                   threshold_d2=args.threshold, trim=args.trim,
                                   ridge=args.ridge)
        index = {m.name: i for i, m in enumerate(models.models)}
        marker_to_colour = [index.get(c, 0) for c in target.colours]
        stats = evaluate_colour_models(models, frames, masks, marker_to_colour=marker_to_colour)
    except (SegmentationError, ValueError) as err:
        print(f'fit_colours: {err}', file=sys.stderr)
        return 2
    missing = [c for c in colour_names if c not in index]
    text = yaml.safe_dump({'colour_models': colour_models_to_mapping(models)},
                          default_flow_style=None, sort_keys=False)
    header = (f'# fitted by collab_uav_estimation.fit_colours from {len(frames)} frames\n'
              f'# training recall {stats["recall"]:.4f}, background false-positive rate '
              f'{stats["background_fpr"]:.2e}, wrong colour {stats["wrong_colour"]:.2e}\n')
    if missing:
        header += f'# WARNING: no labelled pixels for colours {missing}\n'
    args.out.write_text(header + text, encoding='utf-8')
    print(header + text, end='')
    return 0


if __name__ == '__main__':
    sys.exit(main())
