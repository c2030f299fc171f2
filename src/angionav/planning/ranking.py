"""Route ranking: choose among the k cheapest ``gat_transitions`` routes with route-level evidence.

A continuation score says whether one junction's exit is valid on its own; it cannot see that a walk of valid
continuations changes vessel across a merged band, or enters a child and comes back into its parent. A route as
a whole shows it: the widths it passes should shrink from the ostium outwards, its turns at junctions called
crossings should be small, it should not pass one junction twice. ``route_features`` measures that per
candidate; ``RouteRanker`` is a linear score over them with a softmax over one query's candidates (a conditional
logit), fitted (``fit_ranker``) to the topological success of each candidate on phantom seeds that neither the
GAT nor any reported table used. The planner ``gat_ranked`` (``planners.plan_routes``) plans the k cheapest
``gat_transitions`` routes and returns the candidate the ranker scores highest.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from angionav.graph.crossings import travel_turn
from angionav.graph.features import branch_direction
from angionav.graph.skeleton import path_lengths_px
from angionav.graph.transition_features import TRANSITION_FEATURES
from angionav.planning.routing_graph import prepare

ROUTE_FEATURES = (
    "rank",  # log(1 + position among the candidates, cheapest first)
    "rel_cost",  # search cost minus the cheapest candidate's
    "rel_length",  # length over the cheapest candidate's length, minus 1
    "sum_neg_log_q",  # continuation costs summed over the route's junctions
    "max_neg_log_q",  # the least likely continuation taken
    "junctions",  # junction groups passed
    "sum_turn",  # sum of (1 - cos turn) at the junctions (near directions)
    "max_turn",  # the sharpest turn taken
    "sum_turn_far",  # as sum_turn, on the directions 10-30 px out
    "sum_turn_excess",  # turns beyond each arm's straightest continuation
    "non_partner",  # four-arm junctions left by another arm than the incoming arm's straight partner
    "crossing_turn",  # sum over junctions of P(crossing) x (1 - cos turn)
    "max_abs_log_width",  # largest local width change at a junction
    "width_gain",  # sum of the route's widenings along its direction (edge diameters, log ratio > 0)
    "max_width_gain",  # the largest widening
    "revisits",  # junction groups passed more than once
    "bands",  # short edges (<= BAND_MAX_PX) the route takes from one junction group to the next
    "band_turn_sum",  # sum over bands of the turn from the edge before the band to the edge after it
    "band_turn_max",  # the largest such turn
    "band_width_max",  # the largest |log width ratio| between the edges before and after a band
    "sum_regret",  # sum over junctions of (best other exit's continuation probability - the one taken)+
    "max_regret",  # the largest such regret
    "edge_cost",  # sum of -log p_ij over the route's edges (edge validity)
)
BAND_MAX_PX = 80.0
"""Longest junction-to-junction edge that counts as a band (a crossing's bridge or a merged run), in px."""
_COL = {name: i for i, name in enumerate(TRANSITION_FEATURES)}
_EPS = 1e-6


def transition_table(data) -> dict[tuple[int, int, int], np.ndarray]:
    """(group, edge_a, edge_b) -> its ``transition_geometry`` row, both orders (a PyG Data of ``graph_data``)."""
    trans = getattr(data, "transitions", None)
    geo = getattr(data, "transition_geometry", None)
    if trans is None or geo is None:
        return {}
    table = {}
    for (g, a, b), row in zip(np.asarray(trans).tolist(), np.asarray(geo, dtype=np.float64)):
        table[(g, a, b)] = table[(g, b, a)] = row
    return table


def route_features(routes: Sequence, graph, scores, geometry: dict) -> np.ndarray:
    """(K, len(ROUTE_FEATURES)) features of candidate routes (``PlannedRoute``, cheapest first) on ``graph``.

    ``scores``: the GraphScores the routes were planned with (continuation and node-type probabilities);
    ``geometry``: ``transition_table`` of the graph's data.
    """
    if not routes:
        return np.zeros((0, len(ROUTE_FEATURES)))
    diam = np.asarray(graph.edge_features["diameter"], dtype=np.float64) if graph.num_edges else np.zeros(0)
    groups = prepare(graph).groups  # the planner's junction groups (graph.groups plus lone junctions)
    best_cost = min(r.cost for r in routes)
    best_len = max(min(r.length for r in routes), _EPS)
    out = np.zeros((len(routes), len(ROUTE_FEATURES)))
    length_px = path_lengths_px(graph.edge_paths)
    p_edge = np.asarray(scores.edge_prob, float) if scores is not None else np.ones(graph.num_edges)
    edge_nlp = -np.log(np.clip(p_edge, _EPS, 1.0))
    neutral = np.zeros(len(TRANSITION_FEATURES))
    neutral[_COL["cos_turn_near"]] = neutral[_COL["cos_turn_far"]] = 1.0
    for i, r in enumerate(routes):
        nlq, turn, turn_far, excess, non_partner, cross_turn, abs_w = [], [], [], [], 0.0, 0.0, [0.0]
        regret = [0.0]
        for d in r.decisions:
            q = d["probability"]
            others = (
                [
                    scores.transition_prob.get((d["group"], d["edge_in"], e), 0.0)
                    for e in groups[d["group"]].external_edges
                    if e not in (d["edge_in"], d["edge_out"])
                ]
                if scores is not None
                else []
            )
            regret.append(max(0.0, max(others, default=0.0) - (q or 0.0)))
            nlq.append(-np.log(np.clip(q, _EPS, 1 - _EPS)) if q is not None else 0.0)
            row = geometry.get((d["group"], d["edge_in"], d["edge_out"]), neutral)
            t = 1.0 - row[_COL["cos_turn_near"]]
            turn.append(t)
            turn_far.append(1.0 - row[_COL["cos_turn_far"]])
            excess.append(row[_COL["turn_excess"]])
            abs_w.append(row[_COL["abs_log_width_ratio"]])
            if row[_COL["arms"]] == 4 and row[_COL["partner"]] < 0.5:
                non_partner += 1.0
            pc = scores.crossing_probability(groups[d["group"]].nodes) if scores is not None else None
            cross_turn += (pc or 0.0) * t
        logs = np.log(np.maximum(diam[np.asarray(r.edges, dtype=int)], _EPS)) if len(r.edges) else np.zeros(0)
        gains = np.maximum(np.diff(logs), 0.0) if len(logs) > 1 else np.zeros(1)
        visits = Counter(d["group"] for d in r.decisions)
        band_turn, band_width = [], [0.0]
        for d1, d2 in zip(r.decisions[:-1], r.decisions[1:]):
            mid = d1["edge_out"]
            if mid != d2["edge_in"] or length_px[mid] > BAND_MAX_PX:
                continue
            a, b = d1["edge_in"], d2["edge_out"]
            da = branch_direction(graph, a, _node_in(graph, groups, a, d1["group"]))
            db = branch_direction(graph, b, _node_in(graph, groups, b, d2["group"]))
            band_turn.append(travel_turn(da, db) if da.any() and db.any() else np.pi / 2)
            band_width.append(abs(float(np.log(max(diam[a], _EPS) / max(diam[b], _EPS)))))
        out[i] = (
            np.log1p(i),
            r.cost - best_cost,
            r.length / best_len - 1.0,
            sum(nlq),
            max(nlq, default=0.0),
            len(r.decisions),
            sum(turn),
            max(turn, default=0.0),
            sum(turn_far),
            sum(excess),
            non_partner,
            cross_turn,
            max(abs_w),
            float(gains.sum()),
            float(gains.max(initial=0.0)),
            float(sum(n - 1 for n in visits.values())),
            len(band_turn),
            sum(band_turn),
            max(band_turn, default=0.0),
            max(band_width),
            sum(regret),
            max(regret),
            float(edge_nlp[np.asarray(r.edges, dtype=int)].sum()) if len(r.edges) else 0.0,
        )
    return out


def _node_in(graph, groups, edge: int, group: int) -> int:
    """The end of ``edge`` that belongs to junction group ``group`` (the first end when both do)."""
    u, v = (int(x) for x in graph.edges[edge])
    return u if u in set(groups[group].nodes) else v


@dataclass
class RouteRanker:
    """A linear route score ``w . (x - mean) / std`` over ``ROUTE_FEATURES``; the highest-scoring candidate wins."""

    weights: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    k: int = 5
    features: tuple[str, ...] = ROUTE_FEATURES
    meta: dict | None = None

    def score(self, feats: np.ndarray) -> np.ndarray:
        if feats.shape[1] != len(self.weights):
            raise ValueError(f"the ranker has {len(self.weights)} weights but the features have {feats.shape[1]}")
        return ((feats - self.mean) / self.std) @ self.weights

    def choose(self, feats: np.ndarray) -> int:
        """Index of the chosen candidate (ties: the cheaper, earlier one)."""
        return int(np.argmax(self.score(feats))) if len(feats) else 0

    def save(self, path: str | Path) -> None:
        doc = dict(
            features=list(self.features),
            weights=self.weights.tolist(),
            mean=self.mean.tolist(),
            std=self.std.tolist(),
            k=int(self.k),
            meta=self.meta or {},
        )
        Path(path).write_text(json.dumps(doc, indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> RouteRanker:
        doc = json.loads(Path(path).read_text())
        if tuple(doc["features"]) != ROUTE_FEATURES:
            raise ValueError(f"{path}: the ranker's features {doc['features']} are not this version's ROUTE_FEATURES")
        return cls(
            np.asarray(doc["weights"], float),
            np.asarray(doc["mean"], float),
            np.asarray(doc["std"], float),
            int(doc["k"]),
            ROUTE_FEATURES,
            doc.get("meta", {}),
        )


def fit_ranker(
    feats: Sequence[np.ndarray],
    labels: Sequence[Sequence[bool]],
    k: int,
    l2: float = 1e-2,
    steps: int = 500,
    seed: int = 0,
) -> RouteRanker:
    """Fit a RouteRanker: per query, maximise the softmax probability of its correct candidates (first ``k``).

    Queries whose first ``k`` candidates are all correct or all wrong carry no information and are skipped.
    """
    import torch

    pairs = [(np.asarray(f[:k], float), np.asarray(y[:k], bool)) for f, y in zip(feats, labels)]
    pairs = [(f, y) for f, y in pairs if len(y) > 1 and y.any() and not y.all()]
    if not pairs:
        raise ValueError("no query has both a correct and a wrong candidate: nothing to fit")
    allf = np.concatenate([f for f, _ in pairs])
    mean, std = allf.mean(0), allf.std(0)
    std = np.where(std > 1e-9, std, 1.0)
    torch.manual_seed(seed)
    xs = [torch.as_tensor((f - mean) / std, dtype=torch.float64) for f, _ in pairs]
    ys = [torch.as_tensor(y) for _, y in pairs]
    w = torch.zeros(allf.shape[1], dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([w], max_iter=steps, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = sum(-(torch.logsumexp((x @ w)[y], 0) - torch.logsumexp(x @ w, 0)) for x, y in zip(xs, ys)) / len(xs)
        loss = loss + l2 * (w * w).sum()
        loss.backward()
        return loss

    opt.step(closure)
    return RouteRanker(w.detach().numpy().copy(), mean, std, k, ROUTE_FEATURES, {"queries": len(pairs)})


__all__ = ["ROUTE_FEATURES", "RouteRanker", "fit_ranker", "route_features", "transition_table"]
