"""VesselGraph (+ labels, + patch embeddings) -> a PyG ``Data`` with the same features at training and inference.

Layout of one graph (N nodes, E undirected edges, G junction groups, T transitions):
    x (N, F) float: node features, columns named by ``feature_names`` (geometry first, then ``patch*``)
    pos (N, 2) float: node (row, col) in pixels
    edge_index (2, 2E): both directions, edge k and k + E are the two directions of undirected edge k
    edge_attr (2E, Fe) float: edge features (``edge_feature_names``), repeated for both directions
    edge_id (2E,): undirected edge index of each directed edge
    edge_nodes (E, 2): undirected edge endpoints (u, v), in the order of ``VesselGraph.edges``
    spacing (1, 2): (s_row, s_col) mm per pixel, (1, 1) when lengths are in pixels
    group_index (2, M): group membership pairs (node, group), so a model can pool a group's nodes with
        ``scatter(x[group_index[0]], group_index[1])``; num_groups: G
    transitions (T, 3): (group, edge_a, edge_b) as ``transition_pairs``
    transition_geometry (T, K) float: local junction geometry of each transition
        (``transition_features.TRANSITION_FEATURES``), read by a GATReasoner with ``pair_geometry=True``
    labels when given: edge_y (E,) edge_valid, node_y (N,) node type, transition_y (T,),
        edge_vessel (E,), edge_is_bridge (E,) bool
All index tensors are shifted correctly when graphs are batched (see ``VesselData.__inc__``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch_geometric.data import Data

from angionav.graph.build import EDGE_FEATURE_NAMES, NODE_FEATURE_NAMES, transition_pairs
from angionav.graph.labels import GraphLabels
from angionav.graph.transition_features import transition_geometry
from angionav.graph.types import VesselGraph

PATCH_PREFIX = "patch"
FEATURE_GROUPS = ("geometry", "patches")
"""Named column groups of ``x``: ``geometry`` (the paper's theta_i, d_i, l_i and the crossing extras) and
``patches`` (appearance embeddings); ablations drop one by name."""


class VesselData(Data):
    """PyG Data whose graph-specific index attributes batch correctly."""

    def __inc__(self, key: str, value, *args, **kwargs):
        if key == "transitions":
            return torch.tensor([[int(self.num_groups), self.edge_nodes.size(0), self.edge_nodes.size(0)]])
        if key == "edge_id":
            return self.edge_nodes.size(0)
        if key == "edge_nodes":
            return self.num_nodes
        if key == "group_index":
            return torch.tensor([[self.num_nodes], [int(self.num_groups)]])
        return super().__inc__(key, value, *args, **kwargs)

    def __cat_dim__(self, key: str, value, *args, **kwargs):
        if key in ("transitions", "edge_nodes"):
            return 0
        return super().__cat_dim__(key, value, *args, **kwargs)


torch.serialization.add_safe_globals([VesselData])


def patch_feature_names(patch_sizes: Sequence[int], per_size: int) -> list[str]:
    """Column names ``patch<size>_<k>`` for ``per_size`` pooled channels of each patch size."""
    return [f"{PATCH_PREFIX}{s}_{k}" for s in patch_sizes for k in range(per_size)]


def feature_columns(feature_names: Sequence[str], group: str) -> list[int]:
    """Indices of the ``x`` columns in feature group ``group`` ("geometry" | "patches")."""
    if group not in FEATURE_GROUPS:
        raise ValueError(f"feature group {group!r} unknown; valid: {list(FEATURE_GROUPS)}")
    is_patch = [n.startswith(PATCH_PREFIX) for n in feature_names]
    return [i for i, p in enumerate(is_patch) if p == (group == "patches")]


def graph_to_data(
    graph: VesselGraph,
    labels: GraphLabels | None = None,
    patch_features: np.ndarray | None = None,
    patch_names: Sequence[str] | None = None,
    name: str = "",
) -> VesselData:
    """Pack a graph (and optionally its labels and (N, P) patch embeddings) into a ``VesselData``.

    ``patch_names`` defaults to ``patch_<k>``; pass ``patch_feature_names(sizes, C)`` to keep the sizes.
    """
    n, e = graph.num_nodes, graph.num_edges
    geo = (
        np.stack([graph.node_features[k] for k in NODE_FEATURE_NAMES], 1)
        if n
        else np.zeros((0, len(NODE_FEATURE_NAMES)))
    )
    names = list(NODE_FEATURE_NAMES)
    if patch_features is not None:
        patch_features = np.asarray(patch_features, dtype=np.float32).reshape(n, -1)
        if patch_names is None:
            patch_names = [f"{PATCH_PREFIX}_{k}" for k in range(patch_features.shape[1])]
        if len(patch_names) != patch_features.shape[1]:
            raise ValueError(f"{len(patch_names)} patch names for {patch_features.shape[1]} patch columns")
        geo = np.concatenate([geo, patch_features], 1)
        names += list(patch_names)
    ef = (
        np.stack([graph.edge_features[k] for k in EDGE_FEATURE_NAMES], 1)
        if e
        else np.zeros((0, len(EDGE_FEATURE_NAMES)))
    )
    edges = torch.as_tensor(graph.edges, dtype=torch.long).reshape(-1, 2)
    pairs = [(node, g) for g, grp in enumerate(graph.groups) for node in grp.nodes]
    data = VesselData(
        x=torch.as_tensor(geo, dtype=torch.float32),
        pos=torch.as_tensor(graph.node_rc, dtype=torch.float32).reshape(-1, 2),
        edge_index=torch.cat([edges.T, edges.flip(1).T], 1),
        edge_attr=torch.as_tensor(np.concatenate([ef, ef]), dtype=torch.float32),
        edge_id=torch.arange(e).repeat(2),
        edge_nodes=edges,
        group_index=torch.as_tensor(pairs, dtype=torch.long).reshape(-1, 2).T.contiguous(),
        num_groups=len(graph.groups),
        transitions=torch.as_tensor(transition_pairs(graph), dtype=torch.long).reshape(-1, 3),
        transition_geometry=torch.as_tensor(transition_geometry(graph), dtype=torch.float32),
        num_nodes=n,
        feature_names=names,
        edge_feature_names=list(EDGE_FEATURE_NAMES),
        name=name,
        spacing=torch.tensor(graph.spacing, dtype=torch.float32).view(1, 2),
    )
    if labels is not None:
        if len(labels.transitions) != len(data.transitions) or not np.array_equal(
            labels.transitions, data.transitions.numpy()
        ):
            raise ValueError("labels.transitions do not match transition_pairs(graph)")
        data.edge_y = torch.as_tensor(labels.edge_valid, dtype=torch.long)
        data.node_y = torch.as_tensor(labels.node_type, dtype=torch.long)
        data.transition_y = torch.as_tensor(labels.transition_label, dtype=torch.long)
        data.edge_vessel = torch.as_tensor(labels.edge_vessel, dtype=torch.long)
        data.edge_is_bridge = torch.as_tensor(labels.edge_is_bridge, dtype=torch.bool)
    return data
