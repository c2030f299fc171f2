"""Small synthetic trees in an AP view (image columns = patient x, rows = -z) for tests and the loop demo."""

from __future__ import annotations

import numpy as np

from angionav.data.phantom.projection import CArm
from angionav.data.phantom.types import Vessel
from angionav.sim.wire import make_vessel


def ap_carm(size: int = 256) -> CArm:
    """Anterior-posterior view: image columns run along +x, rows along -z, the ray along -y."""
    return CArm(0.0, 0.0, 1100.0, 750.0, 170.0 / size, size)


def line(start, direction, length_mm: float, step_mm: float = 0.5) -> np.ndarray:
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    t = np.arange(0.0, length_mm + 1e-9, step_mm)
    return np.asarray(start, dtype=np.float64) + t[:, None] * d


def side_branch_tree(side: str, carm: CArm, angle_deg: float = 45.0) -> list[Vessel]:
    """A straight parent along +x (left to right on the monitor) with one child leaving at its middle,
    ``angle_deg`` towards ``side`` ("left" = up on the monitor when heading right, "right" = down)."""
    parent = make_vessel(0, line((-50.0, 0.0, 0.0), (1, 0, 0), 100.0), carm, radius_mm=1.5)
    k = 100  # x = 0
    a = np.radians(angle_deg) * (1 if side == "left" else -1)
    child = make_vessel(1, line(parent.points_3d[k], (np.cos(a), 0.0, np.sin(a)), 40.0), carm, 0, k, 1.1)
    return [parent, child]


def two_branch_tree(carm: CArm, angle_deg: float = 40.0) -> list[Vessel]:
    """A root along +x splitting at its end into a left (up) and a right (down) branch, like the left main."""
    root = make_vessel(0, line((-50.0, 0.0, 0.0), (1, 0, 0), 40.0), carm, radius_mm=1.6)
    end = len(root.points_3d) - 1
    a = np.radians(angle_deg)
    left = make_vessel(1, line(root.points_3d[end], (np.cos(a), 0.0, np.sin(a)), 45.0), carm, 0, end, 1.2)
    right = make_vessel(2, line(root.points_3d[end], (np.cos(a), 0.0, -np.sin(a)), 45.0), carm, 0, end, 1.2)
    return [root, left, right]


def crossing_tree(carm: CArm, depth_gap_mm: float = 30.0) -> list[Vessel]:
    """Two separate vessels that cross in 2D (an X) but lie ``depth_gap_mm`` apart along the ray."""
    a = make_vessel(0, line((-50.0, 0.0, 0.0), (1, 0, 0), 100.0), carm, radius_mm=1.5)
    b = make_vessel(1, line((-30.0, depth_gap_mm, 35.0), (1, 0, -1), 90.0), carm, radius_mm=1.5)
    return [a, b]
