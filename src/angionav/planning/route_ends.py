"""A route's ends joined to the user's points through the lumen.

A route leaves the centreline where the skeleton stops: at a vessel's tip cut off by thinning and spur pruning,
or beside a small hole, up to about 10 px short of the point the user gave. :func:`join_ends_in_lumen` carries each
end on to its point by the shortest 8-connected path inside the mask, so that the route reaches the point rather
than stopping short of it. Pixel units are the graph's grid (row, col).
"""

from __future__ import annotations

import numpy as np
from skimage.draw import line

from angionav.graph.gaps import minimal_path
from angionav.graph.types import VesselGraph
from angionav.planning.planners import PlannedRoute
from angionav.planning.smoothing import smooth_path

JOIN_MIN_PX = 1.5
"""A route's end farther than this (model-grid px) from its point is joined to it through the lumen."""
JOIN_OFF_MASK_PX = 3.0
"""The default reach (px) of the join off the mask: a point at most this far off it is joined through the lumen to
its nearest mask pixel and a straight step from there. ``Pipeline`` passes ``gaps.extend_near_px`` (image pixels,
default 3: a point farther off gets a point extension) converted to the model's grid instead."""


def lumen_path(
    mask: np.ndarray, start_rc: np.ndarray, point_rc, off_mask_px: float = JOIN_OFF_MASK_PX
) -> np.ndarray | None:
    """The shortest 8-connected path inside ``mask`` from the pixel ``start_rc`` to the pixel of ``point_rc``:
    (K, 2) int, start first (a point up to ``off_mask_px`` off the mask: to its nearest mask pixel, then
    straight on to it); None when the point lies farther off the mask, or the path would leave the lumen or
    run longer than twice the straight distance + 5 px (a detour round a bend is not the way to the point)."""
    shape = mask.shape
    point = np.clip(np.round(np.asarray(point_rc, dtype=np.float64)).astype(np.int64), 0, np.asarray(shape) - 1)
    start = np.asarray(start_rc, dtype=np.int64)
    p, step = point, None
    if not mask[p[0], p[1]]:  # a point just off the mask: join its nearest mask pixel, then step off to it
        reach = int(np.floor(off_mask_px))
        near = np.argwhere(mask[max(p[0] - reach, 0) : p[0] + reach + 1, max(p[1] - reach, 0) : p[1] + reach + 1])
        if not len(near):
            return None
        near += np.maximum(p - reach, 0)
        q = near[int(np.argmin(np.linalg.norm(near - p, axis=1)))]
        if np.linalg.norm(q - p) > off_mask_px:
            return None
        step = np.stack(line(int(q[0]), int(q[1]), int(p[0]), int(p[1])), 1)[1:]
        p = q
    straight = float(np.linalg.norm(point - start))
    if straight <= JOIN_MIN_PX:
        return None
    margin = int(straight) + 6
    lo, hi = np.maximum(np.minimum(p, start) - margin, 0), np.minimum(np.maximum(p, start) + margin + 1, shape)
    outside = 1e6
    cost = np.where(mask[lo[0] : hi[0], lo[1] : hi[1]], 1.0, outside)  # the window only
    goal = np.zeros(cost.shape, dtype=bool)
    goal[p[0] - lo[0], p[1] - lo[1]] = True
    found = minimal_path(cost, start - lo, goal, (slice(0, cost.shape[0]), slice(0, cost.shape[1])))
    if found is None or found[1] >= outside or found[1] > 2.0 * straight + 5.0:
        return None
    path = found[0] + lo
    return path if step is None or not len(step) else np.concatenate([path, step])


def join_ends_in_lumen(
    route: PlannedRoute,
    graph: VesselGraph,
    source_rc,
    target_rc,
    sigma_px: float,
    off_mask_px: float = JOIN_OFF_MASK_PX,
) -> None:
    """Extend ``route`` (in place) from where it leaves the centreline to the source and the target, through the
    lumen, when they lie on the mask (or at most ``off_mask_px`` model-grid pixels off it) but away from its
    skeleton (a vessel's tip lost to spur pruning, a point beside a small hole): the route then reaches the points
    the user gave rather than stopping short of them."""
    path = np.asarray(route.pixel_path, dtype=np.int64).reshape(-1, 2)
    if len(path) == 0 or graph.mask is None:
        return
    head = lumen_path(graph.mask, path[0], source_rc, off_mask_px)
    tail = lumen_path(graph.mask, path[-1], target_rc, off_mask_px)
    if head is None and tail is None:
        return
    parts = ([head[::-1][:-1]] if head is not None else []) + [path] + ([tail[1:]] if tail is not None else [])
    route.pixel_path = np.concatenate(parts)
    metric = np.asarray(graph.spacing, dtype=np.float64)
    route.length = float(np.linalg.norm(np.diff(route.pixel_path, axis=0) * metric, axis=1).sum())
    smoothed = not route.planner.startswith("pixel-cost")  # the ceilings' and random walk's routes stay unsmoothed
    route.smoothed_path = smooth_path(route.pixel_path, graph.mask, sigma_px) if smoothed else route.pixel_path * 1.0
