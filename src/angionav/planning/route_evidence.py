"""The image evidence along a candidate route: what the route verifier (``planning.verifier``) reads.

A candidate becomes a sequence sampled every ``STEP_PX`` pixels along its skeleton path (``route_sequence``: the
channels of ``SEQUENCE_CHANNELS``, from ``evidence_maps`` of the image and the mask). One channel (``shared``)
marks where the query's other candidates run along the route, so a reader of the sequence can tell the stretches
where candidates differ (where the choice is made) from those they share. ``candidate_sequences`` gives the
sequences of one query's candidates; the maps are computed once per graph and image (``image_evidence``).

The evidence maps, all at the graph's own grid:
    attenuation: -log(I) minus its local background (a normalised Gaussian average, sigma 8 px, over the pixels
        off the mask); for an X-ray (or the phantom), mu times the chord through the vessels at the pixel.
    radius: the distance to the nearest off-mask pixel (px), the local vessel radius on a centreline.
    density: the mask's share of the 9 x 9 window around the pixel (high where vessels merge).
"""

from __future__ import annotations

import hashlib
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

STEP_PX = 2
"""Sampling step of a route sequence, in skeleton pixels."""
PERP_OFFSETS_PX = (-8, -4, 4, 8)
"""Offsets (px) across the route at which the attenuation is sampled (neighbouring or merged vessels)."""
TURN_HALF_WINDOWS = (3, 8)
"""Half windows (in samples) of the two turn channels: 1 - cos of the angle between the chords in and out."""
SEQUENCE_CHANNELS = (
    "attenuation",  # background-corrected -log I on the route
    "radius",  # distance to the mask's edge / 5 px
    "density",  # mask share of the 9 x 9 window
    *(f"attenuation_across_{o:+d}" for o in PERP_OFFSETS_PX),
    *(f"turn_{h}" for h in TURN_HALF_WINDOWS),
    "junction",  # exp(-distance to the nearest junction node / 4 px)
    "progress",  # arc position along the route, 0 at the source, 1 at the target
    "to_target",  # Euclidean distance to the target / 256 px
    "from_source",  # Euclidean distance from the source / 256 px
    "shared",  # share of the query's other candidates that pass within SHARED_RADIUS_PX (0 for a lone route)
)
SHARED_RADIUS_PX = 1.5
"""A sample point is on another candidate when that candidate's skeleton path passes within this distance."""
_BACKGROUND_SIGMA_PX = 8.0
_GAUSS_KSIZE = 2 * int(4.0 * _BACKGROUND_SIGMA_PX + 0.5) + 1
_DENSITY_WINDOW_PX = 9
CROP_MARGIN_PX = int(4.0 * _BACKGROUND_SIGMA_PX + 0.5) + max(abs(o) for o in PERP_OFFSETS_PX) + 2
"""Margin round the candidates' bounding box inside which ``candidate_sequences`` computes the evidence maps: the
Gaussian's reach (scipy's default truncation, 4 sigma) plus the farthest sample across a route plus interpolation,
so the sampled values equal those of maps of the whole image wherever a vessel's edge lies within the margin."""


@dataclass
class EvidenceMaps:
    """The per-pixel maps a route sequence samples (see the module docstring)."""

    attenuation: np.ndarray
    radius: np.ndarray
    density: np.ndarray
    origin: tuple[int, int] = (0, 0)
    """(row, col) of the maps' first pixel in the image (a crop's offset)."""


