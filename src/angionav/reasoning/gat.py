"""Graph reasoning over the vessel graph: GAT (or GCN) encoder, the paper's bilinear edge scorer, and the two
heads the paper leaves out (continuations through junction groups, node types).

Paper, Sec. "Topology-Aware Path Planning": attention ``alpha_ij = softmax_j(LeakyReLU(a^T [W phi_i || W phi_j]))``
(slope 0.2), update ``phi~_i = ReLU(sum_j alpha_ij W phi_j)``, multi-head by concatenation or averaging, and
edge likelihood ``p_ij = sigmoid(phi~_i^T W_e phi~_j + b_e)``.

Data fields read (``angionav.graph.graph_data.VesselData``, one graph or a batch): ``x`` (N, F) node
features, ``edge_index`` (2, 2E) both directions, ``edge_attr`` (2E, Fe), ``edge_id`` (2E,), ``edge_nodes``
(E, 2), ``group_index`` (2, M) [node; group], ``transitions`` (T, 3) [group, edge_a, edge_b], ``pos`` (N, 2)
(row, col) px, ``edge_feature_names``; an optional ``transition_attr`` (T, 2) replaces the pair features.
"""

from __future__ import annotations

import torch
from torch import nn
from torch_geometric.nn import GATConv, GCNConv

CONVS = ("gat", "gcn")
PAIR_FEATURES = ("cos_turn", "abs_log_diameter_ratio")
"""Geometric pair features of a transition: cosine of the turn from edge_a into edge_b, measured on the
chords from the group centre to the two far end nodes (1 = straight on), and |log(d_a / d_b)|."""


