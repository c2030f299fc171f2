"""Routes that survive a broken mask: minimal paths on the vessel probability map.

A segmentation mask loses thin distal vessels and breaks the tree at small gaps; the probability map usually
still shows the vessel there. Three repairs follow the image rather than the mask, all as minimal paths of
``skimage.graph.MCP_Geometric`` on the cost ``-log max(p, prob_floor) + step_cost`` per pixel:

- **gap edges**: from each skeleton endpoint to the nearest (cheapest) centreline pixel of *another* mask
  component within ``max_gap_px``; a candidate is kept when the mean probability of its off-mask pixels is at
  least ``min_gap_prob``. Candidates are accepted cheapest first and only between pieces not yet joined (a
  spanning forest), so gap edges reconnect a broken tree without adding shortcuts between connected vessels.
- **extensions**: a source or target farther than the pipeline's point tolerance from the mask is joined to
  the cheapest centreline pixel within ``reach_px``, if the mean probability along the off-mask part is at
  least ``min_point_prob``; otherwise :class:`NoVesselPath` says how far the nearest vessel is.
- **the pieces' link** (:func:`connect_points`): when the source and target still lie on different pieces, the
  cheapest minimal path between those two pieces' centrelines, if its off-mask part is at most ``connect_px``.

Where the mask does not carry the route as it is (a point off the mask, or the points on different pieces), the
repair paths follow ``max(p, vesselness_weight * vesselness)`` instead of ``p``: the Sato ridge filter of the
image (:func:`vesselness_probability`) still shows the thin distal vessels to which the model gives almost no
probability. The probabilities reported for a gap or extension are always the model's.

The accepted paths are painted into the mask (``paint_radius``), the graph is built on the painted mask as
usual, and :func:`annotate_edges` flags the edges that run over painted pixels (``edge_attrs``: ``gap_kind``,
``gap_length``, ``gap_prob``), which the planners pay ``cost_factor`` times their length for. All lengths here
are model-grid pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from angionav.graph.skeleton import close_mask, skeleton_of

GAP, SOURCE_EXTENSION, TARGET_EXTENSION = 1, 2, 3
"""Values of the painted-kind map and of ``edge_attrs["gap_kind"]`` (0: segmented vessel)."""
KIND_NAMES = {GAP: "gap", SOURCE_EXTENSION: "source_extension", TARGET_EXTENSION: "target_extension"}
_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class GapSettings:
    """How far the pipeline may follow the image beyond the mask (``conf/plan.yaml`` ``gaps:``).

    Attributes:
        enabled: False: no gap edges (points off the mask still get the pipeline's plain tolerance check).
        extend_points: connect a source/target off the mask within ``reach_px`` (needs ``enabled``).
        extend_near_px: also connect a point that lies farther than this from the mask but within the pipeline's
            ``max_point_distance_px`` (image px), which is otherwise snapped to the nearest centreline, so the route
            stops that far short of it; when no plausible extension exists it is snapped as before; 0: off.
        given_masks: also repair a mask the user gave (no model probabilities: Sato vesselness of the image
            stands in); False plans on a given mask as it is.
        max_gap_px: longest off-mask stretch of a gap edge.
        min_gap_prob: least mean vessel probability over a gap edge's off-mask pixels.
        reach_px: farthest a source/target may lie from the mask and still be connected.
        min_point_prob: least mean vessel probability over an extension's off-mask pixels (0.01: the distal ends the
            segmenter misses carry 0.01-0.03 on ARCADE; chosen on ARCADE train routes, see the README).
        cost_factor: planners pay this many times the length of a gap or extension (1: like a vessel).
        connect_px: when the source and target still lie on different mask pieces after the gap edges, join the
            two pieces by their cheapest minimal path if its off-mask part is at most this long (and its mean
            probability at least ``min_gap_prob``); 0: off.
        vesselness_weight: extensions and the pieces' link (not the gap edges) run on ``max(p, w * vesselness)``
            of the image (Sato ridges, :func:`vesselness_probability`), so that thin distal vessels the model gives
            almost no probability still guide them; computed only when a point is off the mask or the points lie on
            different pieces; 0: the model's probabilities alone. The reported mean probabilities are the model's.
        same_piece_detour: also bridge a skeleton endpoint to its *own* mask piece where the piece joins the two sides
            only far round (a break in a vessel whose far side still hangs on the tree through an overlap with another
            vessel): a pixel of the endpoint's piece is a target when the way to it inside the closed mask is longer
            than this many times the straight distance + 20 px (or leaves the search window); such a bridge is kept
            when it leaves the endpoint's lumen within 8 px, heads within 60 degrees of the vessel's own direction
            and its off-mask pixels carry a mean probability of at least ``same_piece_min_prob``; 0: off (bridges
            only join pieces).
        same_piece_min_prob: least mean vessel probability over a same-piece bridge's off-mask pixels.
        paint_radius: half-width (px) of the painted path.
        step_cost: cost added to every pixel step, so that among equally likely paths the shorter wins.
        prob_floor: probabilities are clipped here before the log.
    """

    enabled: bool = True
    extend_points: bool = True
    extend_near_px: float = 3.0
    given_masks: bool = False
    max_gap_px: float = 60.0
    min_gap_prob: float = 0.01
    reach_px: float = 150.0
    min_point_prob: float = 0.01
    cost_factor: float = 3.0
    connect_px: float = 150.0
    vesselness_weight: float = 1.5
    same_piece_detour: float = 0.0
    same_piece_min_prob: float = 0.1
    paint_radius: int = 1
    step_cost: float = 0.05
    prob_floor: float = 1e-4

    @classmethod
    def from_dict(cls, values: dict | None) -> GapSettings:
        """From a config mapping; unknown keys raise ValueError naming the valid ones."""
        values = dict(values or {})
        known = set(cls.__dataclass_fields__)
        bad = sorted(set(values) - known)
        if bad:
            raise ValueError(f"unknown gaps option(s) {', '.join(bad)}; valid: {', '.join(sorted(known))}")
        return cls(**values)


@dataclass
class BridgePath:
    """One accepted minimal path.

    Attributes:
        kind: GAP, SOURCE_EXTENSION or TARGET_EXTENSION.
        path_rc: (K, 2) int pixels of the whole minimal path (model grid), start first.
        off_mask: (K,) bool, the pixels that lie off the (closed) mask.
        mean_prob: mean vessel probability over the off-mask pixels.
        length_px: arc length of the off-mask part (px).
    """

    kind: int
    path_rc: np.ndarray
    off_mask: np.ndarray
    mean_prob: float
    length_px: float


class NoVesselPath(Exception):
    """No plausible vessel path from a point within reach; ``distance_px`` to the nearest mask pixel."""

    def __init__(self, distance_px: float, reason: str) -> None:
        super().__init__(reason)
        self.distance_px, self.reason = float(distance_px), reason


def pixel_cost(probs: np.ndarray, settings: GapSettings) -> np.ndarray:
    """(H, W) cost of entering each pixel: ``-log max(p, floor) + step_cost``."""
    return -np.log(np.clip(probs, settings.prob_floor, 1.0)) + settings.step_cost


def sato_dark(image: np.ndarray, sigmas=(1.0, 2.0, 3.0)) -> np.ndarray:
    """Sato tubeness of dark 2D ridges, as ``skimage.filters.sato(image, sigmas, black_ridges=True,
    mode="reflect")`` computes it (``tests/test_gaps.py`` checks the two agree), in about 40 % of its time: the
    same Gaussian-derivative Hessian (two first-order passes at sigma / sqrt 2) with the kernels cut at 8 sigma
    (skimage cuts at 100 sigma for sigma <= 1, where the tail is zero in float32), and the larger eigenvalue of
    the 2 x 2 Hessian in closed form; the maximum over ``sigmas`` of sigma^2 * max(eigenvalue, 0)."""
    img = np.asarray(image, dtype=np.float32)
    out = np.zeros_like(img)
    for sigma in sigmas:
        s = sigma / np.sqrt(2.0)
        gr, gc = (ndimage.gaussian_filter(img, s, order=o, mode="reflect", truncate=8.0) for o in ((1, 0), (0, 1)))
        hrr, hrc, hcc = (
            ndimage.gaussian_filter(x, s, order=o, mode="reflect", truncate=8.0)
            for x, o in ((gr, (1, 0)), (gr, (0, 1)), (gc, (0, 1)))
        )
        larger = (hrr + hcc) / 2 + np.sqrt(((hrr - hcc) / 2) ** 2 + hrc**2)
        out = np.maximum(out, sigma**2 * np.maximum(larger, 0))
    return out


def vesselness_probability(image: np.ndarray, mask: np.ndarray, sigmas=(1.0, 2.0, 3.0)) -> np.ndarray:
    """A probability stand-in where the model has none: Sato vesselness of the dark vessels (:func:`sato_dark`),
    scaled so that its 90th percentile inside the mask is 1, clipped to [0, 1]; mask pixels are 1."""
    v = sato_dark(image, sigmas)
    ref = float(np.percentile(v[mask], 90)) if mask.any() else float(v.max())
    p = np.clip(v / max(ref, 1e-6), 0.0, 1.0)
    p[mask] = 1.0
    return p.astype(np.float32)


def _arc(path: np.ndarray, keep: np.ndarray) -> float:
    """Arc length (px) of the steps of ``path`` that touch a pixel with ``keep``."""
    if len(path) < 2:
        return float(keep.sum())
    step = np.linalg.norm(np.diff(path.astype(np.float64), axis=0), axis=1)
    return float(step[keep[1:] | keep[:-1]].sum())


def _window(rc, half: int, shape) -> tuple[slice, slice]:
    r, c = int(round(rc[0])), int(round(rc[1]))
    return (slice(max(0, r - half), min(shape[0], r + half + 1)), slice(max(0, c - half), min(shape[1], c + half + 1)))


def minimal_path(cost: np.ndarray, start_rc, targets: np.ndarray, window: tuple[slice, slice]):
    """Cheapest 8-connected path (``MCP_Geometric``) inside ``window`` from ``start_rc`` to any pixel of
    ``targets`` ((H, W) bool). Returns ((K, 2) int path in full-image pixels, its cost) or None."""
    from skimage.graph import MCP_Geometric

    r0, c0 = window[0].start, window[1].start
    local_t = np.argwhere(targets[window])
    if len(local_t) == 0:
        return None
    start = (int(round(start_rc[0])) - r0, int(round(start_rc[1])) - c0)
    mcp = MCP_Geometric(cost[window], fully_connected=True)
    costs, _ = mcp.find_costs([start], [tuple(t) for t in local_t], find_all_ends=False)
    end_costs = costs[local_t[:, 0], local_t[:, 1]]
    best = int(np.argmin(end_costs))
    if not np.isfinite(end_costs[best]):
        return None
    path = np.asarray(mcp.traceback(tuple(local_t[best])), dtype=np.int64) + (r0, c0)
    return path, float(end_costs[best])


def _bridge(cost, start_rc, targets, window, closed, probs, max_px: float, min_prob: float):
    """(BridgePath, cost) of the minimal path from ``start_rc`` to ``targets`` when it leaves the closed mask, for at
    most ``max_px`` and with a mean probability of at least ``min_prob`` there; else None."""
    found = minimal_path(cost, start_rc, targets, window)
    if found is None:
        return None
    path, total = found
    off = ~closed[path[:, 0], path[:, 1]]
    if not off.any():
        return None
    length = _arc(path, off)
    mean_p = float(probs[path[off, 0], path[off, 1]].mean())
    if length > max_px or mean_p < min_prob:
        return None
    return BridgePath(GAP, path, off, mean_p, length), total


def _find(parent: list[int], a: int) -> int:
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


def find_gap_bridges(
    mask: np.ndarray, probs: np.ndarray, settings: GapSettings, closing_radius: int = 1
) -> list[BridgePath]:
    """Gap edges of ``mask`` (H, W bool) on ``probs`` (H, W in [0, 1]): see the module docstring."""
    closed = close_mask(mask, closing_radius)
    skel = skeleton_of(closed)
    labels, n = ndimage.label(closed, structure=_EIGHT)
    if n < 2 and settings.same_piece_detour <= 0:
        return []
    neighbours = ndimage.convolve(skel.astype(np.uint8), _EIGHT.astype(np.uint8), mode="constant") - 1
    endpoints = np.argwhere(skel & (neighbours == 1))
    cost = pixel_cost(probs, settings)
    half = int(np.ceil(settings.max_gap_px)) + 2
    candidates = []
    for e in endpoints:
        own = labels[e[0], e[1]]
        win = _window(e, half, mask.shape)
        others = np.zeros_like(skel)
        others[win] = skel[win] & (labels[win] != own) & (labels[win] > 0)
        found = _bridge(cost, e, others, win, closed, probs, settings.max_gap_px, settings.min_gap_prob)
        if found is None:
            continue
        bridge, total = found
        end_label = labels[bridge.path_rc[-1, 0], bridge.path_rc[-1, 1]]
        candidates.append((total, int(own), int(end_label), bridge))
    parent = list(range(n + 1))
    accepted = []
    for _, a, b, bridge in sorted(candidates, key=lambda t: t[0]):
        ra, rb = _find(parent, a), _find(parent, b)
        if ra != rb:
            parent[ra] = rb
            accepted.append(bridge)
    if settings.same_piece_detour > 0:
        accepted += _same_piece_bridges(closed, skel, labels, endpoints, probs, cost, settings, half)
    return accepted


def _own_direction(skel: np.ndarray, e: np.ndarray, steps: int = 8) -> np.ndarray | None:
    """Unit (row, col) direction in which the skeleton leaves endpoint ``e`` outwards (from ``steps`` px back)."""
    prev, cur = None, (int(e[0]), int(e[1]))
    for _ in range(steps):
        r, c = cur
        nxt = [
            (r + dr, c + dc)
            for dr in (-1, 0, 1)
            for dc in (-1, 0, 1)
            if (dr or dc)
            and 0 <= r + dr < skel.shape[0]
            and 0 <= c + dc < skel.shape[1]
            and skel[r + dr, c + dc]
            and (r + dr, c + dc) != prev
        ]
        if len(nxt) != 1:
            break
        prev, cur = cur, nxt[0]
    v = np.asarray(e, np.float64) - np.asarray(cur, np.float64)
    norm = float(np.linalg.norm(v))
    return None if norm < 2 else v / norm


def _same_piece_bridges(closed, skel, labels, endpoints, probs, cost, settings: GapSettings, half: int):
    """``settings.same_piece_detour`` bridges (see GapSettings): at most one per endpoint."""
    from skimage.graph import MCP_Geometric

    out, taken = [], np.zeros(closed.shape, bool)
    inside = np.where(closed, 1.0, np.inf)
    for e in endpoints:
        own = labels[e[0], e[1]]
        win = _window(e, half, closed.shape)
        r0, c0 = win[0].start, win[1].start
        mcp = MCP_Geometric(inside[win], fully_connected=True)
        geo, _ = mcp.find_costs([(int(e[0]) - r0, int(e[1]) - c0)])
        rr, cc = np.mgrid[win[0], win[1]]
        straight = np.hypot(rr - e[0], cc - e[1])
        far = ~(geo <= settings.same_piece_detour * straight + 20.0)  # inf (outside the window's mask) counts as far
        # the path may leave the mask only near the endpoint (8 px of lumen) and must end on the far part of its piece
        targets = np.zeros_like(skel)
        targets[win] = closed[win] & (labels[win] == own) & far
        local = cost.copy()
        local[win] = np.where(closed[win] & ~far & (geo > 8.0), np.inf, cost[win])
        found = _bridge(local, e, targets, win, closed, probs, settings.max_gap_px, settings.same_piece_min_prob)
        if found is None:
            continue
        path, off = found[0].path_rc, found[0].off_mask
        direction = _own_direction(skel, e)
        far_end = path[np.flatnonzero(off)[-1]]  # the last off-mask pixel: where the bridge lands
        heading = np.asarray(far_end, np.float64) - np.asarray(e, np.float64)
        if direction is None or np.linalg.norm(heading) < 1 or heading @ direction < 0.5 * np.linalg.norm(heading):
            continue
        cells = path[off]
        if 2 * taken[cells[:, 0], cells[:, 1]].sum() >= len(cells):
            continue  # two endpoints facing each other across one break: one bridge
        near = np.zeros_like(taken)
        near[cells[:, 0], cells[:, 1]] = True
        taken |= ndimage.binary_dilation(near, iterations=2)
        out.append(found[0])
    return out


def extend_point(
    mask: np.ndarray, probs: np.ndarray, point_rc, kind: int, settings: GapSettings, closing_radius: int = 1
) -> BridgePath:
    """Minimal path from ``point_rc`` (off the mask) to the cheapest centreline pixel within ``reach_px``.

    Raises:
        NoVesselPath: no mask pixel within reach, or the best path is not plausible (mean probability of its
            off-mask part below ``min_point_prob``, or off-mask length beyond 2 x ``reach_px``).
    """
    closed = close_mask(mask, closing_radius)
    r, c = (int(np.clip(round(v), 0, s - 1)) for v, s in zip(point_rc, mask.shape))
    win = _window((r, c), int(np.ceil(settings.reach_px)) + 1, mask.shape)
    near = np.argwhere(closed[win])
    if len(near) == 0:
        far = ndimage.distance_transform_edt(~closed)[r, c] if closed.any() else float("inf")
        raise NoVesselPath(far, f"no vessel within the reach of {settings.reach_px:g} px")
    distance = float(np.min(np.linalg.norm(near + (win[0].start, win[1].start) - (r, c), axis=1)))
    if distance > settings.reach_px:
        raise NoVesselPath(distance, f"beyond the reach of {settings.reach_px:g} px")
    skel = skeleton_of(closed)
    targets = np.zeros_like(skel)
    targets[win] = skel[win]
    found = minimal_path(pixel_cost(probs, settings), (r, c), targets, win)
    if found is None:
        raise NoVesselPath(distance, f"no centreline reachable within {settings.reach_px:g} px")
    path = found[0][::-1]  # vessel end first, the point last
    off = ~closed[path[:, 0], path[:, 1]]
    if not off.any():
        off[-1] = True
    mean_p = float(probs[path[off, 0], path[off, 1]].mean())
    length = _arc(path, off)
    if mean_p < settings.min_point_prob or length > 2 * settings.reach_px:
        raise NoVesselPath(
            distance,
            f"no plausible vessel path within the reach of {settings.reach_px:g} px "
            f"(mean vessel probability {mean_p:.3f} along the best one, "
            f"min_point_prob {settings.min_point_prob:g})",
        )
    return BridgePath(kind, path, off, mean_p, length)


def _nearest_label(labels: np.ndarray, point_rc) -> int:
    """Label of the labelled pixel nearest to ``point_rc`` (0 when there is none)."""
    if not (labels > 0).any():
        return 0
    r, c = (int(np.clip(round(v), 0, s - 1)) for v, s in zip(point_rc, labels.shape))
    if labels[r, c] > 0:
        return int(labels[r, c])
    _, (ir, ic) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
    return int(labels[ir[r, c], ic[r, c]])


def on_different_pieces(mask: np.ndarray, a_rc, b_rc, closing_radius: int = 1) -> bool:
    """Whether the (closed) mask pieces nearest to ``a_rc`` and ``b_rc`` differ."""
    labels, _ = ndimage.label(close_mask(mask, closing_radius), structure=_EIGHT)
    a, b = _nearest_label(labels, a_rc), _nearest_label(labels, b_rc)
    return a != b and a > 0 and b > 0


def connect_points(
    mask: np.ndarray, probs: np.ndarray, source_rc, target_rc, settings: GapSettings, closing_radius: int = 1
) -> BridgePath | None:
    """A gap edge joining the mask piece of ``source_rc`` to that of ``target_rc`` when they differ: the cheapest
    minimal path between the two pieces' centrelines (through other pieces where that is cheaper). None when
    both lie on one piece, or when the best path is not plausible (off-mask part longer than ``connect_px``
    or its mean probability below ``min_gap_prob``)."""
    from skimage.graph import MCP_Geometric

    if settings.connect_px <= 0:
        return None
    closed = close_mask(mask, closing_radius)
    labels, _ = ndimage.label(closed, structure=_EIGHT)
    a, b = _nearest_label(labels, source_rc), _nearest_label(labels, target_rc)
    if a == 0 or b == 0 or a == b:
        return None
    skel = skeleton_of(closed)
    starts, ends = np.argwhere(skel & (labels == a)), np.argwhere(skel & (labels == b))
    if len(starts) == 0 or len(ends) == 0:
        return None
    mcp = MCP_Geometric(pixel_cost(probs, settings), fully_connected=True)
    costs, _ = mcp.find_costs([tuple(p) for p in starts], [tuple(p) for p in ends], find_all_ends=False)
    end_costs = costs[ends[:, 0], ends[:, 1]]
    best = int(np.argmin(end_costs))
    if not np.isfinite(end_costs[best]):
        return None
    path = np.asarray(mcp.traceback(tuple(ends[best])), dtype=np.int64)
    off = ~closed[path[:, 0], path[:, 1]]
    if not off.any():
        return None
    length = _arc(path, off)
    mean_p = float(probs[path[off, 0], path[off, 1]].mean())
    if length > settings.connect_px or mean_p < settings.min_gap_prob:
        return None
    return BridgePath(GAP, path, off, mean_p, length)


def paint(mask: np.ndarray, bridges: list[BridgePath], radius: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(mask with the bridges' off-mask pixels painted at ``radius``, (H, W) uint8 kind map of the painted
    pixels that were not vessel before)."""
    kind = np.zeros(mask.shape, dtype=np.uint8)
    for b in bridges:
        layer = np.zeros(mask.shape, dtype=bool)
        pts = b.path_rc[b.off_mask | np.r_[b.off_mask[1:], False] | np.r_[False, b.off_mask[:-1]]]
        layer[pts[:, 0], pts[:, 1]] = True
        if radius > 0:
            layer = ndimage.binary_dilation(layer, structure=_EIGHT, iterations=radius)
        kind[layer & ~mask & (kind == 0)] = b.kind
    return mask | (kind > 0), kind