def evidence_maps(image: np.ndarray, mask: np.ndarray, window: tuple[int, int, int, int] | None = None) -> EvidenceMaps:
    """``EvidenceMaps`` of a 2D image with intensities in [0, 1] (dark vessels) and its vessel mask (same shape).

    ``window``: (row0, row1, col0, col1), the maps of that crop only (``origin`` (row0, col0)).
    """
    image = np.asarray(image, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    if image.ndim != 2 or image.shape != mask.shape:
        raise ValueError(f"image {image.shape} and mask {mask.shape} must be 2D arrays of one shape")
    origin = (0, 0)
    if window is not None:
        r0, r1, c0, c1 = (int(x) for x in window)
        image, mask, origin = image[r0:r1, c0:c1], mask[r0:r1, c0:c1], (r0, c0)
    att = -np.log(np.clip(image, 1e-3, None))
    off = (~mask).astype(np.float64)
    background = _gaussian(att * off) / np.maximum(_gaussian(off), 1e-3)
    return EvidenceMaps(
        attenuation=att - background,
        radius=cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(np.float64),
        density=cv2.blur(
            mask.astype(np.float64), (_DENSITY_WINDOW_PX, _DENSITY_WINDOW_PX), borderType=cv2.BORDER_REFLECT
        ),
        origin=origin,
    )


def _gaussian(values: np.ndarray) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter(values, _BACKGROUND_SIGMA_PX)`` (its kernel, truncated at 4 sigma, and its
    'reflect' border) with OpenCV in float32: about four times faster, within 1e-5 of it (tested)."""
    blurred = cv2.GaussianBlur(
        np.ascontiguousarray(values, dtype=np.float32),
        (_GAUSS_KSIZE, _GAUSS_KSIZE),
        _BACKGROUND_SIGMA_PX,
        borderType=cv2.BORDER_REFLECT,
    )
    return blurred.astype(np.float64)


def _sample(values: np.ndarray, rc: np.ndarray) -> np.ndarray:
    return ndimage.map_coordinates(values, rc.T, order=1, mode="nearest")


def route_sequence(
    pixel_path: np.ndarray,
    junction_rc: np.ndarray,
    maps: EvidenceMaps,
    source_rc: Sequence[float],
    target_rc: Sequence[float],
    others: Sequence[np.ndarray] = (),
) -> np.ndarray:
    """(len(SEQUENCE_CHANNELS), L) float32 sequence of a route's (N, 2) (row, col) skeleton path.

    ``junction_rc``: (J, 2) positions of the graph's junction nodes (degree >= 3); may be empty.
    ``others``: the skeleton paths of the other candidates of the same query (the ``shared`` channel: where they
    run along this one, the candidates agree, and the conditional logit compares them where they differ).
    """
    points = _route_points(pixel_path)
    (sampled,) = _map_samples(maps, [points])
    return _sequence(points[0], sampled, junction_rc, source_rc, target_rc, _shared(points[0], others))


def _route_points(pixel_path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A route's sample points (every ``STEP_PX`` pixels of its path, or every pixel of a short one) and the unit
    vector across the route at each."""
    path = np.asarray(pixel_path, dtype=np.float64).reshape(-1, 2)
    p = path[::STEP_PX] if len(path) >= 3 * STEP_PX else path
    d = np.gradient(p, axis=0) if len(p) > 1 else np.zeros_like(p)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-6)
    return p, np.stack([-d[:, 1], d[:, 0]], 1)


def _map_samples(maps: EvidenceMaps, points: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
    """Per route (``_route_points``), its (3 + len(PERP_OFFSETS_PX), L) samples of the maps: attenuation, radius,
    density, then the attenuation across the route; one interpolation per map for all the routes."""
    if not points:
        return []
    sizes = [len(p) for p, _ in points]
    q = np.concatenate([p for p, _ in points]) - np.asarray(maps.origin, dtype=np.float64)  # on the maps' grid
    across = np.concatenate([a for _, a in points])
    att = _sample(maps.attenuation, np.concatenate([q] + [q + o * across for o in PERP_OFFSETS_PX]))
    att = att.reshape(1 + len(PERP_OFFSETS_PX), -1)
    rows = np.vstack([att[:1], _sample(maps.radius, q)[None] / 5.0, _sample(maps.density, q)[None], att[1:]])
    return np.split(rows, np.cumsum(sizes)[:-1], axis=1)


def _sequence(p, sampled, junction_rc, source_rc, target_rc, shared) -> np.ndarray:
    """The sequence of ``route_sequence`` from a route's sample points, their ``_map_samples`` and ``shared``."""
    n = len(p)
    channels = list(sampled)
    idx = np.arange(n)
    for h in TURN_HALF_WINDOWS:
        u = p - p[np.clip(idx - h, 0, n - 1)]
        v = p[np.clip(idx + h, 0, n - 1)] - p
        norm = np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1)
        cos = np.where(norm > 1e-9, (u * v).sum(1) / np.maximum(norm, 1e-9), 1.0)
        channels.append(1.0 - cos)
    junction_rc = np.asarray(junction_rc, dtype=np.float64).reshape(-1, 2)
    if len(junction_rc):
        near = np.min(np.linalg.norm(p[:, None] - junction_rc[None], axis=2), axis=1)
        channels.append(np.exp(-near / 4.0))
    else:
        channels.append(np.zeros(n))
    channels.append(np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(n))
    channels.append(np.linalg.norm(p - np.asarray(target_rc, float), axis=1) / 256.0)
    channels.append(np.linalg.norm(p - np.asarray(source_rc, float), axis=1) / 256.0)
    channels.append(shared)
    return np.stack(channels).astype(np.float32)


def _shared(points: np.ndarray, others: Sequence[np.ndarray]) -> np.ndarray:
    """Per point, the share of ``others`` (skeleton paths) that pass within ``SHARED_RADIUS_PX``."""
    from scipy.spatial import cKDTree

    if not len(others):
        return np.zeros(len(points))
    near = [cKDTree(np.asarray(o, np.float64).reshape(-1, 2)).query(points)[0] <= SHARED_RADIUS_PX for o in others]
    return np.mean(near, axis=0)


