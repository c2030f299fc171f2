"""Mask -> VesselGraph: the paper's graph construction plus the crossing evidence its features miss.

``build_vessel_graph`` is a pure function on the planning hot path: closing, skeletonisation, spur pruning,
key nodes, unique paths between them, the paper's edge and node features, junction groups and extras.
"""

from __future__ import annotations

import numpy as np

from angionav.graph.features import (
    edge_geometry,
    end_directions,
    grouped_angle_range,
    local_intensity,
    node_aggregates,
    radius_at,
)
from angionav.graph.prune import prune_spurs
from angionav.graph.skeleton import close_mask, path_lengths_px, skeleton_of, small_components, traced_mask
from angionav.graph.types import JUNCTION, JunctionGroup, VesselGraph

EDGE_FEATURE_NAMES = ("turning_angle", "length", "diameter", "mean_intensity", "chord_ratio", "is_bridge")
"""Columns of ``VesselGraph.edge_features`` in the order the dataset stacks them."""

NODE_FEATURE_NAMES = (
    "mean_turning_angle",
    "max_diameter",
    "mean_length",
    "degree",
    "intensity",
    "intensity_contrast",
    "in_cluster",
    "cluster_size",
    "cluster_bridge_length",
    "min_branch_angle",
    "max_branch_angle",
    "group_min_angle",
    "group_max_angle",
)
"""Columns of ``VesselGraph.node_features``; the first three are the paper's theta_i, d_i, l_i."""


def build_vessel_graph(
    mask: np.ndarray,
    spacing: tuple[float, float] = (1.0, 1.0),
    closing_radius: int = 1,
    min_spur_length: float = 10.0,
    cluster_max_length: float = 12.0,
    image: np.ndarray | None = None,
    closing_shape: str = "disk",
    skeleton_peel_px: float = 0.0,
) -> VesselGraph:
    """Vessel graph of a binary mask.

    Args:
        mask: (H, W) bool or {0, 1} vessel mask.
        spacing: (s_row, s_col) mm per pixel; (1, 1) gives lengths and diameters in pixels.
        closing_radius: radius in px of the closing element K (0: no closing).
        min_spur_length: L_min in px; shorter endpoint branches with degree-2 inner pixels are pruned.
        cluster_max_length: junctions joined by an edge at most this long (px) form one junction group.
        image: optional (H, W) float image in [0, 1] (vessels dark) for intensity features.
        closing_shape: "disk" or "square".
        skeleton_peel_px: trace the skeleton on the closing of the mask without its outer rim this wide (px)
            on wide vessels (``skeleton.traced_mask``): a thin vessel a pixel or two beside a wide one keeps a
            centreline of its own, and no piece of the mask is parted. The graph's lumen (``mask``, widths,
            route ends) stays the closing of the whole mask. 0: the skeleton of that closing (the paper's).
    Returns:
        VesselGraph with edge features ``EDGE_FEATURE_NAMES`` and node features ``NODE_FEATURE_NAMES``
        (intensity features are 0 when ``image`` is None), and ``pruned`` counting what pruning removed.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"mask must be (H, W), got shape {mask.shape}")
    if image is not None and image.shape != mask.shape:
        raise ValueError(f"image shape {image.shape} differs from mask shape {mask.shape}")
    spacing = (float(spacing[0]), float(spacing[1]))
    closed = close_mask(mask, closing_radius, closing_shape)
    traced = traced_mask(mask, closing_radius, closing_shape, skeleton_peel_px) if skeleton_peel_px > 0 else closed
    skel, raw, pruned = prune_spurs(skeleton_of(traced), min_spur_length)
    graph = VesselGraph(
        shape=(int(mask.shape[0]), int(mask.shape[1])),
        spacing=spacing,
        node_rc=raw.node_rc,
        node_kind=raw.node_kind,
        edges=raw.edges,
        edge_paths=raw.edge_paths,
        skeleton=skel,
        mask=closed,
        pruned=pruned,
    )
    pts = np.concatenate(raw.edge_paths) if raw.edge_paths else np.zeros((0, 2), dtype=np.int64)
    geo = edge_geometry(raw.edge_paths, spacing, radius_at(closed, pts, spacing), image)
    graph.groups = junction_groups(graph, cluster_max_length)
    bridge = np.zeros(graph.num_edges)
    for grp in graph.groups:
        bridge[grp.internal_edges] = 1.0
    geo["is_bridge"] = bridge
    graph.edge_features = {k: geo[k] for k in EDGE_FEATURE_NAMES}
    graph.node_features = _node_features(graph, image)
    # Every edge is segmented vessel until angionav.graph.gaps.annotate_edges flags gap edges and extensions.
    graph.edge_attrs = {
        "gap_kind": np.zeros(graph.num_edges, dtype=np.int64),
        "gap_length": np.zeros(graph.num_edges),
        "gap_prob": np.ones(graph.num_edges),
    }
    return graph


def _reach_px(path: np.ndarray, nodes_rc: np.ndarray) -> float:
    """How far (px) a pixel path gets from the nearest of the given nodes."""
    d = np.linalg.norm(np.asarray(path, float)[:, None, :] - np.asarray(nodes_rc, float)[None], axis=2)
    return float(d.min(axis=1).max())


def junction_groups(graph: VesselGraph, cluster_max_length: float) -> list[JunctionGroup]:
    """Group junction nodes joined by short edges (arc length <= ``cluster_max_length`` px).

    Every junction node is in exactly one group; internal edges join two different nodes of the group
    by at most ``cluster_max_length`` px (the bridges), external edges have one end in the group. A self-loop
    at a group node is external: a route can leave into the loop and come back, so it is a way through like
    any branch. So is an edge between two nodes of one group that gets farther than ``cluster_max_length``
    from every node of the group (a vessel that leaves the cluster and returns to it, e.g. two branches that meet
    again at their tips): it is not a bridge, and points on it can be snapped to and routed along. A longer
    edge that stays close (the far side of a small hole in the mask) is a bridge like the short one beside it.
    Groups are ordered by their smallest node index.
    """
    junc = np.flatnonzero(graph.node_kind == JUNCTION)
    if len(junc) == 0:
        return []
    is_j = graph.node_kind == JUNCTION
    e = graph.edges
    short = path_lengths_px(graph.edge_paths) <= cluster_max_length
    link = short & (e[:, 0] != e[:, 1]) & is_j[e[:, 0]] & is_j[e[:, 1]] if len(e) else np.zeros(0, bool)
    local = np.full(graph.num_nodes, -1)
    local[junc] = np.arange(len(junc))
    label = small_components(len(junc), local[e[link, 0]], local[e[link, 1]])
    node_group = np.full(graph.num_nodes, -1)
    node_group[junc] = label
    gu = node_group[e[:, 0]] if len(e) else np.zeros(0, int)
    gv = node_group[e[:, 1]] if len(e) else np.zeros(0, int)
    groups = []
    for lab in np.unique(label):  # labels are numbered by first appearance, i.e. smallest node
        nodes = [int(n) for n in junc[label == lab]]
        both = (gu == lab) & (gv == lab)
        out_and_back = both & (e[:, 0] == e[:, 1])  # a self-loop at a group node
        for k in np.flatnonzero(both & ~short & (e[:, 0] != e[:, 1])):  # a long edge between two group nodes
            out_and_back[k] = _reach_px(graph.edge_paths[k], graph.node_rc[nodes]) > cluster_max_length
        internal = np.flatnonzero(both & ~out_and_back)
        external = np.flatnonzero(((gu == lab) ^ (gv == lab)) | out_and_back)
        groups.append(JunctionGroup(nodes, [int(x) for x in internal], [int(x) for x in external]))
    return groups


def transition_pairs(graph: VesselGraph) -> np.ndarray:
    """(T, 3) int rows (group_index, edge_a, edge_b), edge_a < edge_b, for every unordered pair of a
    group's external edges: the ways a route can pass through that junction or junction cluster."""
    rows = []
    for g, grp in enumerate(graph.groups):
        ext = sorted(set(grp.external_edges))
        for i, a in enumerate(ext):
            for b in ext[i + 1 :]:
                rows.append((g, a, b))
    return np.asarray(rows, dtype=np.int64).reshape(-1, 3)


