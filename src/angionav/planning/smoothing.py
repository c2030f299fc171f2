"""The smoothing step every planner ends with: a continuous trajectory along the skeleton, inside the mask."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d


def _inside(points: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(K,) bool: the pixel nearest each (row, col) float point is in ``mask`` (and in the image)."""
    idx = np.rint(points).astype(np.int64)
    h, w = mask.shape
    ok = (idx[:, 0] >= 0) & (idx[:, 0] < h) & (idx[:, 1] >= 0) & (idx[:, 1] < w)
    out = np.zeros(len(points), dtype=bool)
    out[ok] = mask[idx[ok, 0], idx[ok, 1]]
    return out


def smooth_path(
    path_rc: np.ndarray, mask: np.ndarray | None = None, sigma_px: float = 2.0, steps: int = 6
) -> np.ndarray:
    """Gaussian-smooth a skeleton pixel path, keeping its ends fixed and every point inside the mask.

    The pixel path is resampled to unit arc-length spacing and each coordinate is filtered with a Gaussian of
    ``sigma_px`` (pixels of arc length) over an odd extension about each end, so the ends stay where they are. Where a smoothed point falls
    outside ``mask``, it is pulled back towards its skeleton point (halving the displacement up to ``steps``
    times, the skeleton point itself being inside the mask), so the trajectory stays in the vessel.

    Args:
        path_rc: (K, 2) int or float skeleton pixels (row, col), 8-connected, in route order.
        mask: (H, W) bool vessel mask, or None to skip the containment step.
        sigma_px: smoothing scale in pixels of arc length; 0 returns the resampled path.
        steps: number of halvings allowed when pulling a point back into the mask.

    Returns:
        (M, 2) float (row, col) trajectory, consecutive points at most ~1 px apart, M >= 1.
    """
    pts = np.asarray(path_rc, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 3:
        return pts.copy()
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.concatenate([[True], seg > 0])
    arc, pts = arc[keep], pts[keep]
    if len(pts) < 3:
        return pts.copy()
    samples = np.linspace(0.0, arc[-1], max(int(np.ceil(arc[-1])) + 1, 2))
    base = np.stack([np.interp(samples, arc, pts[:, 0]), np.interp(samples, arc, pts[:, 1])], axis=1)
    if sigma_px <= 0:
        return base
    # Odd (point-symmetric) extension about each end keeps the ends fixed and straight ends straight.
    pad = min(len(base) - 1, int(np.ceil(4 * sigma_px)))
    head = 2 * base[0] - base[1 : pad + 1][::-1]
    tail = 2 * base[-1] - base[-pad - 1 : -1][::-1]
    ext = np.concatenate([head, base, tail])
    smooth = gaussian_filter1d(ext, sigma=sigma_px, axis=0, mode="nearest")[pad : pad + len(base)]
    smooth[0], smooth[-1] = base[0], base[-1]
    if mask is None:
        return smooth
    for _ in range(steps):
        out = ~_inside(smooth, mask)
        if not out.any():
            break
        smooth[out] = 0.5 * (smooth[out] + base[out])
    out = ~_inside(smooth, mask)
    smooth[out] = base[out]
    return smooth
