"""Geometric and intensity features of a traced vessel graph (the paper's Eqs. for theta_ij, l_ij, d_ij).

Units: lengths and diameters are millimetres when ``spacing`` (s_row, s_col) mm/px is known, else pixels;
angles are radians. Steps along a path are measured in the physical frame M u_k with M = diag(spacing),
so turning and branch angles are true angles under anisotropic spacing (identical to the pixel-frame
equation when the spacing is isotropic).
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import cKDTree

from angionav.graph.types import VesselGraph

_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
DIRECTION_SKIP, DIRECTION_PIXELS = 5, 10
"""``branch_direction`` measures the chord from pixel ``DIRECTION_SKIP`` to ``DIRECTION_SKIP + DIRECTION_PIXELS``
along the edge: the first few pixels bend towards the junction's skeleton point (an oblique crossing of two
5 px tubes at 30/40/60/90 degrees measures 28/38/62/90 this way, but 75/62/62/82 from the node itself)."""


def radius_at(mask: np.ndarray, rc: np.ndarray, spacing: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """Distance transform D_M of ``mask`` sampled at pixels ``rc``: distance to the nearest background pixel.

    Equals ``scipy.ndimage.distance_transform_edt(mask, sampling=spacing)[rc]`` but only visits the mask's
    boundary: the nearest background pixel of any foreground pixel is 4-adjacent to the foreground.

    Args:
        mask: (H, W) bool. rc: (K, 2) int pixels inside the mask.
    Returns:
        (K,) float radius in mm (or px for unit spacing); +inf if the mask has no background.
    """
    m = np.asarray(mask)
    m = m.view(np.uint8) if m.dtype == bool and m.flags.c_contiguous else m.astype(np.uint8)
    w = m.shape[1]
    border = np.divmod(np.flatnonzero(cv2.dilate(m, _CROSS) > m), w)
    border = np.stack(border, 1)
    if len(rc) == 0:
        return np.zeros(0)
    if len(border) == 0:
        return np.full(len(rc), np.inf)
    s = np.asarray(spacing, dtype=float)
    return cKDTree(border * s, balanced_tree=False, compact_nodes=False).query(np.asarray(rc) * s)[0]


def _concat(paths: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All path pixels stacked (K, 2), the edge id of each, and each edge's start offset (E,)."""
    sizes = np.array([len(p) for p in paths], dtype=np.int64)
    pts = np.concatenate(paths) if paths else np.zeros((0, 2), dtype=np.int64)
    return pts, np.repeat(np.arange(len(paths)), sizes), np.cumsum(sizes) - sizes


