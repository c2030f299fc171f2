"""Crossing-aware junction clusters: pair the arms of a cluster into through-paths.

A projection crossing skeletonises as one degree-4 node, as two degree-3 junctions joined by a short bridge,
or, for shallow crossings and side-by-side overlaps, by a bridge of 30-80 px (a merged band that both vessels
share). ``crossing_clusters`` starts from the graph's junction groups (bridges <= ``cluster_max_length``) and

1. merges two groups joined by one bridge of at most ``max_bridge_px`` when each has exactly two other arms and
   the four arms pair into two through-paths across the bridge (each pair: one arm at each end);
2. pairs the arms of every group with four arms by a maximum-weight matching (``networkx.max_weight_matching``)
   on direction continuity (weight pi - turn, turn = angle between the direction of travel arriving along one
   arm and leaving along the other) and width continuity (- ``width_weight`` * |log(w_a / w_b)|), allowing only
   pairs that turn at most ``straight_deg``;
3. calls a group a crossing when the matching is perfect (two through-paths); a bridge longer than
   ``band_min_length`` x the widest arm is merged only when it is ``band_width_ratio`` x wider than that arm
   (two lumens side by side; a vessel between two of its own bifurcations is no wider than where it comes from).

The result keeps the graph's edges: a merged band's bridge becomes an internal edge of one cluster, which both
through-paths traverse (the edge two vessels share), and a planner that searches over (node, incoming edge)
states (``planning.search.transition_search``) can pass the same cluster twice (a self-crossing vessel).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import networkx as nx
import numpy as np

from angionav.graph.features import branch_direction
from angionav.graph.skeleton import path_lengths_px
from angionav.graph.types import JunctionGroup, VesselGraph


@dataclass
class CrossingClusters:
    """Crossing-aware junction clusters of a graph.

    Attributes:
        groups: the junction clusters (every junction node in exactly one).
        partner: cluster index -> {arm edge: its through-path partner} for the clusters called crossings.
        merged: cluster indices formed by merging two groups across a long bridge (a band).
    """

    groups: list[JunctionGroup]
    partner: dict[int, dict[int, int]] = field(default_factory=dict)
    merged: set[int] = field(default_factory=set)

    def is_crossing(self, group: int) -> bool:
        return group in self.partner


def travel_turn(dir_in: np.ndarray, dir_out: np.ndarray) -> float:
    """Turn (rad, 0 = straight on) arriving along an arm that leaves its node in direction ``dir_in`` and
    leaving along one that leaves its node in direction ``dir_out``."""
    return float(np.arccos(np.clip(np.dot(-np.asarray(dir_in), np.asarray(dir_out)), -1.0, 1.0)))


def pair_arms(
    dirs: dict[int, np.ndarray],
    widths: dict[int, float],
    straight_deg: float = 45.0,
    width_weight: float = 0.5,
    allowed: set[frozenset[int]] | None = None,
) -> dict[int, int] | None:
    """The through-path pairing of a cluster's arms, or None when they do not pair up completely.

    Args:
        dirs: arm -> (2,) unit direction in which the arm leaves the cluster (at its own node).
        widths: arm -> width (any unit). straight_deg: the largest turn a through-path may make.
        width_weight: weight of |log width ratio| against the turn (rad).
        allowed: only these arm pairs may pair (default: all).
    Returns:
        {arm: partner} covering every arm (both directions), or None.
    """
    arms = list(dirs)
    if len(arms) < 2 or len(arms) % 2:
        return None
    g = nx.Graph()
    limit = np.deg2rad(straight_deg)
    for i, a in enumerate(arms):
        for b in arms[i + 1 :]:
            if allowed is not None and frozenset((a, b)) not in allowed:
                continue
            turn = travel_turn(dirs[a], dirs[b])
            if turn > limit:
                continue
            wa, wb = max(widths.get(a, 1.0), 1e-6), max(widths.get(b, 1.0), 1e-6)
            g.add_edge(a, b, weight=np.pi - turn - width_weight * abs(np.log(wa / wb)) + 10.0)
    match = nx.max_weight_matching(g, maxcardinality=True)
    if 2 * len(match) != len(arms):
        return None
    out = {}
    for a, b in match:
        out[a], out[b] = b, a
    return out


def _attach(graph: VesselGraph, grp: JunctionGroup, edge: int) -> int:
    u, v = (int(x) for x in graph.edges[edge])
    return u if u in grp.nodes else v


def _arm_geometry(graph: VesselGraph, grp: JunctionGroup, arms: list[int]) -> tuple[dict, dict]:
    dirs = {e: branch_direction(graph, e, _attach(graph, grp, e)) for e in arms}
    diam = graph.edge_features.get("diameter")
    widths = {e: float(diam[e]) if diam is not None else 1.0 for e in arms}
    return dirs, widths


def crossing_clusters(
    graph: VesselGraph,
    max_bridge_px: float = 80.0,
    straight_deg: float = 45.0,
    width_weight: float = 0.5,
    band_width_ratio: float = 1.15,
    band_min_length: float = 3.0,
) -> CrossingClusters:
    """Crossing-aware clusters of ``graph`` (see the module docstring)."""
    groups = [
        replace(g, nodes=list(g.nodes), internal_edges=list(g.internal_edges), external_edges=list(g.external_edges))
        for g in graph.groups
    ]
    node_group = {n: i for i, g in enumerate(groups) for n in g.nodes}
    lengths = path_lengths_px(graph.edge_paths) if graph.num_edges else np.zeros(0)
    diam = graph.edge_features.get("diameter")
    merged_into: dict[int, int] = {}
    merged: list[tuple[JunctionGroup, dict[int, int]]] = []
    for e, (u, v) in enumerate(graph.edges):
        gu, gv = node_group.get(int(u)), node_group.get(int(v))
        if gu is None or gv is None or gu == gv or u == v or lengths[e] > max_bridge_px:
            continue
        if gu in merged_into or gv in merged_into:
            continue
        a, b = groups[gu], groups[gv]
        arms_a = [x for x in a.external_edges if x != e]
        arms_b = [x for x in b.external_edges if x != e]
        if len(arms_a) != 2 or len(arms_b) != 2 or set(arms_a) & set(arms_b):
            continue
        arm_width = float(np.max(diam[arms_a + arms_b])) if diam is not None else 0.0
        arm_width_px = arm_width / float(np.mean(graph.spacing))  # diameters are in graph units (mm or px)
        if diam is not None and lengths[e] > band_min_length * arm_width_px and diam[e] < band_width_ratio * arm_width:
            continue  # a long bridge no wider than its arms: a vessel between two bifurcations, not a band
        dirs_a, w_a = _arm_geometry(graph, a, arms_a)
        dirs_b, w_b = _arm_geometry(graph, b, arms_b)
        allowed = {frozenset((x, y)) for x in arms_a for y in arms_b}
        pairing = pair_arms({**dirs_a, **dirs_b}, {**w_a, **w_b}, straight_deg, width_weight, allowed)
        if pairing is None:
            continue
        grp = JunctionGroup(
            nodes=sorted(a.nodes + b.nodes),
            internal_edges=sorted(a.internal_edges + b.internal_edges + [e]),
            external_edges=sorted(arms_a + arms_b),
        )
        merged_into[gu] = merged_into[gv] = len(merged)
        merged.append((grp, pairing))
    out_groups: list[JunctionGroup] = [g for i, g in enumerate(groups) if i not in merged_into]
    partner: dict[int, dict[int, int]] = {}
    for g, grp in enumerate(out_groups):
        arms = grp.external_edges
        if len(arms) == 4 and len(set(arms)) == 4:
            dirs, widths = _arm_geometry(graph, grp, arms)
            pairing = pair_arms(dirs, widths, straight_deg, width_weight)
            if pairing is not None:
                partner[g] = pairing
    merged_ids = set()
    for grp, pairing in merged:
        merged_ids.add(len(out_groups))
        partner[len(out_groups)] = pairing
        out_groups.append(grp)
    order = sorted(range(len(out_groups)), key=lambda i: min(out_groups[i].nodes))
    remap = {old: new for new, old in enumerate(order)}
    return CrossingClusters(
        groups=[out_groups[i] for i in order],
        partner={remap[g]: p for g, p in partner.items()},
        merged={remap[g] for g in merged_ids},
    )


def with_clusters(graph: VesselGraph, clusters: CrossingClusters) -> VesselGraph:
    """A shallow copy of ``graph`` whose junction groups are ``clusters.groups`` (edges, paths and features shared)."""
    return replace(graph, groups=clusters.groups)


__all__ = ["CrossingClusters", "crossing_clusters", "pair_arms", "travel_turn", "with_clusters"]
