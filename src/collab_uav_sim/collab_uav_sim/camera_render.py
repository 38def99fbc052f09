"""Renderer of the rear UAV's front camera looking at the front UAV's 6-marker colour target.

Pure module (numpy + OpenCV, no ROS). Given the camera pose and the front UAV pose it draws the
target's coloured discs (and the light board they are printed on, and optionally a dark silhouette
of the front UAV's hull) on a cached background, through the same pinhole + plumb-bob distortion
model that the vision pipeline undistorts with (``config/camera_front.yaml``).

How a disc is drawn: its boundary circle (in the target plane) is sampled, projected with
``cv2.projectPoints`` (so distortion bends it exactly as a real lens would) and filled at
``supersample`` x resolution inside the disc's bounding box; the area-averaged downsample gives an
anti-aliased coverage mask, so the intensity centroid of a disc is unbiased to well below 0.1 px.
Only the target's bounding box is drawn into a copy of the cached background, which keeps the
renderer well above 30 fps at 640x360 on one core.

Frames: world ``map`` ENU, bodies FLU, camera optical frame z forward / x right / y down, target
frame as described in ``config/target.yaml`` (markers on z = 0, z pointing away from the viewer).
Randomness (pixel noise, lighting jitter) comes only from the numpy Generator passed in, so a seed
reproduces a frame exactly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from collab_uav_common.config import load_yaml
from collab_uav_common.errors import ConfigError

__all__ = ['CameraRenderer', 'CameraRenderError', 'RenderResult', 'RenderSettings',
           'pose_target_in_camera']

_NEAR = 0.05  # [m] points closer than this (or behind) the camera are not drawn


class CameraRenderError(ValueError):
    """Bad renderer input: non-finite or mis-shaped poses, inconsistent marker data."""


def _rotation_from_rpy_deg(rpy_deg: Any) -> np.ndarray:
    """Intrinsic Z-Y-X (roll, pitch, yaw) [deg] -> rotation child->parent."""
    roll, pitch, yaw = np.radians(np.asarray(rpy_deg, dtype=float))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def pose_target_in_camera(p_world_rear: np.ndarray, R_world_rear: np.ndarray,
                          p_world_front: np.ndarray, R_world_front: np.ndarray,
                          R_body_camera: np.ndarray, p_body_camera: np.ndarray,
                          R_body_target: np.ndarray, p_body_target: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) mapping target-frame points into the rear camera's optical frame: X_c = R P + t.

    Parameters: body positions in ``map`` [m] and body->world rotations of the rear and front
    UAVs (FLU); the camera mounting on the rear body (optical->body rotation, optical centre in
    the body frame [m]) and the target mounting on the front body (target->body, target origin in
    the body frame [m]).
    """
    R_wc = np.asarray(R_world_rear) @ R_body_camera
    p_wc = np.asarray(p_world_rear, dtype=float) + np.asarray(R_world_rear) @ p_body_camera
    R_wt = np.asarray(R_world_front) @ R_body_target
    p_wt = np.asarray(p_world_front, dtype=float) + np.asarray(R_world_front) @ p_body_target
    return R_wc.T @ R_wt, R_wc.T @ (p_wt - p_wc)


@dataclass(frozen=True)
class RenderSettings:
    """Image-formation options.

    noise_sigma : std of additive Gaussian pixel noise [8-bit levels] (0 disables).
    blur_sigma : Gaussian blur of the target region [px] (0 disables).
    gain_jitter : relative brightness jitter of the target per frame, uniform in 1 +/- jitter.
    supersample : sub-pixel factor of the coverage masks (4 gives < 0.05 px centroid error).
    circle_vertices : samples of each disc's boundary.
    draw_board, draw_body : draw the light backing board / a dark hull silhouette.
    """

    noise_sigma: float = 2.0
    blur_sigma: float = 0.0
    gain_jitter: float = 0.0
    supersample: int = 4
    circle_vertices: int = 48
    draw_board: bool = True
    draw_body: bool = True