def junction_positions(graph) -> np.ndarray:
    """(J, 2) (row, col) of the graph's nodes of degree >= 3."""
    rc = np.asarray(graph.node_rc, dtype=np.float64).reshape(-1, 2)
    if not graph.num_edges:
        return np.zeros((0, 2))
    degree = np.bincount(np.asarray(graph.edges).ravel(), minlength=len(rc))
    return rc[degree >= 3]


_MAPS: dict[int, tuple[weakref.ref, str, EvidenceMaps]] = {}


def _digest(image: np.ndarray) -> str:
    arr = np.ascontiguousarray(image)
    return hashlib.sha1(str((arr.shape, arr.dtype.str)).encode() + arr.tobytes()).hexdigest()


def _window(rows: np.ndarray, cols: np.ndarray, shape) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1): the pixels' bounding box plus ``CROP_MARGIN_PX``, inside ``shape``."""
    h, w = shape[:2]
    m = CROP_MARGIN_PX
    return (
        max(int(rows.min()) - m, 0),
        min(int(rows.max()) + m + 1, h),
        max(int(cols.min()) - m, 0),
        min(int(cols.max()) + m + 1, w),
    )


def image_evidence(graph, image: np.ndarray) -> EvidenceMaps:
    """``evidence_maps`` of ``image`` on ``graph``'s mask, over the mask's bounding box plus ``CROP_MARGIN_PX`` (every
    candidate runs on the mask's skeleton, so its samples equal those of maps of the whole image), computed once
    per graph and image: the queries on one graph share them (kept while the graph object lives; another image is
    computed anew)."""
    key, digest = id(graph), _digest(image)
    hit = _MAPS.get(key)
    if hit is not None and hit[0]() is graph and hit[1] == digest:
        return hit[2]
    rows, cols = np.nonzero(graph.mask)
    window = _window(rows, cols, np.shape(image)) if len(rows) else None
    maps = evidence_maps(image, graph.mask, window)
    _MAPS[key] = (weakref.ref(graph, lambda _ref, k=key: _MAPS.pop(k, None)), digest, maps)
    return maps


def candidate_sequences(
    routes: Sequence, graph, image: np.ndarray, source_rc, target_rc, cache: bool = True
) -> list[np.ndarray]:
    """``route_sequence`` of each candidate route (``PlannedRoute``) on ``graph`` (its mask) and ``image``.

    The evidence maps are those of the mask's bounding box, computed once per graph and image (``image_evidence``),
    or with ``cache=False`` on the candidates' bounding box plus ``CROP_MARGIN_PX`` only (the same values there);
    each candidate's ``shared`` channel is taken against all the others given.
    """
    if not routes:
        return []
    pts = np.concatenate([np.asarray(r.pixel_path, dtype=np.int64).reshape(-1, 2) for r in routes])
    window = _window(pts[:, 0], pts[:, 1], np.shape(image))
    maps = image_evidence(graph, image) if cache else evidence_maps(image, graph.mask, window)
    junctions = junction_positions(graph)
    paths = [np.asarray(r.pixel_path) for r in routes]
    points = [_route_points(path) for path in paths]
    return [
        _sequence(p, sampled, junctions, source_rc, target_rc, shared)
        for (p, _), sampled, shared in zip(points, _map_samples(maps, points), _shared_on_pixels(paths, window))
    ]


def _shared_on_pixels(paths: Sequence[np.ndarray], window: tuple[int, int, int, int]) -> list[np.ndarray]:
    """``_shared`` of each path against the others, for paths of integer pixels inside ``window``.

    Between integer pixels, a distance of at most ``SHARED_RADIUS_PX`` (1.5) means 8-connected neighbours, so each
    path marks its 3 x 3 neighbourhoods on a count raster once, instead of a tree query per pair of candidates.
    """
    r0, r1, c0, c1 = window
    count = np.zeros((r1 - r0 + 2, c1 - c0 + 2), np.int32)  # one pixel of border for the neighbourhoods
    flat = count.reshape(-1)  # a view
    offsets = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    cells = []
    for path in paths:
        rc = np.asarray(path, np.int64).reshape(-1, 2) - (r0 - 1, c0 - 1)
        near = (rc[:, None, :] + offsets[None]).reshape(-1, 2)
        flat[near[:, 0] * count.shape[1] + near[:, 1]] += 1  # a repeated index is raised once: one mark per path
        cells.append(rc)
    others = max(len(paths) - 1, 1)
    out = []
    for rc in cells:
        q = rc[::STEP_PX] if len(rc) >= 3 * STEP_PX else rc
        out.append((count[q[:, 0], q[:, 1]] - 1) / others)  # less the path's own mark
    return out
