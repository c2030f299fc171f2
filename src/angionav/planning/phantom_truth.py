"""A phantom case's inputs regenerated from its seed: image, mask, vessel label map, spacing.

Shared by ``planning.cases.load_inputs`` (reading case files) and ``planning.case_generation`` (writing them);
it imports neither, so the two do not import each other.
"""

from __future__ import annotations

import hashlib

import numpy as np
from scipy.spatial import cKDTree

from angionav.planning.metrics import densify


def route_radius(sample, route) -> np.ndarray:
    """(K,) projected radius (px) at each point of a phantom ``TrueRoute``'s ``path_rc``: the used portion of each
    chain vessel's radius (a child's from its branch point on), resampled to K points when the counts differ."""
    vessels = sample.vessels
    ends = [vessels[n].branch_index for n in route.vessels[1:]] + [len(vessels[route.vessels[-1]].points_rc) - 1]
    parts = [
        vessels[vid].radius_px[: end + 1] if i == 0 else vessels[vid].radius_px[1 : end + 1]
        for i, (vid, end) in enumerate(zip(route.vessels, ends))
    ]
    radius = np.concatenate(parts)
    k = len(route.path_rc)
    return radius if len(radius) == k else np.interp(np.linspace(0, 1, k), np.linspace(0, 1, len(radius)), radius)


def phantom_label_map(sample) -> np.ndarray:
    """(H, W) int64: inside the mask, the id of the vessel whose projected centreline is nearest; -1 outside."""
    pts, owner = [], []
    for v in sample.vessels:
        d = densify(v.points_rc, 0.5)
        pts.append(d)
        owner.append(np.full(len(d), v.id))
    labels = np.full(sample.mask.shape, -1, dtype=np.int64)
    if not pts:
        return labels
    rr, cc = np.nonzero(sample.mask)
    _, k = cKDTree(np.concatenate(pts)).query(np.stack([rr, cc], 1).astype(float))
    labels[rr, cc] = np.concatenate(owner)[k]
    return labels


def mask_digest(mask: np.ndarray) -> str:
    """16-hex-digit SHA-1 of a bool mask: a case file records it to notice a changed phantom generator."""
    return hashlib.sha1(np.packbits(np.asarray(mask, dtype=bool)).tobytes()).hexdigest()[:16]


def phantom_arrays(
    seed: int, config: dict | None = None, expected_digest: str | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float]]:
    """(image, mask, label map, spacing) of phantom ``seed``.

    Raises:
        ValueError: ``expected_digest`` is given and the regenerated mask differs (the generator changed since
            the case file was written: regenerate the cases).
    """
    from angionav.data.phantom.generate import generate_phantom

    s = generate_phantom(seed, config)
    if expected_digest is not None and mask_digest(s.mask) != expected_digest:
        raise ValueError(
            f"phantom seed {seed} no longer matches its case file (the generator changed); "
            "regenerate the cases: python -m angionav.planning.case_generation phantom <out.jsonl>"
        )
    return s.image, s.mask, phantom_label_map(s), tuple(s.spacing)