def annotate_edges(graph, kind_map: np.ndarray, probs: np.ndarray) -> None:
    """Set ``graph.edge_attrs`` ``gap_kind`` (majority painted kind of the edge's pixels, 0 none),
    ``gap_length`` (painted pixels' share of the edge length, graph units) and ``gap_prob`` (their mean
    vessel probability; 1 for plain edges)."""
    e = graph.num_edges
    kinds, lengths, prob = np.zeros(e, dtype=np.int64), np.zeros(e), np.ones(e)
    for i, path in enumerate(graph.edge_paths):
        k = kind_map[path[:, 0], path[:, 1]]
        hit = k > 0
        if not hit.any():
            continue
        kinds[i] = int(np.bincount(k[hit]).argmax())
        lengths[i] = graph.edge_features["length"][i] * hit.mean()
        prob[i] = float(probs[path[hit, 0], path[hit, 1]].mean())
    graph.edge_attrs.update(gap_kind=kinds, gap_length=lengths, gap_prob=prob)


def route_off_mask_parts(pixel_path: np.ndarray, kind_map: np.ndarray, probs: np.ndarray) -> list[dict]:
    """The stretches of a route (``pixel_path`` (K, 2) model-grid pixels) over painted pixels: one dict per
    stretch with ``kind`` (name), ``start``/``end`` indices into the path, ``mean_prob`` and ``length_px``."""
    if len(pixel_path) == 0:
        return []
    k = kind_map[pixel_path[:, 0], pixel_path[:, 1]]
    parts, i = [], 0
    while i < len(k):
        if k[i] == 0:
            i += 1
            continue
        j = i
        while j + 1 < len(k) and k[j + 1] > 0:
            j += 1
        seg = pixel_path[i : j + 1]
        kinds = k[i : j + 1]
        parts.append(
            dict(
                kind=KIND_NAMES[int(np.bincount(kinds).argmax())],
                start=i,
                end=j,
                mean_prob=float(probs[seg[:, 0], seg[:, 1]].mean()),
                length_px=float(np.linalg.norm(np.diff(seg.astype(np.float64), axis=0), axis=1).sum()),
            )
        )
        i = j + 1
    return parts
