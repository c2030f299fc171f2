"""Polyline resampling shared by the controller and the junction re-anchoring."""

from __future__ import annotations

import numpy as np


def densify(path_rc: np.ndarray, step_px: float = 0.5) -> np.ndarray:
    """(K, 2) polyline resampled every ``step_px``."""
    p = np.asarray(path_rc, dtype=np.float64)
    if len(p) < 2:
        return p.copy()
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(0.0, s[-1] + 1e-9, step_px)
    return np.stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])], axis=1)


__all__ = ["densify"]