class BilinearEdgeScorer(nn.Module):
    """``logit_ij = phi_i^T W_e phi_j + b_e`` symmetrised: W_e is replaced by (W_e + W_e^T) / 2, so the score of an
    undirected edge does not depend on the order of its ends. Input (E, D) x (E, D) -> (E,) logits."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(dim, dim))
        self.bias = nn.Parameter(torch.zeros(()))
        nn.init.xavier_uniform_(self.weight)

    def forward(self, h_i: torch.Tensor, h_j: torch.Tensor) -> torch.Tensor:
        w = 0.5 * (self.weight + self.weight.T)
        return ((h_i @ w) * h_j).sum(-1) + self.bias


def _names(data, key: str) -> list[str]:
    """A list-of-strings attribute of a graph or of a batch (where it becomes a list of lists)."""
    names = getattr(data, key, None) or []
    return list(names[0]) if names and isinstance(names[0], (list, tuple)) else list(names)


def pair_features(
    data,
    far_a: torch.Tensor,
    far_b: torch.Tensor,
    centre: torch.Tensor,
    edge_a: torch.Tensor,
    edge_b: torch.Tensor,
    edge_attr_und: torch.Tensor,
) -> torch.Tensor:
    """(T, 2) PAIR_FEATURES from node positions and the raw ``diameter`` edge feature (0 when absent)."""
    da = data.pos[far_a].float() - centre
    db = data.pos[far_b].float() - centre
    cos = -(da * db).sum(-1) / (da.norm(dim=-1) * db.norm(dim=-1)).clamp_min(1e-6)
    names = _names(data, "edge_feature_names")
    if "diameter" in names and edge_attr_und.numel():
        d = edge_attr_und[:, names.index("diameter")].clamp_min(1e-6)
        ratio = (d[edge_a].log() - d[edge_b].log()).abs()
    else:
        ratio = torch.zeros_like(cos)
    return torch.stack([cos, ratio], dim=-1)


class GATReasoner(nn.Module):
    """GAT / GCN encoder with three heads.

    Args:
        in_dim: node feature size F, or -1 to infer it on the first forward.
        hidden: embedding size per head; heads: attention heads (concatenated in hidden layers, averaged in
            the last, as in GAT); layers: number of graph convolutions (>= 1).
        dropout: feature dropout and attention dropout. conv: "gat" or "gcn" (uniform neighbour weights, the
            comparison the paper argues against). negative_slope: LeakyReLU slope of the attention (paper 0.2).
        num_node_types: classes of the node-type head (endpoint, bifurcation, crossing, other).
        pair_geometry: the continuation head also reads each transition's local junction geometry
            (``data.transition_geometry``, ``graph.transition_features.TRANSITION_FEATURES``, batch-normalised);
            False: the two chord-based ``PAIR_FEATURES`` only (the models trained before it).
    Node and edge features are standardised by batch-norm layers first (lengths in px, angles in rad and
    intensities in [0, 1] differ by orders of magnitude).
    Forward:
        data -> dict(edge_logit (E,), transition_logit (T,), node_type_logit (N, C), embedding (N, hidden)).
    """

    def __init__(
        self,
        in_dim: int = -1,
        hidden: int = 64,
        heads: int = 4,
        layers: int = 2,
        dropout: float = 0.1,
        conv: str = "gat",
        negative_slope: float = 0.2,
        num_node_types: int = 4,
        pair_geometry: bool = False,
    ) -> None:
        super().__init__()
        if conv not in CONVS:
            raise ValueError(f"unknown conv '{conv}'; valid convs: {', '.join(CONVS)}")
        if layers < 1:
            raise ValueError(f"layers must be >= 1, got {layers}")
        self.x_norm = nn.LazyBatchNorm1d() if in_dim < 0 else nn.BatchNorm1d(in_dim)
        self.edge_norm = nn.LazyBatchNorm1d()
        self.convs = nn.ModuleList()
        width = in_dim
        for k in range(layers):
            last = k == layers - 1
            if conv == "gat":
                self.convs.append(
                    GATConv(width, hidden, heads=heads, concat=not last, negative_slope=negative_slope, dropout=dropout)
                )
                width = hidden if last else hidden * heads
            else:
                self.convs.append(GCNConv(width, hidden))
                width = hidden
        self.dropout = nn.Dropout(dropout)
        self.edge_scorer = BilinearEdgeScorer(hidden)
        self.transition_mlp = nn.Sequential(nn.LazyLinear(hidden), nn.ReLU(), nn.Linear(hidden, 1))
        self.node_type_head = nn.Linear(hidden, num_node_types)
        self.pair_geometry = bool(pair_geometry)
        if self.pair_geometry:
            self.pair_norm = nn.LazyBatchNorm1d()

    def embed(self, x: torch.Tensor, edge_index: torch.Tensor) -> torch.Tensor:
        """(N, F) standardised features -> (N, hidden) embeddings phi~ (ReLU after every convolution, as in
        the paper)."""
        h = x
        for conv in self.convs:
            h = torch.relu(conv(self.dropout(h), edge_index))
        return h

    def forward(self, data) -> dict[str, torch.Tensor]:
        x = data.x.float()
        h = self.embed(self.x_norm(x) if len(x) > 1 or not self.training else x, data.edge_index)
        ends = data.edge_nodes.long()
        edge_logit = self.edge_scorer(h[ends[:, 0]], h[ends[:, 1]])
        trans = getattr(data, "transitions", None)
        if trans is None or trans.numel() == 0:
            transition_logit = h.new_zeros(0)
        else:
            transition_logit = self._score_transitions(data, h, ends, trans.long())
        return dict(
            edge_logit=edge_logit,
            transition_logit=transition_logit,
            node_type_logit=self.node_type_head(h),
            embedding=h,
        )

    def _score_transitions(self, data, h: torch.Tensor, ends: torch.Tensor, trans: torch.Tensor) -> torch.Tensor:
        node, group = data.group_index.long()
        num_groups = int(max(int(trans[:, 0].max()), int(group.max()) if group.numel() else -1)) + 1
        node_group = torch.full((h.shape[0],), -1, dtype=torch.long, device=h.device)
        node_group[node] = group
        count = torch.zeros(num_groups, device=h.device).index_add_(0, group, torch.ones_like(group, dtype=h.dtype))
        count = count.clamp_min(1).unsqueeze(1)
        h_group = torch.zeros(num_groups, h.shape[1], device=h.device).index_add_(0, group, h[node]) / count
        centre = torch.zeros(num_groups, 2, device=h.device).index_add_(0, group, data.pos[node].float()) / count
        g, a, b = trans[:, 0], trans[:, 1], trans[:, 2]

        def far(edge):
            u, v = ends[edge, 0], ends[edge, 1]
            return torch.where(node_group[u] == g, v, u)

        far_a, far_b = far(a), far(b)
        raw = torch.zeros(len(ends), data.edge_attr.shape[1], device=h.device)
        raw[data.edge_id] = data.edge_attr.float()
        attr = getattr(data, "transition_attr", None)
        pair = attr.float() if attr is not None else pair_features(data, far_a, far_b, centre[g], a, b, raw)
        if self.pair_geometry:
            geo = getattr(data, "transition_geometry", None)
            if geo is None or len(geo) != len(trans):
                raise ValueError("pair_geometry=True needs data.transition_geometry (T, K): rebuild the graph data")
            geo = geo.float()
            pair = torch.cat([pair, self.pair_norm(geo) if len(geo) > 1 or not self.training else geo], dim=-1)
        e = self.edge_norm(raw) if len(raw) > 1 or not self.training else raw
        # Symmetric in (a, b): transitions are unordered pairs.
        feats = torch.cat(
            [h_group[g], h[far_a] + h[far_b], (h[far_a] - h[far_b]).abs(), e[a] + e[b], (e[a] - e[b]).abs(), pair],
            dim=-1,
        )
        return self.transition_mlp(feats).squeeze(-1)
