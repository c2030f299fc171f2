"""Probabilities a reasoning model assigns to one vessel graph, in the form the planners consume."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch


@dataclass
class GraphScores:
    """Model outputs for one graph, as probabilities.

    Attributes:
        edge_prob: (E,) p_ij per undirected edge of the VesselGraph (edge order of ``graph.edges``).
        transition_prob: (group, edge_a, edge_b) -> probability that a vessel continues from edge_a into
            edge_b through junction group ``group``; stored for both orders (a, b) and (b, a).
        node_type_prob: (N, C) class probabilities per node, or None.
        crossing_class: column of ``node_type_prob`` that means "apparent crossing".
        edge_cost: optional (E,) uncapped cost per edge (>= 0) that the ``gat`` planner uses instead of
            -log p_ij, whose p is clipped at 1e-6 (at most 13.8 per edge): the ceilings and the random walk of
            Table III, whose costs must grow with an edge's wrong length without a cap.
        transition_geometry: (group, edge_a, edge_b) -> the transition's ``graph.transition_features`` row (both
            orders), for the route ranker of the ``gat_ranked`` planner; empty when the data had none.
        pixel_cost: per edge, (K,) cost of each of its skeleton pixels (``reasoning.route_map.route_pixel_costs``
            of a route map for one source and target), which the ``route_map`` planner sums; None otherwise.
    """

    edge_prob: np.ndarray
    transition_prob: dict[tuple[int, int, int], float] = field(default_factory=dict)
    node_type_prob: np.ndarray | None = None
    crossing_class: int = 2
    edge_cost: np.ndarray | None = None
    transition_geometry: dict[tuple[int, int, int], np.ndarray] = field(default_factory=dict)
    pixel_cost: list[np.ndarray] | None = None
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    """Values derived from the scores, kept for the next query on the same graph (a planner asks for the same
    junction groups' values once per candidate route); a scores object is not changed after it is made."""

    def crossing_probability(self, nodes: list[int]) -> float | None:
        """Mean probability that the given nodes (one junction group) are an apparent crossing."""
        if self.node_type_prob is None or not nodes:
            return None
        key = ("crossing", tuple(nodes))
        if key not in self._memo:
            self._memo[key] = float(np.mean(self.node_type_prob[nodes, self.crossing_class]))
        return self._memo[key]


@torch.no_grad()
def score_graph(model: torch.nn.Module, graph, data, crossing_class: int = 2) -> GraphScores:
    """Run a reasoning model on ``data`` (the PyG Data of ``graph``) and return GraphScores.

    Args:
        model: returns dict(edge_logit (E,), transition_logit (T,), node_type_logit (N, C)) as GATReasoner.
        graph: the VesselGraph ``data`` was built from (its edge order is the model's undirected order).
        data: torch_geometric Data with ``transitions`` (T, 3) [group, edge_a, edge_b].
        crossing_class: node-type class index meaning "apparent crossing".
    """
    was_training = model.training
    model.eval()
    out = model(data)
    model.train(was_training)
    edge_prob = torch.sigmoid(out["edge_logit"]).double().cpu().numpy()
    if len(edge_prob) != graph.num_edges:
        raise ValueError(f"model scored {len(edge_prob)} edges but the graph has {graph.num_edges}")
    trans = {}
    if "transition_logit" in out and getattr(data, "transitions", None) is not None:
        probs = torch.sigmoid(out["transition_logit"]).double().cpu().numpy()
        for (g, a, b), q in zip(data.transitions.cpu().numpy().tolist(), probs.tolist()):
            trans[(g, a, b)] = q
            trans.setdefault((g, b, a), q)
    node_prob = None
    if "node_type_logit" in out:
        node_prob = torch.softmax(out["node_type_logit"], dim=-1).double().cpu().numpy()
    from angionav.planning.ranking import transition_table

    return GraphScores(
        edge_prob=edge_prob,
        transition_prob=trans,
        node_type_prob=node_prob,
        crossing_class=crossing_class,
        transition_geometry=transition_table(data),
    )


def label_scores(labels, num_node_types: int = 4, confidence: float = 0.95, crossing_class: int = 2) -> GraphScores:
    """GraphScores that a perfect reasoner would give: ``confidence`` for every true label, 1 - confidence
    for every false one (``labels``: graph.labels.GraphLabels). Used as an upper bound for the GAT planners."""
    low = 1.0 - confidence
    edge_prob = np.where(np.asarray(labels.edge_valid) > 0, confidence, low).astype(np.float64)
    trans = {}
    for (g, a, b), y in zip(np.asarray(labels.transitions).tolist(), np.asarray(labels.transition_label).tolist()):
        q = confidence if y > 0 else low
        trans[(g, a, b)] = trans[(g, b, a)] = q
    node_type = np.full((len(labels.node_type), num_node_types), low / max(num_node_types - 1, 1))
    node_type[np.arange(len(labels.node_type)), np.asarray(labels.node_type)] = confidence
    return GraphScores(
        edge_prob=edge_prob, transition_prob=trans, node_type_prob=node_type, crossing_class=crossing_class
    )
