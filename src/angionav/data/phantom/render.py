"""Rasterise projected tubes and turn path lengths into a DSA-like image.

A tube is a projected centreline (K, 2) in pixels with a radius (K,) in pixels. Its footprint holds,
for each pixel of a bounding-box crop, the chord length of the ray through the tube
(2 sqrt(r^2 - d^2), d the distance to the centreline) and the index of the nearest centreline
point. Beer-Lambert then gives I = I0 exp(-mu * sum of chords in mm).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

MIN_MASK_HALF_WIDTH_PX = 0.75  # thin vessels still get a connected mask at least 1.5 px wide


@dataclass
class Footprint:
    """One tube on the image grid, restricted to the crop rows r0:r0+h, cols c0:c0+w.

    Attributes:
        r0, c0: top-left pixel of the crop.
        chord_px: (h, w) float32 chord length in pixels (0 outside the tube).
        covered: (h, w) bool, pixel centre within max(r, MIN_MASK_HALF_WIDTH_PX) of the centreline.
        index: (h, w) int32 nearest centreline point index, -1 outside ``covered``.
    """

    r0: int
    c0: int
    chord_px: np.ndarray
    covered: np.ndarray
    index: np.ndarray

    def slices(self) -> tuple[slice, slice]:
        """Where the crop sits in the full image."""
        h, w = self.covered.shape
        return slice(self.r0, self.r0 + h), slice(self.c0, self.c0 + w)


def tube_footprint(points_rc: np.ndarray, radius_px: np.ndarray, shape: tuple[int, int]) -> Footprint | None:
    """Footprint of one tube (points (K, 2) px, radius (K,) px) on an image of ``shape``; None if off-image."""
    points_rc = np.asarray(points_rc, dtype=np.float64)
    radius_px = np.asarray(radius_px, dtype=np.float64)
    reach = max(float(radius_px.max()), MIN_MASK_HALF_WIDTH_PX) + 2.0
    lo = np.floor(points_rc.min(axis=0) - reach).astype(int)
    hi = np.ceil(points_rc.max(axis=0) + reach).astype(int) + 1
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, shape)
    if np.any(hi - lo < 1):
        return None
    h, w = int(hi[0] - lo[0]), int(hi[1] - lo[1])
    local = points_rc - lo
    # rasterise the centreline densely (0.4 px steps) and remember each pixel's segment
    if len(local) == 1:
        local = np.concatenate([local, local])
        radius_px = np.concatenate([radius_px, radius_px])
    seg_len = np.linalg.norm(np.diff(local, axis=0), axis=1)
    steps = np.maximum(np.ceil(seg_len / 0.4).astype(int), 1)
    seg_id = np.repeat(np.arange(len(seg_len)), steps)
    first = np.repeat(np.cumsum(steps) - steps, steps)
    frac = (np.arange(len(seg_id)) - first) / np.repeat(steps, steps)
    dense = local[seg_id] + frac[:, None] * (local[seg_id + 1] - local[seg_id])
    pix = np.rint(dense).astype(int)
    inside = (pix[:, 0] >= 0) & (pix[:, 0] < h) & (pix[:, 1] >= 0) & (pix[:, 1] < w)
    seg_img = np.full((h, w), -1, np.int32)
    if not inside.any():
        return None
    seg_img[pix[inside, 0], pix[inside, 1]] = seg_id[inside]
    src = np.where(seg_img >= 0, 0, 1).astype(np.uint8)
    approx, labels = cv2.distanceTransformWithLabels(src, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    zero_seg = seg_img[src == 0]  # label l (1-based) is the l-th zero pixel in raster order
    band_r, band_c = np.nonzero(approx <= reach)
    seg = zero_seg[labels[band_r, band_c] - 1]
    keep = approx[band_r, band_c] <= np.maximum(radius_px[seg], MIN_MASK_HALF_WIDTH_PX) + 1.5
    band_r, band_c, seg = band_r[keep], band_c[keep], seg[keep]
    # exact distance to the segment found; where the foot of the perpendicular falls off its end, try the
    # neighbouring segment on that side too (the rasterised pixel may belong to either)
    pr = np.stack([band_r, band_c], axis=1).astype(np.float64)
    n_seg = len(seg_len)

    def foot(s: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, ab = local[s], local[s + 1] - local[s]
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0, 1)
        return (
            np.linalg.norm(p - (a + t[:, None] * ab), axis=1),
            t,
            radius_px[s] + t * (radius_px[s + 1] - radius_px[s]),
        )

    best_d, t, best_r = foot(seg, pr)
    best_i = seg + np.rint(t).astype(np.int64)
    for side, off_end in ((-1, (t <= 0) & (seg > 0)), (1, (t >= 1) & (seg < n_seg - 1))):
        idx = np.nonzero(off_end)[0]
        if len(idx):
            d2, t2, r2 = foot(seg[idx] + side, pr[idx])
            better = d2 < best_d[idx]
            sel = idx[better]
            best_d[sel], best_r[sel] = d2[better], r2[better]
            best_i[sel] = seg[sel] + side + np.rint(t2[better]).astype(np.int64)
    chord = np.zeros((h, w), np.float32)
    chord[band_r, band_c] = 2.0 * np.sqrt(np.maximum(best_r**2 - best_d**2, 0.0))
    covered = np.zeros((h, w), bool)
    hit = best_d <= np.maximum(best_r, MIN_MASK_HALF_WIDTH_PX)
    covered[band_r[hit], band_c[hit]] = True
    index = np.full((h, w), -1, np.int32)
    index[band_r[hit], band_c[hit]] = np.minimum(best_i[hit], len(points_rc) - 1)
    return Footprint(int(lo[0]), int(lo[1]), chord, covered, index)


def render_tubes(tubes: list[tuple[np.ndarray, np.ndarray]], shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Total chord length (H, W) float32 in pixels and the union mask (H, W) bool of several tubes.

    ``tubes`` is a list of (points_rc (K, 2), radius_px (K,)). Used for test geometry such as two crossing
    straight tubes; the phantom generator uses :func:`tube_footprint` directly to keep per-vessel data.
    """
    chord = np.zeros(shape, np.float32)
    mask = np.zeros(shape, bool)
    for points, radius in tubes:
        fp = tube_footprint(points, radius, shape)
        if fp is not None:
            chord[fp.slices()] += fp.chord_px
            mask[fp.slices()] |= fp.covered
    return chord, mask


