"""Graph reasoning over the vessel graph: GAT (or GCN) encoder, the paper's bilinear edge scorer, and the two
heads the paper leaves out (continuations through junction groups, node types).

Paper, Sec. "Topology-Aware Path Planning": attention ``alpha_ij = softmax_j(LeakyReLU(a^T [W phi_i || W phi_j]))``
(slope 0.2), update ``phi~_i = ReLU(sum_j alpha_ij W phi_j)``, multi-head by concatenation or averaging, and
edge likelihood ``p_ij = sigmoid(phi~_i^T W_e phi~_j + b_e)``.

Data fields read (one graph or a PyG batch): ``x`` (N, F) node features, ``edge_index`` (2, 2E) both
directions, ``edge_id`` (2E,) undirected edge id, ``transitions`` (T, 3) [group, edge_a, edge_b],
group membership ``group_node`` (2, M) (see ``reasoning.data``), ``pos`` (N, 2) (row, col) px, and
``transition_attr`` (T, P) pair features (estimated from positions when absent).
"""
from __future__ import annotations

import torch
from torch import nn
from torch_geometric.nn import GATConv, GCNConv

from angionav.reasoning.data import node_group_of

CONVS = ("gat", "gcn")
PAIR_FEATURES = ("cos_turn", "abs_log_diameter_ratio")
"""Columns of ``transition_attr``: cosine of the turn from edge_a into edge_b (1 = straight on) and
|log(d_a / d_b)|."""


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


def undirected_ends(edge_index: torch.Tensor, edge_id: torch.Tensor, num_edges: int | None = None) -> torch.Tensor:
    """(E, 2) end nodes of each undirected edge, from the directed ``edge_index`` and its ``edge_id``."""
    num_edges = int(edge_id.max()) + 1 if num_edges is None else num_edges
    ends = torch.zeros(num_edges, 2, dtype=torch.long, device=edge_index.device)
    ends[edge_id] = edge_index.T  # both directions write; keep one consistent orientation below
    return ends


def pos_pair_features(pos: torch.Tensor, far_a: torch.Tensor, far_b: torch.Tensor,
                      group_centre: torch.Tensor) -> torch.Tensor:
    """(T, 2) PAIR_FEATURES estimated from node positions when the data carries no ``transition_attr``: the
    turn between the chords group -> far end of a and group -> far end of b, and a diameter ratio of 0."""
    da = pos[far_a].float() - group_centre
    db = pos[far_b].float() - group_centre
    cos = -(da * db).sum(-1) / (da.norm(dim=-1) * db.norm(dim=-1)).clamp_min(1e-6)
    return torch.stack([cos, torch.zeros_like(cos)], dim=-1)


class GATReasoner(nn.Module):
    """GAT / GCN encoder with three heads.

    Args:
        in_dim: node feature size F, or -1 to infer it on the first forward.
        hidden: embedding size per head; heads: attention heads (concatenated in hidden layers, averaged in
            the last, as in GAT); layers: number of graph convolutions (>= 1).
        dropout: feature dropout and attention dropout. conv: "gat" or "gcn" (uniform neighbour weights, the
            comparison the paper argues against). negative_slope: LeakyReLU slope of the attention (paper 0.2).
        num_node_types: classes of the node-type head (endpoint, bifurcation, crossing, other).
        pair_dim: size of the geometric pair features of the transition scorer.
    Forward:
        data -> dict(edge_logit (E,), transition_logit (T,), node_type_logit (N, C), embedding (N, hidden)).
    """

    def __init__(self, in_dim: int = -1, hidden: int = 64, heads: int = 4, layers: int = 2, dropout: float = 0.1,
                 conv: str = "gat", negative_slope: float = 0.2, num_node_types: int = 4,
                 pair_dim: int = len(PAIR_FEATURES)) -> None:
        super().__init__()
        if conv not in CONVS:
            raise ValueError(f"unknown conv '{conv}'; valid convs: {', '.join(CONVS)}")
        if layers < 1:
            raise ValueError(f"layers must be >= 1, got {layers}")
        self.convs = nn.ModuleList()
        width = in_dim
        for k in range(layers):
            last = k == layers - 1
            if conv == "gat":
                self.convs.append(GATConv(width, hidden, heads=heads, concat=not last, negative_slope=negative_slope,
                                          dropout=dropout))
                width = hidden if last else hidden * heads
            else:
                self.convs.append(GCNConv(width, hidden))
                width = hidden
        self.dropout = nn.Dropout(dropout)
        self.edge_scorer = BilinearEdgeScorer(hidden)
        self.transition_mlp = nn.Sequential(nn.Linear(3 * hidden + pair_dim, hidden), nn.ReLU(),
                                            nn.Linear(hidden, 1))
        self.node_type_head = nn.Linear(hidden, num_node_types)
        self.pair_dim = pair_dim

    def embed(self, x: torch.Tensor, edge_index: torch.Tensor) -> torch.Tensor:
        """(N, F) features -> (N, hidden) embeddings phi~ (ReLU after every convolution, as in the paper)."""
        h = x
        for conv in self.convs:
            h = torch.relu(conv(self.dropout(h), edge_index))
        return h

    def forward(self, data) -> dict[str, torch.Tensor]:
        h = self.embed(data.x.float(), data.edge_index)
        num_edges = int(data.edge_id.max()) + 1 if data.edge_id.numel() else 0
        ends = undirected_ends(data.edge_index, data.edge_id, num_edges)
        edge_logit = self.edge_scorer(h[ends[:, 0]], h[ends[:, 1]])
        trans = getattr(data, "transitions", None)
        if trans is None or trans.numel() == 0:
            transition_logit = h.new_zeros(0)
        else:
            transition_logit = self._score_transitions(data, h, ends, trans.long())
        return dict(edge_logit=edge_logit, transition_logit=transition_logit,
                    node_type_logit=self.node_type_head(h), embedding=h)

    def _score_transitions(self, data, h: torch.Tensor, ends: torch.Tensor, trans: torch.Tensor) -> torch.Tensor:
        node_group = node_group_of(data)
        num_groups = int(trans[:, 0].max()) + 1
        member = node_group >= 0
        count = torch.zeros(num_groups, device=h.device).index_add_(0, node_group[member],
                                                                   torch.ones(int(member.sum()), device=h.device))
        h_group = torch.zeros(num_groups, h.shape[1], device=h.device).index_add_(0, node_group[member], h[member])
        h_group = h_group / count.clamp_min(1).unsqueeze(1)
        pos = data.pos.float()
        centre = torch.zeros(num_groups, 2, device=h.device).index_add_(0, node_group[member], pos[member])
        centre = centre / count.clamp_min(1).unsqueeze(1)
        g, a, b = trans[:, 0], trans[:, 1], trans[:, 2]

        def far(edge):
            u, v = ends[edge, 0], ends[edge, 1]
            return torch.where(node_group[u] == g, v, u)

        far_a, far_b = far(a), far(b)
        attr = getattr(data, "transition_attr", None)
        pair = attr.float() if attr is not None else pos_pair_features(pos, far_a, far_b, centre[g])
        # Symmetric in (a, b): transitions are unordered pairs.
        feats = torch.cat([h_group[g], h[far_a] + h[far_b], (h[far_a] - h[far_b]).abs(), pair], dim=-1)
        return self.transition_mlp(feats).squeeze(-1)
