"""Route maps: a U-Net reads the angiogram, the vessel mask and the two points, and marks the route between them.

The graph planners decide junction by junction from local evidence; a route map is decided from the whole image
at once, and it is trained on the very thing Table III judges, so it needs no notion of a "continuation".

Input, (4, S, S) at S = ``size`` (256 by default; the image and mask area-resized): the image, the mask, and the
geodesic distance from the source and from the target (minimal paths of cost 1 per pixel inside the mask and
:data:`OUTSIDE_COST` outside, in units of S, clipped at 2 and halved into [0, 1]), every channel quantised to
1/255 as the training cache stores it. Output: per pixel, the probability that it lies in the route's *cover*:
the mask pixels within r + ``COVER_MARGIN_PX`` of the true route's centreline (r: its local radius), the band
topological path success accepts (``evaluation.route_metrics``).

The planner ``route_map`` (``planning.planners``) pays 1 - p + :data:`ON_ROUTE_COST` per skeleton pixel (the
expected number of off-route pixels) and takes the cheapest route over (node, incoming edge) states: the search
of the graph's ceiling, with learned pixel costs in place of the truth's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from skimage.graph import MCP_Geometric

from angionav.symmetry import symmetric_mean

OUTSIDE_COST = 20.0
"""Cost per pixel outside the mask of the geodesic distance channels (a gap in the mask is crossed, at a price)."""
DISTANCE_CLIP = 2.0
"""Geodesic distances (in units of the input side) are clipped here, then divided by it."""
ON_ROUTE_COST = 1e-3
"""What a pixel the model is sure of still costs (ties go to the shorter route), as the ceiling's on-route cost."""
ROUTE_SIZE = 256
COVER_MARGIN_PX = 4.0
"""The cover's margin beyond the radius: ``evaluation.route_metrics.COVER_MARGIN_PX`` (a test keeps them equal)."""


def _quantise(x: np.ndarray) -> np.ndarray:
    return np.round(np.clip(x, 0.0, 1.0) * 255.0) / 255.0


def geodesic_distance(mask: np.ndarray, start_rc, outside_cost: float = OUTSIDE_COST) -> np.ndarray:
    """(H, W) minimal-path length from ``start_rc`` (row, col; clipped into the grid) with cost 1 per pixel where
    ``mask`` >= 0.5 and ``outside_cost`` elsewhere (``skimage.graph.MCP_Geometric``)."""
    mask = np.asarray(mask, dtype=np.float64)
    h, w = mask.shape
    r = int(np.clip(round(float(start_rc[0])), 0, h - 1))
    c = int(np.clip(round(float(start_rc[1])), 0, w - 1))
    costs, _ = MCP_Geometric(np.where(mask >= 0.5, 1.0, float(outside_cost))).find_costs([(r, c)])
    return costs


def route_inputs(image: np.ndarray, mask: np.ndarray, source_rc, target_rc, size: int = ROUTE_SIZE) -> np.ndarray:
    """(4, size, size) float32 network input of one query (module docstring); points are (row, col) on ``image``'s
    grid."""
    image = np.asarray(image, dtype=np.float32)
    if image.ndim != 2 or np.shape(mask) != image.shape:
        raise ValueError(f"route_inputs needs an (H, W) image and a mask of the same shape, got {image.shape}")
    f = np.array([size / image.shape[0], size / image.shape[1]])
    img = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)
    msk = cv2.resize(np.asarray(mask, dtype=np.float32), (size, size), interpolation=cv2.INTER_AREA)
    dist = [
        np.minimum(geodesic_distance(msk, np.asarray(p, dtype=float) * f) / size, DISTANCE_CLIP) / DISTANCE_CLIP
        for p in (source_rc, target_rc)
    ]
    return _quantise(np.stack([img, msk, *dist])).astype(np.float32)


