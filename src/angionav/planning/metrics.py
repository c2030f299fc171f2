"""Path metrics of Table III: disambiguation success and target arrival, on pixel paths.

Definitions (the same text is in the README):

* **Vessel label of a path pixel**: the value of the case's label map there (phantom: the vessel whose
  projected centreline is nearest; ARCADE: the SYNTAX segment of the polygon covering it); an unlabelled
  pixel takes the label of the nearest labelled pixel within ``LABEL_REACH_PX``, else it has none.
* **Passing a crossing**: an apparent crossing is a centre ``rc`` with a radius ``radius_px`` (its overlap
  extent). The route passes it when some route pixel is within ``radius_px`` of ``rc``. The label *before*
  is the most common label of the last ``LABEL_WINDOW`` (6) labelled route pixels before the first pixel
  inside that disk, the label *after* that of the first ``LABEL_WINDOW`` labelled route pixels after the
  last one inside it (a window, so one stray pixel labelled by a neighbouring vessel does not decide;
  unknown when the route starts or ends inside the disk).
* **Switching vessel at a crossing**: before and after are both known, differ, and either are not
  related (neither is an ancestor of the other in the vessel tree; ARCADE: in the SYNTAX tree) or are
  exactly the crossing's two vessels.
* **Passing a crossing along the true route**: the route passes the crossing, and the ``LABEL_WINDOW``
  route pixels just before the disk and those just after it each lie within ``tol_px`` (2 px) of the true
  route, in the median (a side is not checked when the route starts or ends inside the disk). Geometry,
  not labels, decides here: inside a merged overlap the skeleton can drift towards the other vessel.
  Without a true route the known before/after labels must both be labels of the true route instead.
* **Disambiguation success**: the route passes every apparent crossing on the true route along the true
  route, and at every other apparent crossing it passes it does not switch vessel (no shortcut through it).
* **Target arrival**: the route's last pixel is within ``reach_tol_px`` (5 px) of the target, and at least
  ``min_fraction`` (90 %) of the route's arc length lies within ``tol_px`` (2 px) of the true route polyline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

LABEL_REACH_PX = 3.0
LABEL_WINDOW = 6


@dataclass(frozen=True)
class CaseCrossing:
    """An apparent crossing of a case: centre (row, col) px, radius px, its two vessel labels, and whether
    the true route passes it."""

    rc: tuple[float, float]
    radius_px: float
    vessels: tuple[int, int]
    on_route: bool


def densify(polyline_rc: np.ndarray, step_px: float = 0.25) -> np.ndarray:
    """(M, 2) points along a (K, 2) polyline, at most ``step_px`` apart, vertices included."""
    pts = np.asarray(polyline_rc, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return pts[:1].copy()
    # Segment k (a -> b) gets n_k = max(ceil(|b - a| / step), 1) points a + (b - a) * i / n_k, i = 1..n_k: the
    # same numbers as a loop over the segments, computed at once.
    delta = pts[1:] - pts[:-1]
    n = np.maximum(np.ceil(np.sqrt((delta * delta).sum(1)) / step_px).astype(np.int64), 1)
    seg = np.repeat(np.arange(len(delta)), n)
    i = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n) + 1
    return np.concatenate([pts[:1], pts[:-1][seg] + delta[seg] * (i / n[seg])[:, None]])


def length_weights(path_rc: np.ndarray) -> np.ndarray:
    """(K,) arc length (px) attributed to each path point: half of each adjacent step."""
    pts = np.asarray(path_rc, dtype=np.float64)
    if len(pts) < 2:
        return np.ones(len(pts))
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    w = np.zeros(len(pts))
    w[:-1] += step / 2
    w[1:] += step / 2
    return w


def route_coverage(path_rc: np.ndarray, true_route_rc: np.ndarray, tol_px: float = 2.0) -> float:
    """Fraction of the route's arc length within ``tol_px`` of the true route polyline (1.0 for one pixel
    on it). Both are (K, 2) (row, col) pixel arrays."""
    dist, _ = cKDTree(densify(true_route_rc)).query(np.asarray(path_rc, dtype=np.float64))
    w = length_weights(path_rc)
    if w.sum() == 0:
        return float(np.all(dist <= tol_px))
    return float(w[dist <= tol_px].sum() / w.sum())


def target_arrival(
    path_rc: np.ndarray,
    true_route_rc: np.ndarray,
    target_rc,
    tol_px: float = 2.0,
    min_fraction: float = 0.9,
    reach_tol_px: float = 5.0,
) -> bool:
    """Target arrival (see module docstring): ends within ``reach_tol_px`` of ``target_rc`` and at least
    ``min_fraction`` of its length lies within ``tol_px`` of the true route."""
    path = np.asarray(path_rc, dtype=np.float64)
    if len(path) == 0:
        return False
    reached = np.linalg.norm(path[-1] - np.asarray(target_rc, dtype=np.float64)) <= reach_tol_px
    return bool(reached and route_coverage(path, true_route_rc, tol_px) >= min_fraction)


def path_labels(path_rc: np.ndarray, label_map: np.ndarray) -> np.ndarray:
    """(K,) vessel label of each path pixel (-1 when none within LABEL_REACH_PX); label_map (H, W) int,
    -1 for background."""
    idx = np.clip(np.rint(path_rc).astype(np.int64), 0, np.array(label_map.shape) - 1)
    lab = label_map[idx[:, 0], idx[:, 1]].astype(np.int64)
    if (lab < 0).any():
        r0, c0 = np.maximum(idx.min(0) - 4, 0)
        r1, c1 = np.minimum(idx.max(0) + 5, label_map.shape)
        window = label_map[r0:r1, c0:c1]
        dist, (ri, ci) = distance_transform_edt(window < 0, return_indices=True)
        for k in np.flatnonzero(lab < 0):
            r, c = idx[k, 0] - r0, idx[k, 1] - c0
            if dist[r, c] <= LABEL_REACH_PX:
                lab[k] = window[ri[r, c], ci[r, c]]
    return lab


def _majority(values: list[int]) -> int | None:
    """Most common value (ties: the one nearest the crossing, i.e. first in ``values``), None for none."""
    if not values:
        return None
    counts = {v: values.count(v) for v in values}
    best = max(counts.values())
    return int(next(v for v in values if counts[v] == best))


def _labels_around(labels: np.ndarray, inside: np.ndarray) -> tuple[int | None, int | None]:
    """Majority labels of the LABEL_WINDOW labelled pixels before the disk and after it (see module docstring)."""
    k = np.flatnonzero(inside)
    before = [int(x) for x in labels[: k[0]] if x >= 0][-LABEL_WINDOW:][::-1]
    after = [int(x) for x in labels[k[-1] + 1 :] if x >= 0][:LABEL_WINDOW]
    return _majority(before), _majority(after)


def switches_vessel(
    before: int | None, after: int | None, crossing: CaseCrossing, related: set[frozenset[int]]
) -> bool:
    """Switching vessel at a crossing (see module docstring); ``related`` holds ancestor/descendant label pairs."""
    if before is None or after is None or before == after:
        return False
    pair = frozenset((before, after))
    return pair not in related or pair == frozenset(crossing.vessels)


def _on_track(path: np.ndarray, window: np.ndarray, tree: cKDTree, tol_px: float) -> bool:
    """True when the median distance of ``path[window]`` to the true route is within ``tol_px`` (or no window)."""
    return True if len(window) == 0 else bool(np.median(tree.query(path[window])[0]) <= tol_px)


def crossing_outcomes(
    path_rc: np.ndarray,
    labels: np.ndarray,
    crossings: list[CaseCrossing],
    route_labels: set[int],
    related: set[frozenset[int]],
    true_route_rc: np.ndarray | None = None,
    tol_px: float = 2.0,
) -> list[dict]:
    """Per crossing: passed, before, after, switched, on_track, ok (its part of disambiguation success)."""
    path = np.asarray(path_rc, dtype=np.float64)
    tree = None if true_route_rc is None else cKDTree(densify(true_route_rc))
    out = []
    for c in crossings:
        inside = np.linalg.norm(path - np.asarray(c.rc), axis=1) <= c.radius_px if len(path) else np.zeros(0, bool)
        passed = bool(inside.any())
        before, after = _labels_around(labels, inside) if passed else (None, None)
        switched = passed and switches_vessel(before, after, c, related)
        on_track = None
        if c.on_route and passed and tree is not None:
            k = np.flatnonzero(inside)
            pre = np.arange(max(k[0] - LABEL_WINDOW, 0), k[0])
            post = np.arange(k[-1] + 1, min(k[-1] + 1 + LABEL_WINDOW, len(path)))
            on_track = _on_track(path, pre, tree, tol_px) and _on_track(path, post, tree, tol_px)
        if not c.on_route:
            ok = not switched
        elif tree is not None:
            ok = passed and bool(on_track)
        else:
            ok = passed and not switched and all(x is None or x in route_labels for x in (before, after))
        out.append(
            dict(
                rc=c.rc,
                on_route=c.on_route,
                passed=passed,
                before=before,
                after=after,
                switched=switched,
                on_track=on_track,
                ok=bool(ok),
            )
        )
    return out


def disambiguation_success(
    path_rc: np.ndarray,
    label_map: np.ndarray,
    crossings: list[CaseCrossing],
    route_labels: set[int],
    related: set[frozenset[int]],
    true_route_rc: np.ndarray | None = None,
    tol_px: float = 2.0,
) -> bool:
    """Disambiguation success (see module docstring) of a (K, 2) pixel route; ``true_route_rc`` (K, 2) when known."""
    labels = path_labels(path_rc, label_map) if len(path_rc) else np.zeros(0, np.int64)
    return all(
        o["ok"] for o in crossing_outcomes(path_rc, labels, crossings, route_labels, related, true_route_rc, tol_px)
    )
