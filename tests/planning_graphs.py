"""Hand-built vessel graphs with known answers, shared by the planner, case and metric tests."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_dilation
from skimage.draw import line

from angionav.graph.types import ENDPOINT, JUNCTION, JunctionGroup, VesselGraph


def polyline(points: list[tuple[int, int]]) -> np.ndarray:
    """(K, 2) 8-connected pixels through the given (row, col) waypoints, ends included."""
    out = [np.array([points[0]])]
    for (r0, c0), (r1, c1) in zip(points[:-1], points[1:]):
        rr, cc = line(r0, c0, r1, c1)
        out.append(np.stack([rr, cc], 1)[1:])
    return np.concatenate(out).astype(np.int64)


def make_graph(
    node_rc: list[tuple[int, int]],
    edges: list[tuple[int, int, list[tuple[int, int]]]],
    shape=(64, 64),
    groups: list[JunctionGroup] | None = None,
    diameters=None,
    mask_radius: int = 2,
) -> VesselGraph:
    """A VesselGraph from nodes and edges given as (u, v, interior waypoints); mask = dilated skeleton."""
    paths = [polyline([node_rc[u], *via, node_rc[v]]) for u, v, via in edges]
    skel = np.zeros(shape, dtype=bool)
    for p in paths:
        skel[p[:, 0], p[:, 1]] = True
    mask = binary_dilation(skel, iterations=mask_radius)
    deg = np.zeros(len(node_rc), dtype=int)
    for u, v, _ in edges:
        deg[u] += 1
        deg[v] += 1
    kind = np.where(deg >= 3, JUNCTION, ENDPOINT)
    lengths = np.array([np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in paths])
    diam = np.full(len(edges), 2.0 * mask_radius + 1) if diameters is None else np.asarray(diameters, float)
    return VesselGraph(
        shape=shape,
        spacing=(1.0, 1.0),
        node_rc=np.array(node_rc, dtype=np.int64),
        node_kind=kind,
        edges=np.array([(u, v) for u, v, _ in edges], dtype=np.int64),
        edge_paths=paths,
        edge_features=dict(length=lengths, diameter=diam, turning_angle=np.zeros(len(edges))),
        node_features={},
        groups=groups or [],
        skeleton=skel,
        mask=mask,
    )


# Nodes of the crossing graph: ostium, bifurcation B, crossing X, LAD end, LCX end.
OSTIUM, BIF, CROSS, LAD_END, LCX_END = range(5)
# Edges: ostium-B, LAD proximal (long), LCX proximal (short), LAD distal, LCX distal.
E_LM, E_LAD_P, E_LCX_P, E_LAD_D, E_LCX_D = range(5)


def crossing_graph() -> VesselGraph:
    """Two branches of one tree that cross at X (a degree-4 node).

    The LAD leaves B to the left and reaches X after 62.5 px; the LCX reaches X after 43 px. Beyond X each
    continues straight on. The true route ostium -> LAD end goes B -> LAD -> X -> LAD distal; the shortest path
    instead takes the LCX and switches vessel at X.
    """
    nodes = [(2, 32), (10, 32), (50, 32), (58, 42), (60, 28)]
    edges = [
        (OSTIUM, BIF, []),
        (BIF, CROSS, [(30, 8)]),
        (BIF, CROSS, [(30, 40)]),
        (CROSS, LAD_END, []),
        (CROSS, LCX_END, []),
    ]
    return make_graph(nodes, edges)
