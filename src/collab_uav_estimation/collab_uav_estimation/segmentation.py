"""YCbCr Mahalanobis colour segmentation of the marker target, blob centroids, undistortion.

Paper Sec. 6.1: "a YCbCr color segmentation via Mahalanobis distance is used for the segmentation
of the markers from the background. After segmenting the markers, the respective centroids are
computed". Details follow ``reference/vision_filters.md`` §2:

* one Gaussian per marker colour in (Y, Cb, Cr) or (Cb, Cr), pixel -> colour k if
  d2_k = (f - mu_k)^T Sigma_k^-1 (f - mu_k) < threshold and d2_k is the smallest;
* the rule is evaluated once into a lookup table over quantized **BGR** (2^bits levels per
  channel, 64^3 by default). Since BGR -> YCbCr is a fixed map, indexing by BGR is exact up to the
  bin width and saves the per-frame colour conversion; the per-frame classification is a single
  ``cv2.calcBackProject`` (a C table lookup);
* opening against speckle, ``cv2.connectedComponentsWithStats``, area / fill / aspect gating,
  sub-pixel centroids from first moments of the colour's pixels in each blob, the largest blobs
  per colour (as many as markers of that colour);
* undistortion of the centroids to normalized coordinates with ``cv2.undistortPointsIter``.

The fitting of colour models from labelled frames lives here too (:func:`fit_colour_models`);
``collab-uav fit-colours`` is its command line.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from collab_uav_common.vision_model import (CameraModel, ColourModel, ColourModelSet,
                                                SegmentationParams)

__all__ = ['SegmentationError', 'Blob', 'bgr_to_ycbcr', 'features_of_bgr', 'mahalanobis_d2',
           'classify_pixels', 'build_colour_lut', 'MarkerSegmenter', 'undistort_points',
           'fit_colour_models', 'evaluate_colour_models', 'CHI2_997']

#: chi-square 99.7 % quantiles for 2 and 3 degrees of freedom
CHI2_997 = {2: 11.62, 3: 14.16}


class SegmentationError(ValueError):
    """Bad input to the segmentation (wrong image type/shape, bad ROI, inconsistent labels)."""


@dataclass(frozen=True)
class Blob:
    """A segmented marker candidate.

    colour : index into the colour-model set (0-based); colour_name its name.
    centroid : (x, y) sub-pixel centroid [px] (first moments of the colour's pixels).
    area : pixel count of the blob after opening [px].
    bbox : (x, y, w, h) [px] in full-image coordinates.
    fill : area / (w * h).
    """

    colour: int
    colour_name: str
    centroid: tuple[float, float]
    area: int
    bbox: tuple[int, int, int, int]
    fill: float


# ---------------------------------------------------------------------------------------------
# colour spaces and the Mahalanobis rule
# ---------------------------------------------------------------------------------------------

def bgr_to_ycbcr(bgr: np.ndarray) -> np.ndarray:
    """(..., 3) BGR (any numeric type, 8-bit scale) -> (..., 3) float [Y, Cb, Cr].

    BT.601 full range with the 128 chroma offset, the same as OpenCV's ``COLOR_BGR2YCrCb``
    (which orders its output Y, Cr, Cb).
    """
    bgr = np.asarray(bgr, dtype=np.float64)
    b, g, r = bgr[..., 0], bgr[..., 1], bgr[..., 2]
    y = 0.299 * r + 0.587 * g + 0.114 * b
    cb = 0.564 * (b - y) + 128.0
    cr = 0.713 * (r - y) + 128.0
    return np.stack((y, cb, cr), axis=-1)


def features_of_bgr(bgr: np.ndarray, features: str) -> np.ndarray:
    """Feature vectors of BGR pixels: [Y, Cb, Cr] ('ycbcr') or [Cb, Cr] ('cbcr')."""
    ycc = bgr_to_ycbcr(bgr)
    if features == 'ycbcr':
        return ycc
    if features == 'cbcr':
        return ycc[..., 1:]
    raise SegmentationError(f"unknown features {features!r} (use 'ycbcr' or 'cbcr')")


def mahalanobis_d2(features: np.ndarray, models: ColourModelSet) -> np.ndarray:
    """(m, d) feature rows -> (m, K) squared Mahalanobis distances to each colour model."""
    f = np.asarray(features, dtype=np.float64)
    out = np.empty((f.shape[0], len(models.models)))
    for k, model in enumerate(models.models):
        diff = f - model.mean
        inv = np.linalg.inv(model.covariance)
        out[:, k] = np.einsum('ij,jk,ik->i', diff, inv, diff)
    return out


def classify_pixels(bgr_pixels: np.ndarray, models: ColourModelSet) -> np.ndarray:
    """Exact (no lookup table) labels of (m, 3) BGR pixels: 0 = background, k+1 = colour k."""
    d2 = mahalanobis_d2(features_of_bgr(np.asarray(bgr_pixels).reshape(-1, 3),
                                        models.features), models)
    best = np.argmin(d2, axis=1)
    ok = d2[np.arange(len(best)), best] < models.threshold_d2
    return np.where(ok, best + 1, 0).astype(np.uint8)


def build_colour_lut(models: ColourModelSet) -> np.ndarray:
    """(L, L, L) float32 label table over quantized B, G, R (L = 2^lut_bits), at bin centres.

    Value 0 = background, k + 1 = colour k. Built once (about 50 ms for 64^3).
    """
    if len(models.models) > 254:
        raise SegmentationError('at most 254 colour models')
    levels = 1 << models.lut_bits
    width = 256 // levels
    centres = np.arange(levels) * width + (width - 1) / 2.0
    b, g, r = np.meshgrid(centres, centres, centres, indexing='ij')
    bgr = np.stack((b, g, r), axis=-1).reshape(-1, 3)
    labels = classify_pixels(bgr, models)
    return labels.reshape(levels, levels, levels).astype(np.float32)


# ---------------------------------------------------------------------------------------------
# per-frame segmentation
# ---------------------------------------------------------------------------------------------

class MarkerSegmenter:
    """Finds the marker blobs in BGR frames.

    Parameters
    ----------
    models : colour models (index k -> colour k).
    params : blob gates.
    max_per_colour : how many blobs to keep per colour (the number of markers of that colour;
        default 1 each). Sequence of length len(models.models).
    """

    def __init__(self, models: ColourModelSet, params: SegmentationParams | None = None,
                 max_per_colour: Sequence[int] | None = None) -> None:
        self.models = models
        self.params = params or SegmentationParams()
        k = len(models.models)
        self.max_per_colour = tuple(max_per_colour) if max_per_colour is not None else (1,) * k
        if len(self.max_per_colour) != k:
            raise SegmentationError('max_per_colour needs one entry per colour model')
        levels = 1 << models.lut_bits
        # wrap_channels=False: a 3-D array is a 3-D histogram, not a 2-D image with 64 channels
        self._lut = cv2.Mat(build_colour_lut(models), wrap_channels=False)
        self._levels = levels
        ks = self.params.open_kernel
        self._kernel = np.ones((ks, ks), np.uint8) if ks and ks > 1 else None

    def classify(self, image_bgr: np.ndarray) -> np.ndarray:
        """Label image (uint8, same H x W): 0 = background, k + 1 = colour k (table lookup)."""
        img = self._check_image(image_bgr)
        return cv2.calcBackProject([img], [0, 1, 2], self._lut, [0, 256, 0, 256, 0, 256], 1)

    @staticmethod
    def _check_image(image_bgr: np.ndarray) -> np.ndarray:
        if not isinstance(image_bgr, np.ndarray) or image_bgr.dtype != np.uint8 or (
                image_bgr.ndim != 3 or image_bgr.shape[2] != 3):
            raise SegmentationError('expected an (H, W, 3) uint8 BGR image')
        if image_bgr.shape[0] == 0 or image_bgr.shape[1] == 0:
            raise SegmentationError('empty image')
        return image_bgr if image_bgr.flags['C_CONTIGUOUS'] else np.ascontiguousarray(image_bgr)

    def detect(self, image_bgr: np.ndarray,
               roi: tuple[int, int, int, int] | None = None) -> list[Blob]:
        """Marker blobs, best first within each colour (at most ``max_per_colour[k]`` each).

        Parameters
        ----------
        image_bgr : (H, W, 3) uint8 frame.
        roi : optional (x0, y0, x1, y1) [px, exclusive end] search window, e.g. around the
            predicted target; clipped to the image. Blob coordinates are full-image ones.
        """
        img = self._check_image(image_bgr)
        ox = oy = 0
        if roi is not None:
            try:
                x0, y0, x1, y1 = (int(v) for v in roi)
            except (TypeError, ValueError):
                raise SegmentationError('roi must be (x0, y0, x1, y1)') from None
            x0, y0 = max(x0, 0), max(y0, 0)
            x1, y1 = min(x1, img.shape[1]), min(y1, img.shape[0])
            if x1 - x0 < 2 or y1 - y0 < 2:
                return []
            img = np.ascontiguousarray(img[y0:y1, x0:x1])
            ox, oy = x0, y0
        labels = self.classify(img)
        mask = cv2.threshold(labels, 0, 255, cv2.THRESH_BINARY)[1]
        if self._kernel is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self._kernel)
        count, comp, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if count <= 1:
            return []
        p = self.params
        st = stats[1:]
        w = st[:, cv2.CC_STAT_WIDTH].astype(np.float64)
        h = st[:, cv2.CC_STAT_HEIGHT].astype(np.float64)
        area = st[:, cv2.CC_STAT_AREA].astype(np.float64)
        fill = area / (w * h)
        aspect = np.maximum(w, h) / np.minimum(w, h)
        ok = (area >= p.min_area_px) & (area <= p.max_area_px) & (fill >= p.min_fill) & (
            aspect <= p.max_aspect)
        if p.reject_border:
            left, top = st[:, cv2.CC_STAT_LEFT], st[:, cv2.CC_STAT_TOP]
            ok &= (left > 0) & (top > 0) & (left + st[:, cv2.CC_STAT_WIDTH] < mask.shape[1]) & (
                top + st[:, cv2.CC_STAT_HEIGHT] < mask.shape[0])
        candidates = np.flatnonzero(ok)
        if candidates.size > 64:  # clutter: keep the largest, gating already removed speckle
            candidates = candidates[np.argsort(-area[candidates])[:64]]
        names = self.models.names
        n_colours = len(names)
        per_colour: dict[int, list[Blob]] = {}
        for c in candidates:
            x, y = int(st[c, cv2.CC_STAT_LEFT]), int(st[c, cv2.CC_STAT_TOP])
            bw, bh = int(w[c]), int(h[c])
            # one pixel of margin: the opening may have eaten the disc's anti-aliased rim
            xa, ya = max(x - 1, 0), max(y - 1, 0)
            xb, yb = min(x + bw + 1, labels.shape[1]), min(y + bh + 1, labels.shape[0])
            lab = labels[ya:yb, xa:xb]
            cc = comp[ya:yb, xa:xb]
            # pixels of this blob or unassigned (rim), never those of a neighbouring blob
            mine = (cc == c + 1) | (cc == 0)
            # colour vote over the blob (a disc is one colour; a vote resists rim mixtures)
            counts = np.bincount(lab[cc == c + 1], minlength=n_colours + 1)
            counts[0] = 0
            k = int(np.argmax(counts))
            if counts[k] == 0:
                continue
            sel = ((lab == k) & mine).view(np.uint8)
            mom = cv2.moments(sel, binaryImage=True)
            if mom['m00'] <= 0:
                continue
            cx = mom['m10'] / mom['m00'] + xa + ox
            cy = mom['m01'] / mom['m00'] + ya + oy
            per_colour.setdefault(k - 1, []).append(
                Blob(colour=k - 1, colour_name=names[k - 1], centroid=(cx, cy),
                     area=int(area[c]), bbox=(x + ox, y + oy, bw, bh), fill=float(fill[c])))
        blobs: list[Blob] = []
        for k in sorted(per_colour):
            ranked = sorted(per_colour[k], key=lambda b: -b.area)
            blobs.extend(ranked[:self.max_per_colour[k]])
        return blobs


def undistort_points(points_px: np.ndarray, camera: CameraModel) -> np.ndarray:
    """(n, 2) distorted pixel coordinates -> (n, 2) normalized undistorted coordinates.

    Uses ``cv2.undistortPointsIter`` with a tight criterion: with k1 ~ -0.53 the default 5
    iterations of ``cv2.undistortPoints`` leave errors of a few 0.1 px near the image edges.
    """
    pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 1, 2)
    if pts.shape[0] == 0:
        return np.zeros((0, 2))
    if not np.all(np.isfinite(pts)):
        raise SegmentationError('points must be finite')
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
    out = cv2.undistortPointsIter(pts, camera.camera_matrix, camera.distortion, None, None,
                                  criteria)
    return out.reshape(-1, 2)


# ---------------------------------------------------------------------------------------------
# fitting colour models
# ---------------------------------------------------------------------------------------------

def _robust_gaussian(x: np.ndarray, trim: float, ridge: float) -> tuple[np.ndarray, np.ndarray]:
    """Trimmed mean/covariance with a chi-square consistency rescale and a ridge.

    Iteratively drops the ``trim`` fraction with the largest d2 and refits; then rescales the
    covariance so that the median d2 of all samples equals the chi-square median (undoes the
    shrinkage of trimming); adds ``ridge`` * I [8-bit units^2] against quantization and too-tight
    models.
    """
    dim = x.shape[1]
    keep = x
    mean = x.mean(axis=0)
    cov = np.cov(x, rowvar=False) + ridge * np.eye(dim)
    for _ in range(3):
        diff = x - mean
        d2 = np.einsum('ij,jk,ik->i', diff, np.linalg.inv(cov), diff)
        cut = np.quantile(d2, 1.0 - trim)
        keep = x[d2 <= cut]
        if keep.shape[0] <= dim + 1:
            keep = x
        mean = keep.mean(axis=0)
        cov = np.cov(keep, rowvar=False) + 1e-6 * np.eye(dim)
    diff = x - mean
    d2 = np.einsum('ij,jk,ik->i', diff, np.linalg.inv(cov), diff)
    chi2_median = {2: 1.386, 3: 2.366}[dim]
    cov = cov * max(float(np.median(d2)) / chi2_median, 1e-3)
    return mean, cov + ridge * np.eye(dim)


def fit_colour_models(frames: Sequence[np.ndarray], label_masks: Sequence[np.ndarray],
                      names: Sequence[str] | None = None, features: str = 'ycbcr',
                      marker_colours: Sequence[str] | None = None, trim: float = 0.05,
                      ridge: float = 2.0, threshold_d2: float | None = None,
                      lut_bits: int = 6, erode_px: int = 1) -> ColourModelSet:
    """Fit one Gaussian colour model per marker colour from labelled frames.

    Parameters
    ----------
    frames : BGR uint8 images (H, W, 3).
    label_masks : uint8 masks of the same H x W; pixel value k (1..K) = marker k (1-based, in
        the order of ``target.markers``), 0 = background / unlabelled.
    names : colour name per label value k (index k-1); default ``marker<k>``.
    features : 'ycbcr' (3-D) or 'cbcr' (2-D).
    marker_colours : optional colour name per marker when several markers share a colour; their
        pixels are pooled into one model (names are then the distinct colours in order).
    trim : outlier fraction removed by the robust fit.
    ridge : added to the covariance diagonal [8-bit units^2].
    threshold_d2 : classification threshold; default chi-square 99.7 % for the dimension.
    lut_bits : lookup-table resolution stored with the models.
    erode_px : erode each marker mask by this many pixels first so that anti-aliased or blurred
        rim pixels (mixtures with the background) do not widen the model.
    """
    if len(frames) != len(label_masks) or not frames:
        raise SegmentationError('need as many label masks as frames (and at least one)')
    dim = 3 if features == 'ycbcr' else 2
    samples: dict[int, list[np.ndarray]] = {}
    kernel = np.ones((2 * erode_px + 1, 2 * erode_px + 1), np.uint8) if erode_px > 0 else None
    for i, (frame, mask) in enumerate(zip(frames, label_masks)):
        if frame.ndim != 3 or frame.shape[2] != 3 or mask.shape[:2] != frame.shape[:2]:
            raise SegmentationError(f'frame {i}: image must be (H, W, 3) and the mask (H, W)')
        mask = mask.reshape(frame.shape[:2]).astype(np.uint8)
        for k in np.unique(mask):
            if k == 0:
                continue
            sel = (mask == k).astype(np.uint8)
            if kernel is not None:
                eroded = cv2.erode(sel, kernel)
                if eroded.any():
                    sel = eroded
            samples.setdefault(int(k), []).append(frame[sel.astype(bool)])
    if not samples:
        raise SegmentationError('the label masks contain no marker pixels')
    labels = sorted(samples)
    if marker_colours is not None:
        groups: dict[str, list[np.ndarray]] = {}
        for k in labels:
            if k - 1 >= len(marker_colours):
                raise SegmentationError(f'label {k} has no entry in marker_colours')
            groups.setdefault(marker_colours[k - 1], []).extend(samples[k])
        named = list(groups.items())
    else:
        named = [((names[k - 1] if names is not None and k - 1 < len(names) else f'marker{k}'),
                  samples[k]) for k in labels]
    models = []
    for name, chunks in named:
        pix = np.concatenate(chunks, axis=0)
        if pix.shape[0] < 10 * dim:
            raise SegmentationError(f'colour {name!r}: only {pix.shape[0]} labelled pixels')
        mean, cov = _robust_gaussian(features_of_bgr(pix, features), trim, ridge)
        models.append(ColourModel(name=str(name), mean=mean, covariance=cov))
    return ColourModelSet(features=features,
                          threshold_d2=float(threshold_d2 if threshold_d2 is not None
                                             else CHI2_997[dim]),
                          models=tuple(models), lut_bits=lut_bits)


def evaluate_colour_models(models: ColourModelSet, frames: Sequence[np.ndarray],
                           label_masks: Sequence[np.ndarray],
                           marker_to_colour: Sequence[int] | None = None,
                           erode_px: int = 1, background_margin_px: int = 3
                           ) -> dict[str, float]:
    """Pixel recall on labelled markers and false-positive rate on the background (lookup table).

    ``marker_to_colour[k-1]`` is the colour index of label value k (default k-1). Marker pixels
    are eroded by ``erode_px`` and background pixels kept ``background_margin_px`` away from any
    marker, so anti-aliased rims count for neither. Returns recall, background_fpr, and the
    wrong-colour rate among marker pixels.
    """
    seg = MarkerSegmenter(models)
    hit = total = wrong = fp = bg_total = 0
    k_er = np.ones((2 * erode_px + 1,) * 2, np.uint8)
    k_bg = np.ones((2 * background_margin_px + 1,) * 2, np.uint8)
    for frame, mask in zip(frames, label_masks):
        lab = seg.classify(frame)
        for k in np.unique(mask):
            if k == 0:
                continue
            sel = cv2.erode((mask == k).astype(np.uint8), k_er).astype(bool)
            want = (marker_to_colour[k - 1] if marker_to_colour is not None else k - 1) + 1
            got = lab[sel]
            total += got.size
            hit += int(np.count_nonzero(got == want))
            wrong += int(np.count_nonzero((got != want) & (got != 0)))
        bg = cv2.dilate((mask > 0).astype(np.uint8), k_bg) == 0
        bg_total += int(np.count_nonzero(bg))
        fp += int(np.count_nonzero(lab[bg]))
    return {'recall': hit / max(total, 1), 'background_fpr': fp / max(bg_total, 1),
            'wrong_colour': wrong / max(total, 1), 'marker_pixels': float(total)}