def _smooth_field(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    coarse = rng.standard_normal((cells, cells)).astype(np.float32)
    return cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC)


def background(rng: np.random.Generator, size: int, texture: float, heart_rc: np.ndarray) -> np.ndarray:
    """Anatomy-like background I0 (size, size) float32 around 0.6-0.75.

    Multi-scale smooth texture, a darker soft heart shadow around the projected heart outline
    ``heart_rc`` (N, 2) px, a diaphragm dome, a few faint rib-like bands and, in about a third of the
    images, the sharp straight edge of a wedge filter.
    """
    low = 64
    s = low / size
    base = np.full((low, low), rng.uniform(0.62, 0.76), np.float32)
    shadow = np.zeros((low, low), np.uint8)
    hull = cv2.convexHull(np.round(heart_rc[:, ::-1] * s).astype(np.int32))
    cv2.fillConvexPoly(shadow, hull, 1)
    base -= rng.uniform(0.03, 0.08) * cv2.GaussianBlur(shadow.astype(np.float32), (0, 0), 4.0)
    rows = np.arange(low, dtype=np.float32)[:, None]
    cols = np.arange(low, dtype=np.float32)[None, :]
    dome = low * rng.uniform(0.75, 1.1) - 0.015 * low * ((cols - low * rng.uniform(0.2, 0.8)) / (0.25 * low)) ** 2
    base -= rng.uniform(0.04, 0.12) / (1.0 + np.exp(-(rows - dome) / 2.0))
    for _ in range(int(rng.integers(2, 5))):  # ribs: faint curved bright bands
        y0, tilt, curve = rng.uniform(0, low), rng.uniform(-0.4, 0.4), rng.uniform(-0.01, 0.01)
        centre = y0 + tilt * cols + curve * (cols - low / 2) ** 2
        base += rng.uniform(0.01, 0.03) * np.exp(-(((rows - centre) / rng.uniform(1.0, 2.0)) ** 2))
    for cells, weight in ((3, 0.6), (8, 0.25), (24, 0.08)):
        base += texture * weight * _smooth_field(rng, low, cells)
    image = cv2.resize(base, (size, size), interpolation=cv2.INTER_CUBIC)
    fine = rng.standard_normal((size // 4, size // 4)).astype(np.float32)
    image += 0.15 * texture * cv2.resize(fine, (size, size), interpolation=cv2.INTER_LINEAR)
    if rng.random() < 0.35:  # a wedge filter or collimator blade: a straight, sharp brightness step
        angle, offset = rng.uniform(0, 2 * np.pi), rng.uniform(0.25, 0.75) * size
        rows_f, cols_f = _grid(size)
        signed = (rows_f - offset) * np.cos(angle) + (cols_f - offset) * np.sin(angle)
        image *= 1.0 - rng.uniform(0.5, 1.5) * texture * np.clip(0.5 + signed / (0.004 * size + 1.0), 0, 1)
    return image


@lru_cache(maxsize=8)
def _grid(size: int) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.mgrid[:size, :size].astype(np.float32)
    return rows, cols


@lru_cache(maxsize=8)
def _radial(size: int) -> np.ndarray:
    c = (size - 1) / 2.0
    yy, xx = _grid(size)
    return ((yy - c) ** 2 + (xx - c) ** 2) / (2 * c * c)


def finish_image(
    rng: np.random.Generator,
    intensity: np.ndarray,
    blur_sigma_px: float,
    vignetting: float,
    noise_poisson: float,
    noise_gaussian: float,
    border_px: int,
) -> np.ndarray:
    """Vignetting, collimator border, detector blur and Poisson-Gaussian noise; returns float32 in [0, 1]."""
    size = intensity.shape[0]
    image = intensity * (1.0 - vignetting * _radial(size))
    if border_px > 0:
        image[:border_px] *= 0.2
        image[-border_px:] *= 0.2
        image[:, :border_px] *= 0.2
        image[:, -border_px:] *= 0.2
    if blur_sigma_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), blur_sigma_px)
    variance = noise_poisson * np.clip(image, 0, None) + noise_gaussian**2
    image = image + np.sqrt(variance) * rng.standard_normal(image.shape, dtype=np.float32)
    return np.clip(image, 0.0, 1.0).astype(np.float32)
