"""Supervision for a vessel graph from what is really known: the phantom's 3D truth or ARCADE's SYNTAX segments.

Node types: 0 endpoint, 1 bifurcation, 2 crossing, 3 other (a junction that is neither, e.g. where the
mask merges a vessel with clutter, and loop anchors). A transition (group, edge_a, edge_b) is 1 when a
route may pass from edge_a to edge_b there: one vessel (or segment) continues, or the two are parent and
child at a true bifurcation; 0 when the pair switches vessels (a projection crossing, or two siblings).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from angionav.data.phantom.types import PhantomSample
from angionav.graph.build import transition_pairs
from angionav.graph.features import radius_at
from angionav.graph.skeleton import path_lengths_px
from angionav.graph.types import ENDPOINT, JUNCTION, VesselGraph

ENDPOINT_TYPE, BIFURCATION_TYPE, CROSSING_TYPE, OTHER_TYPE = 0, 1, 2, 3
_END_TRIM = 3  # pixels at each end of an edge that sit inside the junction's blob, ignored for the vote


@dataclass
class GraphLabels:
    """Labels aligned with a VesselGraph.

    Attributes:
        edge_vessel: (E,) int vessel id (phantom) or YOLO segment class (ARCADE) covering most pixels, -1 none.
        edge_valid: (E,) int {0, 1}: 1 if the edge lies on a real vessel, 0 for a spurious piece.
        edge_is_bridge: (E,) bool: a junction-to-junction edge shared by two vessels, as the bridge of an
            oblique crossing (valid, but of no single vessel; a route may continue on either vessel).
        node_type: (N,) int, see module docstring.
        transitions: (T, 3) int rows (group, edge_a, edge_b) as ``transition_pairs``.
        transition_label: (T,) int {0, 1}.
    """

    edge_vessel: np.ndarray
    edge_valid: np.ndarray
    edge_is_bridge: np.ndarray
    node_type: np.ndarray
    transitions: np.ndarray
    transition_label: np.ndarray


def _vote_pixels(path: np.ndarray) -> np.ndarray:
    """The pixels of an edge that vote for its vessel: all but the ends when the edge is long enough."""
    return path[_END_TRIM:-_END_TRIM] if len(path) > 4 * _END_TRIM else path


def _edge_cover(graph: VesselGraph, pixel_cover) -> tuple[np.ndarray, np.ndarray]:
    """Per edge: (V,) fraction of its voting pixels covered by each vessel, and fraction covered by any.

    ``pixel_cover(rc)`` maps (K, 2) pixels to a (K, V) bool coverage matrix.
    """
    frac, any_frac = [], []
    for path in graph.edge_paths:
        cover = pixel_cover(_vote_pixels(path))
        frac.append(cover.mean(0))
        any_frac.append(cover.any(1).mean())
    return np.asarray(frac).reshape(graph.num_edges, -1), np.asarray(any_frac, dtype=float)


def _majority(frac: np.ndarray) -> np.ndarray:
    """(E,) index of the best-covering vessel, -1 where nothing covers the edge."""
    if frac.shape[1] == 0:
        return np.full(len(frac), -1)
    best = frac.argmax(1)
    return np.where(frac.max(1) > 0, best, -1)


def _group_pixels(graph: VesselGraph, g: int) -> np.ndarray:
    """(K, 2) node pixels and bridge pixels of group ``g``."""
    grp = graph.groups[g]
    parts = [graph.node_rc[grp.nodes]] + [graph.edge_paths[e] for e in grp.internal_edges]
    return np.concatenate(parts).astype(float)


def _group_radius_px(graph: VesselGraph, g: int) -> float:
    """Largest vessel radius in pixels at the group's nodes (distance transform of the graph's mask)."""
    return float(radius_at(graph.mask, graph.node_rc[graph.groups[g].nodes]).max())


def _node_types_from_groups(graph: VesselGraph, group_type: np.ndarray) -> np.ndarray:
    node_type = np.full(graph.num_nodes, OTHER_TYPE)
    node_type[graph.node_kind == ENDPOINT] = ENDPOINT_TYPE
    for g, grp in enumerate(graph.groups):
        node_type[grp.nodes] = group_type[g]
    return node_type


def label_phantom(graph: VesselGraph, sample: PhantomSample, tol_px: float = 3.0) -> GraphLabels:
    """Labels from the phantom's ground truth.

    A pixel belongs to every vessel whose projected centreline passes within that vessel's projected
    radius + ``tol_px`` (cKDTree over all vessels' ``points_rc``; the sample's ``vessel_id`` map adds the
    front vessel). A group is a crossing or a bifurcation when a true one lies within ``tol_px`` + the
    local vessel radius of its node or bridge pixels and both its vessels are on the group's branches (the
    nearer wins); a group with neither is a bifurcation if its branches hold a parent and child, else
    other (tubes that touch in 3D, or one vessel's kink). A transition is 1 when some vessel covers at
    least half of both edges (so a crossing split into two groups by a long bridge, which both vessels
    share, stays correct on both sides), or the two edges' vessels are parent and child of a true
    bifurcation matched to the group.
    """
    vessels = sample.vessels
    n_v = len(vessels)
    pts = np.concatenate([v.points_rc for v in vessels]) if vessels else np.zeros((0, 2))
    owner = np.concatenate([np.full(len(v.points_rc), v.id) for v in vessels]) if vessels else np.zeros(0, int)
    reach = np.concatenate([v.radius_px for v in vessels]) + tol_px if vessels else np.zeros(0)
    tree = cKDTree(pts) if len(pts) else None
    max_reach = float(reach.max()) if len(reach) else 0.0
    id_map = sample.vessel_id

    def pixel_cover(rc: np.ndarray) -> np.ndarray:
        cover = np.zeros((len(rc), n_v), dtype=bool)
        if tree is None or len(rc) == 0:
            return cover
        k = min(16, len(pts))
        dist, idx = tree.query(rc.astype(float), k=k, distance_upper_bound=max_reach)
        dist, idx = dist.reshape(len(rc), k), idx.reshape(len(rc), k)
        hit = np.isfinite(dist)
        hit[hit] &= dist[hit] <= reach[idx[hit]]
        rows = np.nonzero(hit)[0]
        cover[rows, owner[idx[hit]]] = True
        front = id_map[rc[:, 0], rc[:, 1]]
        cover[np.flatnonzero(front >= 0), front[front >= 0]] = True
        return cover

    frac, any_frac = _edge_cover(graph, pixel_cover)
    edge_vessel = _majority(frac)
    edge_valid = (any_frac >= 0.5).astype(np.int64)
    # Vessels that each cover at least half an edge: two of them on one junction-to-junction edge make it
    # a bridge of a crossing, whether or not the bridge was short enough to join the junctions into a group.
    shared = frac >= 0.5 if n_v else np.zeros((graph.num_edges, 0), bool)
    shared[np.arange(graph.num_edges)[edge_vessel >= 0], edge_vessel[edge_vessel >= 0]] = True
    is_j = graph.node_kind == JUNCTION
    e = graph.edges
    joins = (e[:, 0] != e[:, 1]) & is_j[e[:, 0]] & is_j[e[:, 1]] if graph.num_edges else np.zeros(0, bool)
    edge_is_bridge = joins & (shared.sum(1) >= 2)

    parent = {v.id: v.parent for v in vessels}
    crossings = [(np.asarray(c.rc, float), {c.a, c.b}) for c in sample.crossings]
    bifs = [(np.asarray(x.rc, float), (x.parent, x.child)) for x in sample.bifurcations]
    transitions = transition_pairs(graph)
    group_type = np.full(len(graph.groups), OTHER_TYPE)
    group_bifs: list[set[tuple[int, int]]] = []
    for g, grp in enumerate(graph.groups):
        gp = cKDTree(_group_pixels(graph, g))
        tol = tol_px + _group_radius_px(graph, g)
        # Vessels present on the group's branches (a minority share counts: a branch may start in a blob).
        present = {int(v) for v in np.flatnonzero((frac[grp.external_edges] >= 0.3).any(0))} if n_v else set()
        present |= {int(v) for v in edge_vessel[grp.external_edges] if v >= 0}
        d_cross = [gp.query(rc)[0] for rc, pair in crossings if pair <= present]
        near_bifs = [(gp.query(rc)[0], pair) for rc, pair in bifs if set(pair) <= present]
        near_bifs = [(d, pair) for d, pair in near_bifs if d <= tol]
        group_bifs.append({pair for _, pair in near_bifs})
        best_cross = min(d_cross, default=np.inf)
        best_bif = min((d for d, _ in near_bifs), default=np.inf)
        if best_cross <= tol and best_cross <= best_bif:
            group_type[g] = CROSSING_TYPE
        elif best_bif <= tol:
            group_type[g] = BIFURCATION_TYPE
        else:  # no true event nearby: judge by the vessels on the branches
            ext = {int(v) for v in edge_vessel[grp.external_edges] if v >= 0}
            if any(parent.get(x) == y for x in ext for y in ext):
                group_type[g] = BIFURCATION_TYPE
    labels = np.zeros(len(transitions), dtype=np.int64)
    for t, (g, a, b) in enumerate(transitions):
        va, vb = int(edge_vessel[a]), int(edge_vessel[b])
        if va < 0 or vb < 0:
            continue
        continues = bool((shared[a] & shared[b]).any())  # through a bridge both vessels share
        labels[t] = int(continues or (va, vb) in group_bifs[g] or (vb, va) in group_bifs[g])
    return GraphLabels(
        edge_vessel, edge_valid, edge_is_bridge, _node_types_from_groups(graph, group_type), transitions, labels
    )


def label_arcade(
    graph: VesselGraph,
    segment_map: np.ndarray,
    names: tuple[str, ...] | list[str],
    parents: dict[str, tuple[str, ...]],
    bridge_max_length: float = 40.0,
) -> GraphLabels:
    """Labels from ARCADE's SYNTAX segment map ((H, W) int, -1 background, else class index into ``names``).

    Each edge takes the segment covering most of its pixels. Where polygons overlap the map keeps one
    segment, so a crossing's bridge shows only one of its two segments: a junction-to-junction edge (at most
    ``bridge_max_length`` px) also carries any segment unrelated to its own that reaches it from outside on
    both sides (branches of both its groups, or two branches of its own group). A transition is 1 when the
    two edges share a segment, or their segments are parent and child in the SYNTAX tree (``parents``: name
    -> possible parent names). A group is a crossing when two unrelated segments each pass through it (each
    on two of its branches), a bifurcation when its branches hold a parent and child, else other.
    """
    n_seg = len(names)

    def pixel_cover(rc: np.ndarray) -> np.ndarray:
        seg = segment_map[rc[:, 0], rc[:, 1]]
        cover = np.zeros((len(rc), n_seg), dtype=bool)
        ok = (seg >= 0) & (seg < n_seg)
        cover[np.flatnonzero(ok), seg[ok]] = True
        return cover

    frac, any_frac = _edge_cover(graph, pixel_cover)
    edge_vessel = _majority(frac)
    edge_valid = (any_frac >= 0.5).astype(np.int64)

    def related(a: int, b: int) -> bool:
        return a == b or names[a] in parents.get(names[b], ()) or names[b] in parents.get(names[a], ())

    sets = [{int(v)} if v >= 0 else set() for v in edge_vessel]
    group_of = graph.group_of_node()
    short = path_lengths_px(graph.edge_paths) <= bridge_max_length
    for e, (u, v) in enumerate(graph.edges):
        gu, gv = group_of.get(int(u)), group_of.get(int(v))
        if gu is None or gv is None or u == v or edge_vessel[e] < 0 or not short[e]:
            continue
        outside = [
            [int(edge_vessel[x]) for x in graph.groups[g].external_edges if x != e and edge_vessel[x] >= 0]
            for g in (gu, gv)
        ]
        if gu == gv:  # a bridge inside one group: segments on two of the group's branches
            passing = {x for x in outside[0] if outside[0].count(x) >= 2}
        else:  # a long bridge between two groups: segments on both sides
            passing = set(outside[0]) & set(outside[1])
        sets[e] |= {x for x in passing if not related(x, int(edge_vessel[e]))}
    bridge = np.array([len(x) >= 2 for x in sets], dtype=bool)
    group_type = np.full(len(graph.groups), OTHER_TYPE)
    for g, grp in enumerate(graph.groups):
        segs = [x for e in grp.external_edges for x in sets[e]]
        through = {x for x in segs if segs.count(x) >= 2}
        if any(not related(a, b) for a in through for b in through):
            group_type[g] = CROSSING_TYPE
        elif any(a != b and related(a, b) for a in segs for b in segs):
            group_type[g] = BIFURCATION_TYPE
    transitions = transition_pairs(graph)
    labels = np.array(
        [
            int(
                bool(sets[a] & sets[b])
                or (edge_vessel[a] >= 0 and edge_vessel[b] >= 0 and related(edge_vessel[a], edge_vessel[b]))
            )
            for _, a, b in transitions
        ],
        dtype=np.int64,
    )
    return GraphLabels(edge_vessel, edge_valid, bridge, _node_types_from_groups(graph, group_type), transitions, labels)


__all__ = [
    "GraphLabels",
    "label_phantom",
    "label_arcade",
    "ENDPOINT_TYPE",
    "BIFURCATION_TYPE",
    "CROSSING_TYPE",
    "OTHER_TYPE",
]