def edge_geometry(
    paths: list[np.ndarray],
    spacing: tuple[float, float],
    radius_of_pixel: np.ndarray,
    image: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Per-edge turning angle, arc length, diameter and mean intensity, vectorised over all paths.

    theta_ij = 1/(|e|-2) sum_k arccos(<u_k, u_k+1> / |u_k||u_k+1|)   (0 when |e| <= 2)
    l_ij = sum_k ||M u_k||;   d_ij = 2/|e| sum_p D_M(p).

    Args:
        paths: E arrays (K_e, 2) int of ordered pixels. radius_of_pixel: (sum K_e,) D_M at those pixels.
        image: optional (H, W) float image for ``mean_intensity`` (0 when absent).
    Returns:
        name -> (E,) float: turning_angle (rad), length, diameter (mm or px), mean_intensity, chord_ratio
        (straight end-to-end distance / length, 1 for a straight edge, 0 for a closed loop).
    """
    n = len(paths)
    pts, eid, off = _concat(paths)
    sizes = np.bincount(eid, minlength=n)
    s = np.asarray(spacing, dtype=float)
    step = np.diff(pts, axis=0) * s
    same = eid[1:] == eid[:-1]  # steps inside one edge
    step_len = np.hypot(step[:, 0], step[:, 1]) * same
    length = np.bincount(eid[1:], step_len, minlength=n)
    # Successive steps inside one edge: pairs (k, k+1) of in-edge steps.
    pair = same[:-1] & same[1:]
    norm = step_len[:-1] * step_len[1:]
    cos = np.einsum("ij,ij->i", step[:-1], step[1:]) / np.where(norm > 0, norm, 1.0)
    turn = np.arccos(np.clip(cos, -1.0, 1.0)) * pair * (norm > 0)
    turn_sum = np.bincount(eid[1:-1], turn, minlength=n) if len(turn) else np.zeros(n)
    theta = np.where(sizes > 2, turn_sum / np.maximum(sizes - 2, 1), 0.0)
    diameter = 2.0 * np.bincount(eid, radius_of_pixel, minlength=n) / np.maximum(sizes, 1)
    if image is not None and len(pts):
        inten = np.bincount(eid, image[pts[:, 0], pts[:, 1]].astype(float), minlength=n) / np.maximum(sizes, 1)
    else:
        inten = np.zeros(n)
    last = off + sizes - 1
    chord = np.hypot(*((pts[last] - pts[off]) * s).T) if n else np.zeros(0)
    return {
        "turning_angle": theta,
        "length": length,
        "diameter": diameter,
        "mean_intensity": inten,
        "chord_ratio": np.where(length > 0, chord / np.where(length > 0, length, 1.0), 1.0),
    }


def branch_direction(
    graph: VesselGraph, edge: int, node: int, pixels: int = DIRECTION_PIXELS, skip: int = DIRECTION_SKIP
) -> np.ndarray:
    """(2,) unit (drow, dcol) direction in which ``edge`` leaves ``node``, in the physical frame.

    The chord from the ``skip``-th to the ``skip + pixels``-th path pixel counted from ``node``; on a
    shorter edge the window slides back towards the node (down to the whole edge). For a self-loop the
    direction leaving from the path's start is returned.
    """
    u, v = graph.edges[edge]
    if node not in (u, v):
        raise ValueError(f"edge {edge} ({u}, {v}) does not touch node {node}")
    path = graph.edge_paths[edge]
    path = path if u == node else path[::-1]
    return _direction(path, pixels, graph.spacing, skip)


def _direction(path: np.ndarray, pixels: int, spacing: tuple[float, float], skip: int = DIRECTION_SKIP) -> np.ndarray:
    """Unit chord direction path[k0] -> path[k1] (see branch_direction), physical frame; zero for one pixel."""
    k1 = min(skip + pixels, len(path) - 1)
    k0 = max(0, min(skip, k1 - pixels))
    d = (path[k1] - path[k0]).astype(float) * np.asarray(spacing, dtype=float)
    nrm = np.hypot(*d)
    return d / nrm if nrm > 0 else np.zeros(2)


def end_directions(graph: VesselGraph, pixels: int = DIRECTION_PIXELS, skip: int = DIRECTION_SKIP) -> np.ndarray:
    """(E, 2, 2) directions leaving each edge's u end ([:, 0]) and v end ([:, 1]), as ``branch_direction``."""
    if graph.num_edges == 0:
        return np.zeros((0, 2, 2))
    pts, _, off = _concat(graph.edge_paths)
    last = np.append(off[1:], len(pts)) - 1
    k1 = np.minimum(skip + pixels, last - off)
    k0 = np.maximum(0, np.minimum(skip, k1 - pixels))
    s = np.asarray(graph.spacing, dtype=float)
    fwd = (pts[off + k1] - pts[off + k0]) * s
    bwd = (pts[last - k1] - pts[last - k0]) * s
    out = np.stack([fwd, bwd], 1)
    nrm = np.linalg.norm(out, axis=2, keepdims=True)
    return np.where(nrm > 0, out / np.where(nrm > 0, nrm, 1.0), 0.0)


def grouped_angle_range(owner: np.ndarray, dirs: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per owner, (min, max) angle in rad between any two of its directions; 0 where it has fewer than two.

    Args:
        owner: (K,) int in [0, n), which owner each direction belongs to. dirs: (K, 2) unit vectors.
    Returns:
        two (n,) arrays.
    """
    lo, hi = np.zeros(n), np.zeros(n)
    count = np.bincount(owner, minlength=n)
    many = count >= 2
    if not many.any():
        return lo, hi
    o = np.argsort(owner, kind="stable")
    owner, dirs = owner[o], dirs[o]
    slot = np.arange(len(owner)) - (np.cumsum(count) - count)[owner]
    pad = np.full((n, int(count.max()), 2), np.nan)
    pad[owner, slot] = dirs
    ang = np.arccos(np.clip(np.einsum("nid,njd->nij", pad, pad), -1.0, 1.0))
    k = pad.shape[1]
    ang[:, np.arange(k), np.arange(k)] = np.nan
    with np.errstate(invalid="ignore"):
        lo[many] = np.nanmin(ang[many].reshape(int(many.sum()), -1), 1)
        hi[many] = np.nanmax(ang[many].reshape(int(many.sum()), -1), 1)
    return lo, hi


def node_aggregates(edges: np.ndarray, n_nodes: int, edge_feats: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """theta_i = mean theta_ij, d_i = max d_ij, l_i = mean l_ij over incident edges (a loop counts twice).

    Returns name -> (N,) float, plus ``degree``; nodes without edges get 0.
    """
    ends = edges.reshape(-1)
    both = np.repeat(np.arange(len(edges)), 2)
    deg = np.bincount(ends, minlength=n_nodes).astype(float)
    safe = np.maximum(deg, 1)
    dmax = np.zeros(n_nodes)
    np.maximum.at(dmax, ends, edge_feats["diameter"][both])
    return {
        "mean_turning_angle": np.bincount(ends, edge_feats["turning_angle"][both], n_nodes) / safe,
        "max_diameter": dmax,
        "mean_length": np.bincount(ends, edge_feats["length"][both], n_nodes) / safe,
        "degree": deg,
    }


def local_intensity(image: np.ndarray | None, rc: np.ndarray, half: int = 1) -> np.ndarray:
    """(N,) mean of ``image`` over the (2*half+1)^2 window at each pixel of ``rc`` (N, 2); 0 without image."""
    if image is None or len(rc) == 0:
        return np.zeros(len(rc))
    h, w = image.shape
    d = np.arange(-half, half + 1)
    rr = np.clip(rc[:, 0, None, None] + d[None, :, None], 0, h - 1)
    cc = np.clip(rc[:, 1, None, None] + d[None, None, :], 0, w - 1)
    return image[rr, cc].reshape(len(rc), -1).mean(1).astype(float)
