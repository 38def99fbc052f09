"""Camera, target and colour-model descriptions and their YAML loaders, shared by the simulator's
camera renderer and the vision pipeline (one parser per file kind).

Files: ``config/camera_front.yaml`` (intrinsics, distortion, camera mounting on the rear body) and
``config/target.yaml`` (marker geometry, colours, colour models, segmentation and pose gates,
target mounting on the front body). Frames: body FLU, camera optical (z forward, x right, y down),
target frame with the markers on z = 0 (see target.yaml). Units: m, px, rad (deg only in YAML).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from collab_uav_common.config import load_yaml, require
from collab_uav_common.errors import ConfigError

__all__ = ['CameraModel', 'ColourModel', 'ColourModelSet', 'SegmentationParams', 'PoseParams',
           'TargetModel', 'rotation_from_rpy', 'load_camera_model', 'load_target_model',
           'load_colour_models', 'load_segmentation_params', 'load_pose_params',
           'colour_models_from_mapping', 'colour_models_to_mapping']


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation child->parent of intrinsic Z-Y-X Euler angles [rad]: Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class CameraModel:
    """Pinhole + plumb-bob distortion camera and its mounting on the rear body.

    Attributes: width, height [px]; camera_matrix (3,3) [px]; distortion (5,) OpenCV
    [k1, k2, p1, p2, k3]; R_body_camera (3,3) optical->body rotation; p_body_camera (3,) optical
    centre in the body frame [m].
    """

    width: int
    height: int
    camera_matrix: np.ndarray
    distortion: np.ndarray
    R_body_camera: np.ndarray = field(default_factory=lambda: rotation_from_rpy(
        -math.pi / 2, 0.0, -math.pi / 2))
    p_body_camera: np.ndarray = field(default_factory=lambda: np.zeros(3))
    frame_id: str = 'rear/front_camera_optical'

    @property
    def fx(self) -> float:
        """Horizontal focal length [px]."""
        return float(self.camera_matrix[0, 0])

    @property
    def fy(self) -> float:
        """Vertical focal length [px]."""
        return float(self.camera_matrix[1, 1])

    @property
    def mean_focal(self) -> float:
        """Mean focal length [px], converts normalized errors to pixels."""
        return 0.5 * (self.fx + self.fy)

    def scaled(self, factor: float) -> CameraModel:
        """The same optics at another resolution (intrinsics scaled by ``factor``).

        Pixel centres are at integer coordinates, so the principal point maps as
        c' = (c + 0.5) * factor - 0.5.
        """
        k = self.camera_matrix.copy()
        k[:2, :] *= factor
        k[:2, 2] += 0.5 * factor - 0.5
        return replace(self, width=int(round(self.width * factor)),
                       height=int(round(self.height * factor)), camera_matrix=k)


@dataclass(frozen=True)
class ColourModel:
    """One marker colour: Gaussian in feature space (8-bit units, [Y, Cb, Cr] or [Cb, Cr])."""

    name: str
    mean: np.ndarray
    covariance: np.ndarray


@dataclass(frozen=True)
class ColourModelSet:
    """Colour models plus the classification rule (d2 < threshold_d2, smallest d2 wins)."""

    features: str  # 'ycbcr' or 'cbcr'
    threshold_d2: float
    models: tuple[ColourModel, ...]
    lut_bits: int = 6

    @property
    def names(self) -> tuple[str, ...]:
        """Colour names, index k-1 for label k."""
        return tuple(m.name for m in self.models)


@dataclass(frozen=True)
class SegmentationParams:
    """Blob gating: opening kernel [px], area range [px], fill and aspect limits, ROI margin.

    reject_border: drop blobs touching the image (or ROI) edge: a clipped disc has a biased
    centroid.
    """

    open_kernel: int = 3
    reject_border: bool = True
    min_area_px: float = 6.0
    max_area_px: float = 40000.0
    min_fill: float = 0.35
    max_aspect: float = 4.0
    roi_margin_px: int = 40


@dataclass(frozen=True)
class PoseParams:
    """Pose gates: minimum markers, reprojection RMS gate [px], LM refinement on/off, and the
    centroid noise floor [px] used for the measurement covariance."""

    min_markers: int = 4
    max_rms_px: float = 3.0
    refine: bool = True
    pixel_sigma_px: float = 0.5


@dataclass(frozen=True)
class TargetModel:
    """The marker target.

    Attributes: names (per marker); colours (colour-model name per marker); points (n,3) marker
    centres in the target frame [m]; radius [m]; bgr (n,3) printed colours; board_size (w, h) [m];
    board_bgr; R_body_target (3,3) target->front-body rotation; p_body_target (3,) target origin in
    the front body frame [m].
    """

    names: tuple[str, ...]
    colours: tuple[str, ...]
    points: np.ndarray
    radius: float
    bgr: np.ndarray
    board_size: tuple[float, float]
    board_bgr: tuple[int, int, int]
    R_body_target: np.ndarray
    p_body_target: np.ndarray
    frame_id: str = 'front/target'

    @property
    def is_planar(self) -> bool:
        """True if every marker lies on z = 0 of the target frame."""
        return bool(np.all(np.abs(self.points[:, 2]) < 1e-9))


def _vector(value: Any, length: int, source: str, key: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f'expected a list of {length} numbers', source=source, key=key) from None
    if arr.shape != (length,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f'expected a list of {length} finite numbers', source=source, key=key)
    return arr


def _mounting(section: Mapping[str, Any], source: str, key: str) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    p = _vector(require(section, 'translation', source), 3, source, key + '.translation')
    rpy = _vector(require(section, 'rpy_deg', source), 3, source, key + '.rpy_deg')
    return rotation_from_rpy(*np.radians(rpy)), p


def load_camera_model(name: str = 'camera_front', hd: bool = False) -> CameraModel:
    """Load a camera (``config/<name>.yaml`` or a path); ``hd`` gives the 1280x720 variant."""
    data = load_yaml(name)
    src = str(name)
    cam = require(data, 'camera', src, dict)
    k = np.array([[require(cam, 'fx', src, float), 0.0, require(cam, 'cx', src, float)],
                  [0.0, require(cam, 'fy', src, float), require(cam, 'cy', src, float)],
                  [0.0, 0.0, 1.0]])
    dist = np.asarray(require(cam, 'distortion', src, list), dtype=float)
    if dist.size not in (4, 5, 8) or not np.all(np.isfinite(dist)):
        raise ConfigError('expected 4, 5 or 8 finite coefficients', source=src,
                          key='camera.distortion')
    R_bc, p_bc = _mounting(require(cam, 'mounting', src, dict), src, 'camera.mounting')
    model = CameraModel(width=require(cam, 'width', src, int), height=require(cam, 'height', src,
                                                                              int),
                        camera_matrix=k, distortion=dist, R_body_camera=R_bc, p_body_camera=p_bc,
                        frame_id=str(cam.get('frame_id', 'rear/front_camera_optical')))
    if hd:
        hd_section = require(cam, 'hd', src, dict)
        model = model.scaled(require(hd_section, 'scale', src, float))
    return model


def colour_models_from_mapping(section: Mapping[str, Any], source: str = '<mapping>'
                               ) -> ColourModelSet:
    """Build a ColourModelSet from the ``colour_models`` YAML mapping."""
    features = require(section, 'features', source, str)
    if features not in ('ycbcr', 'cbcr'):
        raise ConfigError("must be 'ycbcr' or 'cbcr'", source=source,
                          key='colour_models.features')
    dim = 3 if features == 'ycbcr' else 2
    threshold = require(section, 'threshold_d2', source, float)
    if threshold <= 0:
        raise ConfigError('must be > 0', source=source, key='colour_models.threshold_d2')
    bits = int(section.get('lut_bits', 6))
    if not 4 <= bits <= 7:
        raise ConfigError('must be in 4..7', source=source, key='colour_models.lut_bits')
    models = []
    for name, entry in require(section, 'models', source, dict).items():
        key = f'colour_models.models.{name}'
        mean = _vector(require(entry, 'mean', source), dim, source, key + '.mean')
        cov = np.asarray(require(entry, 'covariance', source), dtype=float)
        if cov.shape != (dim, dim) or not np.all(np.isfinite(cov)):
            raise ConfigError(f'expected a {dim}x{dim} matrix', source=source,
                              key=key + '.covariance')
        cov = 0.5 * (cov + cov.T)
        if np.min(np.linalg.eigvalsh(cov)) <= 0:
            raise ConfigError('must be positive definite', source=source,
                              key=key + '.covariance')
        models.append(ColourModel(name=str(name), mean=mean, covariance=cov))
    if not models:
        raise ConfigError('at least one model needed', source=source, key='colour_models.models')
    return ColourModelSet(features=features, threshold_d2=threshold, models=tuple(models),
                          lut_bits=bits)


def colour_models_to_mapping(models: ColourModelSet) -> dict[str, Any]:
    """The YAML mapping (``colour_models`` block) of a ColourModelSet, values rounded."""
    return {
        'features': models.features,
        'threshold_d2': round(float(models.threshold_d2), 3),
        'lut_bits': int(models.lut_bits),
        'models': {m.name: {'mean': [round(float(v), 2) for v in m.mean],
                            'covariance': [[round(float(v), 2) for v in row]
                                           for row in m.covariance]}
                   for m in models.models},
    }


def load_colour_models(name: str = 'target') -> ColourModelSet:
    """Colour models from ``config/<name>.yaml`` (the ``colour_models`` block) or a path."""
    data = load_yaml(name)
    return colour_models_from_mapping(require(data, 'colour_models', str(name), dict), str(name))


def _typed(cls: type, section: Mapping[str, Any], source: str, prefix: str) -> Any:
    """Instantiate a parameter dataclass from a mapping, checking each value's type."""
    defaults = cls()
    values = {}
    for key, value in section.items():
        kind = type(getattr(defaults, key))
        ok = isinstance(value, bool) if kind is bool else (
            isinstance(value, (int, float)) and not isinstance(value, bool))
        if not ok or (kind is int and float(value) != int(value)):
            raise ConfigError(f'expected {kind.__name__}', source=source, key=f'{prefix}.{key}')
        values[key] = kind(value)
    return cls(**values)