def _node_features(graph: VesselGraph, image: np.ndarray | None) -> dict[str, np.ndarray]:
    """The paper's node aggregates plus degree, intensity and crossing-cluster evidence, each (N,)."""
    n = graph.num_nodes
    ef = graph.edge_features
    feats = node_aggregates(graph.edges, n, ef)
    feats["intensity"] = local_intensity(image, graph.node_rc)
    # Contrast with the incident vessels: overlapping contrast at a crossing is darker (negative).
    ends = graph.edges.reshape(-1)
    both = np.repeat(np.arange(graph.num_edges), 2)
    vessel_int = np.bincount(ends, ef["mean_intensity"][both], n) / np.maximum(feats["degree"], 1)
    feats["intensity_contrast"] = np.where(feats["degree"] > 0, feats["intensity"] - vessel_int, 0.0)
    n_grp = len(graph.groups)
    dirs = end_directions(graph).reshape(-1, 2)  # edge end 2e is u's end, 2e + 1 is v's end
    feats["min_branch_angle"], feats["max_branch_angle"] = grouped_angle_range(ends, dirs, n)
    # Angles between a group's external branches, each measured at the member node it leaves.
    node_group = np.full(n, -1)
    size, bridge_len = np.zeros(max(n_grp, 1)), np.zeros(max(n_grp, 1))
    for g, grp in enumerate(graph.groups):
        node_group[grp.nodes] = g
        size[g] = len(grp.nodes)
        bridge_len[g] = ef["length"][grp.internal_edges].sum()
    end_group = node_group[ends] if n else ends
    other_group = node_group[graph.edges[:, ::-1].reshape(-1)] if n else ends
    loop_end = np.repeat(graph.edges[:, 0] == graph.edges[:, 1], 2)
    external = (end_group >= 0) & ((end_group != other_group) | loop_end)  # as junction_groups
    g_lo, g_hi = grouped_angle_range(end_group[external], dirs[external], max(n_grp, 1))
    member = node_group >= 0
    gi = node_group[member]
    for name, values in (
        ("cluster_size", size),
        ("cluster_bridge_length", bridge_len),
        ("group_min_angle", g_lo),
        ("group_max_angle", g_hi),
    ):
        feats[name] = np.zeros(n)
        feats[name][member] = values[gi]
    feats["in_cluster"] = (feats["cluster_size"] > 1).astype(float)
    return {k: np.asarray(feats[k], dtype=float) for k in NODE_FEATURE_NAMES}