@dataclass(frozen=True)
class RenderResult:
    """A rendered frame.

    image : (H, W, 3) uint8 BGR.
    centroids_px : (n, 2) pixel positions of the marker centres projected with the camera model
        (cv2.projectPoints), NaN where the marker is behind the camera.
    visible : (n,) True where the whole disc was drawn inside the image, facing the camera.
    bbox : (x0, y0, x1, y1) pixel box of the drawn target (exclusive end), None if nothing drawn.
    labels : (H, W) uint8 ground-truth mask if requested: k + 1 where marker k covers at least
        half of the pixel, 0 elsewhere (the label-PNG format of ``fit_colours``).
    """

    image: np.ndarray
    centroids_px: np.ndarray
    visible: np.ndarray
    bbox: tuple[int, int, int, int] | None
    labels: np.ndarray | None = None


class CameraRenderer:
    """Draws the marker target as seen by the rear UAV's front camera.

    Parameters
    ----------
    camera_matrix, distortion : intrinsics [px] and OpenCV plumb-bob coefficients.
    width, height : image size [px].
    marker_points : (n, 3) marker centres in the target frame [m] (z = 0 for a planar target).
    marker_radius : disc radius [m].
    marker_bgr : (n, 3) marker colours (8-bit BGR).
    board_size, board_bgr : backing board (w, h) [m] centred on the target origin, colour.
    R_body_camera, p_body_camera : camera mounting on the rear body (optical->body, [m]).
    R_body_target, p_body_target : target mounting on the front body (target->body, [m]).
    settings : :class:`RenderSettings`.
    rng : Generator for the background texture and the noise bank (seeded default if None).
    """

    def __init__(self, camera_matrix: np.ndarray, distortion: np.ndarray, width: int, height: int,
                 marker_points: np.ndarray, marker_radius: float, marker_bgr: np.ndarray,
                 board_size: tuple[float, float] = (0.0, 0.0),
                 board_bgr: tuple[int, int, int] = (225, 228, 230),
                 R_body_camera: np.ndarray | None = None, p_body_camera: np.ndarray | None = None,
                 R_body_target: np.ndarray | None = None, p_body_target: np.ndarray | None = None,
                 settings: RenderSettings | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.camera_matrix = np.asarray(camera_matrix, dtype=float)
        self.distortion = np.asarray(distortion, dtype=float).reshape(-1)
        self.width = int(width)
        self.height = int(height)
        self.marker_points = np.asarray(marker_points, dtype=float).reshape(-1, 3)
        self.marker_radius = float(marker_radius)
        self.marker_bgr = np.asarray(marker_bgr, dtype=float).reshape(-1, 3)
        if self.marker_bgr.shape[0] != self.marker_points.shape[0]:
            raise CameraRenderError('one colour per marker needed')
        self.board_size = (float(board_size[0]), float(board_size[1]))
        self.board_bgr = np.asarray(board_bgr, dtype=float)
        optical = _rotation_from_rpy_deg([-90.0, 0.0, -90.0])
        self.R_body_camera = optical if R_body_camera is None else np.asarray(R_body_camera)
        self.p_body_camera = np.zeros(3) if p_body_camera is None else np.asarray(p_body_camera)
        self.R_body_target = optical if R_body_target is None else np.asarray(R_body_target)
        self.p_body_target = np.zeros(3) if p_body_target is None else np.asarray(p_body_target)
        self.settings = settings or RenderSettings()
        rng = rng if rng is not None else np.random.default_rng(0)
        self._background = self._make_background(rng)
        self._noise_pos, self._noise_neg = self._make_noise_bank(rng)
        # normalized-coordinate box outside which a point is certainly off the image (margin
        # keeps strongly distorted points from being folded back by the polynomial model)
        fx, fy = self.camera_matrix[0, 0], self.camera_matrix[1, 1]
        cx, cy = self.camera_matrix[0, 2], self.camera_matrix[1, 2]
        self._u_lim = 1.6 * max(cx, self.width - cx) / fx
        self._v_lim = 1.6 * max(cy, self.height - cy) / fy
        self._circle = self._unit_circle(self.settings.circle_vertices)
        self._board_outline = self._rectangle_outline(self.board_size[0], self.board_size[1],
                                                      0.0, 0.0, 0.0)
        # hull silhouette: a dark slab through the front body centre, parallel to the board
        hull_centre = self.R_body_target.T @ (-self.p_body_target)
        self._hull_outline = self._rectangle_outline(0.56, 0.10, hull_centre[0], hull_centre[1],
                                                     hull_centre[2])

    # --------------------------------------------------------------------------------------
    @classmethod
    def from_config(cls, camera: str = 'camera_front', target: str = 'target', hd: bool = False,
                    settings: RenderSettings | None = None,
                    rng: np.random.Generator | None = None) -> CameraRenderer:
        """Build from ``config/<camera>.yaml`` and ``config/<target>.yaml`` (names or paths).

        ``hd`` renders 1280x720 with the intrinsics scaled by ``camera.hd.scale``.
        """
        # The shared readers of these files check them first (one parser per file kind),
        # so a bad key is named here as it is in the vision pipeline.
        from collab_uav_common.vision_model import load_camera_model, load_target_model
        load_camera_model(camera, hd=hd)
        load_target_model(target)
        try:
            return cls._from_mappings(load_yaml(camera)['camera'], load_yaml(target)['target'],
                                      hd, settings, rng)
        except (KeyError, TypeError, IndexError, ValueError) as err:
            if isinstance(err, ConfigError):
                raise
            raise ConfigError(f'malformed camera/target configuration: {err!r}',
                              source=f'{camera}, {target}') from None

    @classmethod
    def _from_mappings(cls, cam: dict[str, Any], tgt: dict[str, Any], hd: bool,
                       settings: RenderSettings | None,
                       rng: np.random.Generator | None) -> CameraRenderer:
        k = np.array([[cam['fx'], 0.0, cam['cx']], [0.0, cam['fy'], cam['cy']], [0, 0, 1.0]])
        width, height = int(cam['width']), int(cam['height'])
        if hd:
            scale = float(cam['hd']['scale'])
            k[:2, :] *= scale
            k[:2, 2] += 0.5 * scale - 0.5  # pixel centres at integer coordinates
            width, height = int(cam['hd']['width']), int(cam['hd']['height'])
        markers = tgt['markers']
        board = tgt.get('board', {}) or {}
        return cls(
            camera_matrix=k, distortion=np.asarray(cam['distortion'], dtype=float),
            width=width, height=height,
            marker_points=np.array([m['position'] for m in markers], dtype=float),
            marker_radius=float(tgt['marker_radius']),
            marker_bgr=np.array([m['bgr'] for m in markers], dtype=float),
            board_size=(float(board.get('width', 0.0)), float(board.get('height', 0.0))),
            board_bgr=tuple(board.get('bgr', (225, 228, 230))),
            R_body_camera=_rotation_from_rpy_deg(cam['mounting']['rpy_deg']),
            p_body_camera=np.asarray(cam['mounting']['translation'], dtype=float),
            R_body_target=_rotation_from_rpy_deg(tgt['mounting']['rpy_deg']),
            p_body_target=np.asarray(tgt['mounting']['translation'], dtype=float),
            settings=settings, rng=rng)

    # --------------------------------------------------------------------------------------
    @staticmethod
    def _unit_circle(n: int) -> np.ndarray:
        ang = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
        return np.column_stack((np.cos(ang), np.sin(ang)))

    @staticmethod
    def _rectangle_outline(w: float, h: float, x0: float, y0: float, z: float,
                           per_edge: int = 8) -> np.ndarray:
        """Rectangle in the target frame (plane z), edges sampled so that distortion bends them."""
        s = np.linspace(-0.5, 0.5, per_edge, endpoint=False)
        top = np.column_stack((s * w, np.full_like(s, -h / 2)))
        right = np.column_stack((np.full_like(s, w / 2), s * h))
        bottom = np.column_stack((-s * w, np.full_like(s, h / 2)))
        left = np.column_stack((np.full_like(s, -w / 2), -s * h))
        xy = np.vstack((top, right, bottom, left)) + [x0, y0]
        return np.column_stack((xy, np.full(len(xy), z)))

    def _make_background(self, rng: np.random.Generator) -> np.ndarray:
        """Wall above / floor below a horizon, smooth shading, low-saturation texture."""
        h, w = self.height, self.width
        rows = np.linspace(0.0, 1.0, h)[:, None]
        horizon = 0.55 + 0.05 * rng.uniform(-1, 1)
        wall = np.array([178.0, 186.0, 192.0]) * (0.9 + 0.15 * rows / horizon)
        floor = np.array([92.0, 104.0, 118.0]) * (0.85 + 0.3 * (rows - horizon) / (1 - horizon))
        column = np.where(rows < horizon, wall, floor)  # (h, 3)
        img = np.broadcast_to(column[:, None, :], (h, w, 3)).astype(np.float32)
        # low-frequency luminance texture plus fine grain (grey, so no false marker colours)
        coarse = rng.normal(0.0, 1.0, (max(2, h // 24), max(2, w // 24))).astype(np.float32)
        coarse = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
        fine = rng.normal(0.0, 1.0, (h, w)).astype(np.float32)
        fine = cv2.GaussianBlur(fine, (0, 0), 1.2)
        img *= (1.0 + 0.06 * coarse + 0.04 * fine)[..., None]
        # a few dim, desaturated rectangles (doors, furniture) on the wall
        for _ in range(4):
            x0 = int(rng.uniform(0, w * 0.9))
            y0 = int(rng.uniform(0, h * horizon * 0.8))
            x1 = int(min(w, x0 + rng.uniform(0.05, 0.25) * w))
            y1 = int(min(h * horizon, y0 + rng.uniform(0.1, 0.4) * h))
            tint = rng.uniform(0.75, 1.05) * np.array([1.0, 1.0, 1.0]) + rng.uniform(-0.04, 0.04,
                                                                                    3)
            img[y0:y1, x0:x1] *= tint.astype(np.float32)
        return np.clip(img, 0, 255).astype(np.uint8)

    def _make_noise_bank(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Gaussian noise field larger than the frame; each frame takes a random window.

        Drawing 3 x H x W normals per frame costs more than the rest of the renderer; a window
        at a random offset into a 1.5x bank keeps frames fast and still seed-deterministic.
        """
        sigma = self.settings.noise_sigma
        if sigma <= 0:
            return np.zeros((0, 0, 3), np.uint8), np.zeros((0, 0, 3), np.uint8)
        bh, bw = self.height + self.height // 2, self.width + self.width // 2
        noise = np.rint(rng.normal(0.0, sigma, (bh, bw, 3)))
        noise = np.clip(noise, -255, 255)
        return (np.maximum(noise, 0).astype(np.uint8), np.maximum(-noise, 0).astype(np.uint8))

    # --------------------------------------------------------------------------------------
    def _project(self, pts_cam: np.ndarray) -> np.ndarray:
        """Pixel coordinates of camera-frame points (n, 3) through pinhole + distortion."""
        px, _ = cv2.projectPoints(pts_cam.reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                  self.camera_matrix, self.distortion)
        return px.reshape(-1, 2)

    def _in_view(self, pts_cam: np.ndarray) -> bool:
        z = pts_cam[:, 2]
        if np.any(z <= _NEAR):
            return False
        return bool(np.all(np.abs(pts_cam[:, 0] / z) < self._u_lim)
                    and np.all(np.abs(pts_cam[:, 1] / z) < self._v_lim))

    def _coverage(self, poly_px: np.ndarray) -> tuple[np.ndarray, int, int] | None:
        """Anti-aliased coverage (float32 in [0,1]) of a pixel polygon, clipped to the image.

        Returns (alpha, x0, y0) with alpha placed at image[y0:y0+h, x0:x0+w], or None.
        """
        s = self.settings.supersample
        x0 = max(int(math.floor(poly_px[:, 0].min())) - 1, 0)
        y0 = max(int(math.floor(poly_px[:, 1].min())) - 1, 0)
        x1 = min(int(math.ceil(poly_px[:, 0].max())) + 2, self.width)
        y1 = min(int(math.ceil(poly_px[:, 1].max())) + 2, self.height)
        if x1 <= x0 or y1 <= y0:
            return None
        shift = 4
        # super-pixel a has its centre at image coordinate (a + 0.5)/s - 0.5
        sup = ((poly_px - [x0, y0]) + 0.5) * s - 0.5
        pts = np.rint(sup * (1 << shift)).astype(np.int32).reshape(1, -1, 2)
        mask = np.zeros(((y1 - y0) * s, (x1 - x0) * s), np.uint8)
        cv2.fillPoly(mask, pts, 255, lineType=cv2.LINE_8, shift=shift)
        alpha = cv2.resize(mask, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
        return alpha.astype(np.float32) * (1.0 / 255.0), x0, y0

    def _paint(self, image: np.ndarray, poly_px: np.ndarray, bgr: np.ndarray,
               box: list[int], labels: np.ndarray | None = None, label: int = 0) -> None:
        cov = self._coverage(poly_px)
        if cov is None:
            return
        alpha, x0, y0 = cov
        h, w = alpha.shape
        if labels is not None:
            lab = labels[y0:y0 + h, x0:x0 + w]
            lab[alpha >= 0.5] = label
        roi = image[y0:y0 + h, x0:x0 + w].astype(np.float32)
        a = alpha[..., None]
        roi += a * (bgr.astype(np.float32) - roi)
        image[y0:y0 + h, x0:x0 + w] = np.clip(roi + 0.5, 0, 255).astype(np.uint8)
        box[0], box[1] = min(box[0], x0), min(box[1], y0)
        box[2], box[3] = max(box[2], x0 + w), max(box[3], y0 + h)

    # --------------------------------------------------------------------------------------
    def render(self, R_cam_target: np.ndarray, t_cam_target: np.ndarray,
               rng: np.random.Generator | None = None,
               lighting_gain: float = 1.0, with_labels: bool = False) -> RenderResult:
        """Render the target at pose X_cam = R_cam_target @ P + t_cam_target [m].

        Parameters
        ----------
        R_cam_target, t_cam_target : target->optical rotation and target origin in the optical
            frame [m].
        rng : Generator for this frame's noise offset and lighting jitter (None: no noise).
        lighting_gain : brightness factor of the target (board and markers).
        with_labels : also return the ground-truth marker label mask.
        """
        try:
            R = np.asarray(R_cam_target, dtype=float).reshape(3, 3)
            t = np.asarray(t_cam_target, dtype=float).reshape(3)
        except (TypeError, ValueError):
            raise CameraRenderError('R must be 3x3 and t a 3-vector') from None
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
            raise CameraRenderError('pose must be finite')
        image = self._background.copy()
        labels = np.zeros((self.height, self.width), np.uint8) if with_labels else None
        n = self.marker_points.shape[0]
        centres_cam = self.marker_points @ R.T + t
        centroids = np.full((n, 2), np.nan)
        front = centres_cam[:, 2] > _NEAR
        if np.any(front):
            centroids[front] = self._project(centres_cam[front])
        visible = np.zeros(n, bool)
        box = [self.width, self.height, 0, 0]
        gain = lighting_gain
        if rng is not None and self.settings.gain_jitter > 0:
            gain *= 1.0 + rng.uniform(-self.settings.gain_jitter, self.settings.gain_jitter)
        # camera must be on the -z side of the marker plane to see the printed face
        facing = float((-R.T @ t)[2]) < 0.0
        if facing:
            if self.settings.draw_body:
                hull = self._hull_outline @ R.T + t
                if self._in_view(hull):
                    self._paint(image, self._project(hull), np.array([48.0, 50.0, 52.0]), box)
            if self.settings.draw_board and self.board_size[0] > 0:
                board = self._board_outline @ R.T + t
                if self._in_view(board):
                    self._paint(image, self._project(board), self.board_bgr * gain, box)
            r = self.marker_radius
            m = self._circle.shape[0]
            discs = np.empty((n, m, 3))
            discs[:, :, 0] = self.marker_points[:, None, 0] + r * self._circle[None, :, 0]
            discs[:, :, 1] = self.marker_points[:, None, 1] + r * self._circle[None, :, 1]
            discs[:, :, 2] = self.marker_points[:, None, 2]
            discs_cam = discs.reshape(-1, 3) @ R.T + t
            drawable = [i for i in range(n) if self._in_view(discs_cam[i * m:(i + 1) * m])]
            if drawable:
                idx = np.concatenate([np.arange(i * m, (i + 1) * m) for i in drawable])
                px = self._project(discs_cam[idx]).reshape(len(drawable), m, 2)
                for k, i in enumerate(drawable):
                    poly = px[k]
                    self._paint(image, poly, self.marker_bgr[i] * gain, box, labels, i + 1)
                    visible[i] = bool(poly[:, 0].min() >= 0.0 and poly[:, 1].min() >= 0.0
                                      and poly[:, 0].max() <= self.width - 1.0
                                      and poly[:, 1].max() <= self.height - 1.0)
        bbox = tuple(box) if box[2] > box[0] and box[3] > box[1] else None
        if bbox is not None and self.settings.blur_sigma > 0:
            pad = int(math.ceil(3 * self.settings.blur_sigma))
            x0, y0 = max(bbox[0] - pad, 0), max(bbox[1] - pad, 0)
            x1, y1 = min(bbox[2] + pad, self.width), min(bbox[3] + pad, self.height)
            image[y0:y1, x0:x1] = cv2.GaussianBlur(image[y0:y1, x0:x1], (0, 0),
                                                   self.settings.blur_sigma)
        if rng is not None and self._noise_pos.size:
            oy = int(rng.integers(0, self._noise_pos.shape[0] - self.height + 1))
            ox = int(rng.integers(0, self._noise_pos.shape[1] - self.width + 1))
            win = (slice(oy, oy + self.height), slice(ox, ox + self.width))
            cv2.add(image, self._noise_pos[win], dst=image)
            cv2.subtract(image, self._noise_neg[win], dst=image)
        return RenderResult(image=image, centroids_px=centroids, visible=visible,
                            bbox=bbox, labels=labels)  # type: ignore[arg-type]

    def render_from_poses(self, p_world_rear: np.ndarray, R_world_rear: np.ndarray,
                          p_world_front: np.ndarray, R_world_front: np.ndarray,
                          rng: np.random.Generator | None = None,
                          lighting_gain: float = 1.0, with_labels: bool = False) -> RenderResult:
        """Render from world poses: body positions in ``map`` [m] and body->world rotations (FLU)
        of the rear (camera carrier) and front (target carrier) UAVs."""
        R, t = pose_target_in_camera(p_world_rear, R_world_rear, p_world_front, R_world_front,
                                     self.R_body_camera, self.p_body_camera, self.R_body_target,
                                     self.p_body_target)
        return self.render(R, t, rng=rng, lighting_gain=lighting_gain, with_labels=with_labels)
