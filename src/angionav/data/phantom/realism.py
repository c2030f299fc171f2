"""Image statistics that compare phantom images with real angiograms (ARCADE).

All three are computed the same way on both: the vessel fraction of the mask, the vessel width in
pixels at skeleton pixels (twice the distance-transform value), and the relative contrast between the
vessels and a ring of background around them.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np
from skimage.morphology import skeletonize


def yolo_polygon_mask(label_path: str | Path, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool union of the YOLO-seg polygons (``cls x1 y1 x2 y2 ...``, normalised) in a label file."""
    mask = np.zeros(shape, np.uint8)
    for line in Path(label_path).read_text().splitlines():
        values = line.split()
        if len(values) < 7:
            continue
        xy = np.asarray(values[1:], dtype=np.float64).reshape(-1, 2) * [shape[1], shape[0]]
        cv2.fillPoly(mask, [np.round(xy).astype(np.int32)], 1)
    return mask.astype(bool)


def vessel_fraction(mask: np.ndarray) -> float:
    """Fraction of pixels that are vessel."""
    return float(np.asarray(mask, bool).mean())


def vessel_widths_px(mask: np.ndarray) -> np.ndarray:
    """(N,) vessel widths in pixels, 2 * distance to the background, sampled on the mask's skeleton."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return np.zeros(0)
    dist = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    return 2.0 * dist[skeletonize(mask)]


def vessel_contrast(image: np.ndarray, mask: np.ndarray, inner_px: int = 3, outer_px: int = 8) -> float:
    """(background - vessel) / background, the background a ring inner_px..outer_px px around the mask."""
    mask = np.asarray(mask, bool)
    m8 = mask.astype(np.uint8)
    near = cv2.dilate(m8, np.ones((2 * inner_px + 1,) * 2, np.uint8)).astype(bool)
    far = cv2.dilate(m8, np.ones((2 * outer_px + 1,) * 2, np.uint8)).astype(bool)
    ring = far & ~near
    if not mask.any() or not ring.any():
        return float("nan")
    bg = float(np.mean(image[ring]))
    return (bg - float(np.mean(image[mask]))) / max(bg, 1e-6)


def summarise(pairs: Iterable[tuple[np.ndarray, np.ndarray]]) -> dict[str, float]:
    """Mean vessel fraction, width percentiles (px) and mean contrast over (image in [0, 1], mask) pairs.

    ``pairs`` may be a generator: one image at a time is held in memory.
    """
    fractions, widths, contrasts = [], [], []
    for image, mask in pairs:
        fractions.append(vessel_fraction(mask))
        widths.append(vessel_widths_px(mask))
        contrasts.append(vessel_contrast(image, mask))
    all_widths = np.concatenate(widths)
    return {
        "images": len(fractions),
        "vessel_fraction": float(np.mean(fractions)),
        "width_p10_px": float(np.percentile(all_widths, 10)),
        "width_median_px": float(np.median(all_widths)),
        "width_p90_px": float(np.percentile(all_widths, 90)),
        "contrast": float(np.nanmean(contrasts)),
    }