def route_cover(sample, route) -> np.ndarray:
    """(H, W) float32 training target of a phantom route: 1 on the mask pixels within r + COVER_MARGIN_PX of the
    true route's centreline (densified every pixel, vertices kept; r its local radius), else 0: the band in which
    topological path success accepts a route (the cover of ``evaluation.route_metrics.truth_from_phantom``)."""
    from scipy.spatial import cKDTree

    from angionav.planning.metrics import densify
    from angionav.planning.phantom_truth import route_radius

    path = np.asarray(route.path_rc, dtype=np.float64).reshape(-1, 2)
    radius = route_radius(sample, route)
    dense = densify(path, 1.0) if len(path) > 1 else path

    def arc(p):
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])

    dense_r = np.interp(arc(dense), arc(path), radius) if len(path) > 1 else np.full(len(dense), radius[0])
    rr, cc = np.nonzero(sample.mask)
    cover = np.zeros(sample.mask.shape, np.float32)
    if len(rr):
        d, j = cKDTree(dense).query(np.stack([rr, cc], 1).astype(np.float64))
        cover[rr, cc] = d <= dense_r[j] + COVER_MARGIN_PX
    return cover


def phantom_route_samples(
    seed: int, size: int = ROUTE_SIZE, config: dict | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every true route of one phantom: inputs (R, 4, size, size) and covers (R, size, size) as uint8 (x 255),
    and (R,) whether the route passes an apparent crossing."""
    from angionav.data.phantom.generate import generate_phantom

    s = generate_phantom(int(seed), config)
    xs, ys, crossing = [], [], []
    for route in s.routes:
        x = route_inputs(s.image, s.mask, route.path_rc[0], route.path_rc[-1], size)
        y = cv2.resize(route_cover(s, route), (size, size), interpolation=cv2.INTER_AREA)
        xs.append(np.round(x * 255).astype(np.uint8))
        ys.append(np.round(np.clip(y, 0, 1) * 255).astype(np.uint8))
        crossing.append(bool(route.crossings))
    return (
        np.asarray(xs, dtype=np.uint8).reshape(-1, 4, size, size),
        np.asarray(ys, dtype=np.uint8).reshape(-1, size, size),
        np.asarray(crossing, dtype=bool),
    )


def route_pixel_costs(edge_paths: list[np.ndarray], prob: np.ndarray) -> list[np.ndarray]:
    """Per edge, (K,) cost 1 - p + ON_ROUTE_COST of each skeleton pixel under a route probability map ``prob``
    (on the graph's grid)."""
    prob = np.asarray(prob, dtype=np.float64)
    return [1.0 - prob[p[:, 0], p[:, 1]] + ON_ROUTE_COST for p in (np.asarray(e, dtype=np.int64) for e in edge_paths)]


@dataclass
class RouteMapper:
    """A trained route-map network and its input size. ``prob(image, mask, source_rc, target_rc)`` -> (H, W)."""

    net: torch.nn.Module
    size: int = ROUTE_SIZE
    run_id: str = ""
    config_hash: str = ""
    tta: bool = False

    @classmethod
    def from_run(cls, path: str | Path, device: str = "cpu") -> RouteMapper:
        """From a ``task=route_map`` run folder, checkpoint, or a model folder ``python -m angionav.runs export`` wrote."""
        from angionav.runs import open_run

        run = open_run(path, kind="route_map", role="route_run")
        net = run.network(device)
        net.eval()
        return cls(net, int(run.config.data.get("size", ROUTE_SIZE)), run.id, run.config_hash)

    @torch.no_grad()
    def prob(self, image: np.ndarray, mask: np.ndarray, source_rc, target_rc) -> np.ndarray:
        """(H, W) float32 probability that each pixel of ``image``'s grid lies on the route's cover; with
        ``tta`` the mean over the eight symmetries of the square (the network's training augmentation)."""
        x = torch.from_numpy(route_inputs(image, mask, source_rc, target_rc, self.size))[None]
        x = x.to(next(self.net.parameters()).device)
        p = symmetric_mean(lambda y: torch.sigmoid(self.net(y)), x, "dihedral" if self.tta else "none")
        p = p.float().cpu().numpy()[0, 0]
        h, w = np.shape(image)
        return cv2.resize(p, (w, h), interpolation=cv2.INTER_LINEAR)


__all__ = [
    "DISTANCE_CLIP",
    "ON_ROUTE_COST",
    "OUTSIDE_COST",
    "COVER_MARGIN_PX",
    "ROUTE_SIZE",
    "RouteMapper",
    "geodesic_distance",
    "phantom_route_samples",
    "route_cover",
    "route_inputs",
    "route_pixel_costs",
]