def load_segmentation_params(name: str = 'target') -> SegmentationParams:
    """Segmentation gates from the ``segmentation`` block of ``config/<name>.yaml``."""
    data = load_yaml(name)
    section = data.get('segmentation', {}) or {}
    allowed = {f for f in SegmentationParams.__dataclass_fields__}
    unknown = set(section) - allowed
    if unknown:
        raise ConfigError(f'unknown keys {sorted(unknown)}', source=str(name), key='segmentation')
    return _typed(SegmentationParams, section, str(name), 'segmentation')


def load_pose_params(name: str = 'target') -> PoseParams:
    """Pose gates from the ``pose`` block of ``config/<name>.yaml``."""
    data = load_yaml(name)
    section = data.get('pose', {}) or {}
    allowed = {f for f in PoseParams.__dataclass_fields__}
    unknown = set(section) - allowed
    if unknown:
        raise ConfigError(f'unknown keys {sorted(unknown)}', source=str(name), key='pose')
    return _typed(PoseParams, section, str(name), 'pose')


def load_target_model(name: str = 'target') -> TargetModel:
    """Target geometry from ``config/<name>.yaml`` (the ``target`` block) or a path."""
    data = load_yaml(name)
    src = str(name)
    tgt = require(data, 'target', src, dict)
    markers: Sequence[Mapping[str, Any]] = require(tgt, 'markers', src, list)
    if len(markers) < 4:
        raise ConfigError('at least 4 markers needed for PnP', source=src, key='target.markers')
    names, colours, points, bgr = [], [], [], []
    for i, m in enumerate(markers):
        key = f'target.markers[{i}]'
        names.append(str(require(m, 'name', src)))
        colours.append(str(m.get('colour', names[-1])))
        points.append(_vector(require(m, 'position', src), 3, src, key + '.position'))
        bgr.append(_vector(require(m, 'bgr', src), 3, src, key + '.bgr'))
    board = tgt.get('board', {}) or {}
    R_bt, p_bt = _mounting(require(tgt, 'mounting', src, dict), src, 'target.mounting')
    radius = require(tgt, 'marker_radius', src, float)
    if radius <= 0:
        raise ConfigError('must be > 0', source=src, key='target.marker_radius')
    return TargetModel(
        names=tuple(names), colours=tuple(colours), points=np.array(points),
        radius=radius, bgr=np.array(bgr),
        board_size=(float(board.get('width', 0.0)), float(board.get('height', 0.0))),
        board_bgr=tuple(int(v) for v in board.get('bgr', (225, 225, 225))),  # type: ignore
        R_body_target=R_bt, p_body_target=p_bt, frame_id=str(tgt.get('frame_id',
                                                                     'front/target')))
