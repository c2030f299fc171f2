"""Graph Data for the reasoner, with batching that keeps edge, group and transition indices right.

``ReasoningData`` adds, to the graph package's Data fields (x, pos, edge_index (2, 2E), edge_id (2E,),
transitions (T, 3), edge_y, node_y, transition_y), the batch-safe group membership ``group_node`` (2, M)
rows [group; node] and ``num_groups`` / ``num_undirected_edges``, and increments them when PyG batches
graphs (a plain ``node_group`` (N,) with -1 for "no group" cannot be offset safely).
"""
from __future__ import annotations

import numpy as np
import torch
from torch_geometric.data import Data

from angionav.graph.features import branch_direction
from angionav.graph.types import VesselGraph


class ReasoningData(Data):
    """Data whose ``edge_id``, ``transitions`` and ``group_node`` are offset correctly in a Batch."""

    def __inc__(self, key, value, *args, **kwargs):
        if key == "edge_id":
            return int(self.num_undirected_edges)
        if key == "transitions":
            return torch.tensor([[int(self.num_groups), int(self.num_undirected_edges),
                                  int(self.num_undirected_edges)]])
        if key == "group_node":
            return torch.tensor([[int(self.num_groups)], [int(self.num_nodes)]])
        return super().__inc__(key, value, *args, **kwargs)

    def __cat_dim__(self, key, value, *args, **kwargs):
        if key == "group_node":
            return 1
        return super().__cat_dim__(key, value, *args, **kwargs)


def node_group_of(data) -> torch.Tensor:
    """(N,) group index of every node, -1 outside groups, from ``group_node`` (or a stored ``node_group``)."""
    gn = getattr(data, "group_node", None)
    if gn is None:
        return data.node_group.long()
    out = torch.full((int(data.num_nodes),), -1, dtype=torch.long, device=gn.device)
    out[gn[1]] = gn[0]
    return out


def transition_attr(graph: VesselGraph, transitions: np.ndarray) -> np.ndarray:
    """(T, 2) pair features [cos of the turn from edge_a into edge_b (1 = straight on), |log(d_a / d_b)|]
    for rows (group, edge_a, edge_b), from branch directions at the nodes where the edges meet the group."""
    out = np.zeros((len(transitions), 2), dtype=np.float32)
    diam = graph.edge_features.get("diameter")
    for t, (g, a, b) in enumerate(np.asarray(transitions, dtype=np.int64)):
        nodes = set(graph.groups[g].nodes)
        da = branch_direction(graph, int(a), next(int(n) for n in graph.edges[a] if int(n) in nodes))
        db = branch_direction(graph, int(b), next(int(n) for n in graph.edges[b] if int(n) in nodes))
        out[t, 0] = -float(np.dot(da, db))
        if diam is not None and diam[a] > 0 and diam[b] > 0:
            out[t, 1] = abs(float(np.log(diam[a] / diam[b])))
    return out


def as_reasoning_data(data, graph: VesselGraph | None = None) -> ReasoningData:
    """Copy a graph-package Data into ReasoningData: adds ``group_node``, the counts and, when ``graph`` is
    given and the data has none, ``transition_attr``."""
    out = ReasoningData(**{k: v for k, v in data.items()})
    num_edges = int(data.edge_id.max()) + 1 if data.edge_id.numel() else 0
    out.num_undirected_edges = int(getattr(data, "num_undirected_edges", num_edges))
    if getattr(data, "group_node", None) is None:
        ng = data.node_group.long() if getattr(data, "node_group", None) is not None else None
        if ng is None and graph is not None:
            ng = torch.full((graph.num_nodes,), -1, dtype=torch.long)
            for g, grp in enumerate(graph.groups):
                ng[grp.nodes] = g
        if ng is None:
            raise ValueError("graph Data has neither group_node nor node_group and no graph was given")
        nodes = torch.nonzero(ng >= 0).flatten()
        out.group_node = torch.stack([ng[nodes], nodes])
        if "node_group" in out:
            del out.node_group
    trans = getattr(data, "transitions", None)
    groups_seen = int(trans[:, 0].max()) + 1 if trans is not None and trans.numel() else 0
    members = int(out.group_node[0].max()) + 1 if out.group_node.numel() else 0
    out.num_groups = int(getattr(data, "num_groups", max(groups_seen, members, len(graph.groups) if graph else 0)))
    if graph is not None and getattr(data, "transition_attr", None) is None and trans is not None:
        out.transition_attr = torch.from_numpy(transition_attr(graph, trans.cpu().numpy()))
    return out


def from_vessel_graph(graph: VesselGraph, labels=None, patch_features: np.ndarray | None = None,
                      patch_names: list[str] | None = None) -> ReasoningData:
    """ReasoningData straight from a VesselGraph (and optional GraphLabels / (N, P) patch embeddings).

    x = the graph's node features (``NODE_FEATURE_NAMES`` order) then the patch columns; ``feature_names``
    lists them. Labels: edge_y = edge_valid, node_y = node_type, transition_y = transition_label.
    """
    from angionav.graph.build import NODE_FEATURE_NAMES, transition_pairs

    names = [n for n in NODE_FEATURE_NAMES if n in graph.node_features]
    cols = [np.asarray(graph.node_features[n], dtype=np.float32) for n in names]
    x = np.stack(cols, axis=1) if cols else np.zeros((graph.num_nodes, 0), np.float32)
    if patch_features is not None:
        patch_names = patch_names or [f"patch_{k}" for k in range(patch_features.shape[1])]
        x = np.concatenate([x, np.asarray(patch_features, np.float32)], axis=1)
        names = names + list(patch_names)
    edges = torch.as_tensor(graph.edges, dtype=torch.long).reshape(-1, 2)
    trans = transition_pairs(graph)
    ng = torch.full((graph.num_nodes,), -1, dtype=torch.long)
    for g, grp in enumerate(graph.groups):
        ng[grp.nodes] = g
    members = torch.nonzero(ng >= 0).flatten()
    data = ReasoningData(
        x=torch.from_numpy(x), pos=torch.as_tensor(graph.node_rc, dtype=torch.float32),
        edge_index=torch.cat([edges.T, edges.flip(1).T], dim=1),
        edge_id=torch.arange(graph.num_edges).repeat(2),
        transitions=torch.as_tensor(trans, dtype=torch.long).reshape(-1, 3),
        transition_attr=torch.from_numpy(transition_attr(graph, trans)),
        group_node=torch.stack([ng[members], members]),
        num_groups=len(graph.groups), num_undirected_edges=graph.num_edges, num_nodes=graph.num_nodes)
    data.feature_names = names
    if labels is not None:
        data.edge_y = torch.as_tensor(labels.edge_valid, dtype=torch.float32)
        data.node_y = torch.as_tensor(labels.node_type, dtype=torch.long)
        data.transition_y = torch.as_tensor(labels.transition_label, dtype=torch.float32)
    return data


def select_features(data: ReasoningData, use_geometry: bool = True, use_patches: bool = True) -> ReasoningData:
    """Keep the geometry columns and/or the patch columns (names starting with ``patch``) of ``data.x``."""
    if not (use_geometry or use_patches):
        raise ValueError("at least one feature group (geometry or patches) must be on")
    names = list(data.feature_names)
    keep = [k for k, n in enumerate(names) if (n.startswith("patch") and use_patches)
            or (not n.startswith("patch") and use_geometry)]
    if not keep:
        raise ValueError(f"no node features left: use_geometry={use_geometry}, use_patches={use_patches}, "
                         f"columns {names}")
    out = data.clone()
    out.x = data.x[:, keep]
    out.feature_names = [names[k] for k in keep]
    return out
