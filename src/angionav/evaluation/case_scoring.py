"""How one route is judged against one case: Table III's per-case scorers and measures.

Each scorer of :data:`SCORERS` is a function of ``(case, inputs, route_rc) -> bool`` (image pixels, row / col):
topological success and two-sided arrival (primary; ``evaluation.route_metrics``) and the older pixel metrics
(``planning.metrics``). :func:`route_measures` computes the primary ones, the vessel walk and the per-junction
transitions of a route at once; :func:`pixel_cost_route` gives the search of a ceiling or of the random walk.
A case's truth (its vessel chain, the chains that end at its target, its phantom sample) is cached by case.
``evaluation.table3`` runs every case and counts these over the cases.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from angionav.evaluation.route_metrics import (
    ChainVessel,
    RouteTruth,
    graph_clusters,
    join_ends,
    junction_transitions,
    off_route_pixel_costs,
    phantom_truth,
    radius_along,
    random_pixel_costs,
    topological_success,
    truth_from_polyline,
    two_sided_arrival,
    vessel_walk,
)
from angionav.evaluation.route_metrics import point_chains as chains_to
from angionav.planning.cases import Case, CaseInputs
from angionav.planning.metrics import densify, disambiguation_success, path_labels, target_arrival

CEILINGS = ("ceiling_node", "ceiling_state", "ceiling_crossing")
"""The exact (uncapped) ceilings of the graph representations: node states, (node, incoming edge) states, and
those states on the crossing-aware clusters."""
KINDS = ("crossing-x", "crossing-side", "bifurcation", "other")
"""Junction cluster kinds of the per-junction transition accuracy."""


def _labels(inputs: CaseInputs) -> np.ndarray:
    # Without a label map vessel labels are unknown: on-route crossings are judged by the true route alone.
    return inputs.label_map if inputs.label_map is not None else np.full(inputs.image.shape, -1, np.int64)


def disambiguation(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> bool:
    return bool(
        disambiguation_success(
            route_rc, _labels(inputs), case.crossings, set(case.route_labels), case.related_pairs(), case.true_route_rc
        )
    )


def arrival(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> bool:
    return bool(target_arrival(route_rc, case.true_route_rc, case.target_rc))


_TRUTH: dict[str, Any] = {}
_CHAINS: dict[str, Any] = {}
_SAMPLES: dict[tuple, Any] = {}


def phantom_sample(case: Case):
    """The PhantomSample of a phantom case (the last few kept: the cases of one image share it)."""
    import json

    from angionav.data.phantom.generate import generate_phantom

    config = case.meta.get("phantom_config")
    key = (case.image, json.dumps(config, sort_keys=True))
    if key not in _SAMPLES:
        while len(_SAMPLES) >= 4:
            _SAMPLES.pop(next(iter(_SAMPLES)))
        _SAMPLES[key] = generate_phantom(int(case.image.split(":", 1)[1]), config)
    return _SAMPLES[key]


def case_truth(case: Case, inputs: CaseInputs):
    """The RouteTruth of a case (cached by case id): a phantom case's vessel chain from its 3D truth, any other
    case's from its true-route polyline cut into label runs (label map) with the mask's radius."""
    if case.id not in _TRUTH:
        if len(_TRUTH) > 64:
            _TRUTH.clear()
        if case.image.startswith("phantom:"):
            _TRUTH[case.id] = phantom_truth(case, phantom_sample(case))
        else:
            path = densify(case.true_route_rc, 1.0)
            labels = path_labels(path, _labels(inputs))
            mask = inputs.mask if inputs.mask is not None else np.ones(inputs.image.shape, bool)
            _TRUTH[case.id] = truth_from_polyline(path, labels, radius_along(path, mask), case.target_rc)
    return _TRUTH[case.id]


def point_chains(case: Case):
    """The chains of a phantom case's 3D tree that end at its target pixel (``route_metrics.point_chains``; cached
    by case id), or None for a case without a 3D tree (ARCADE, user cases)."""
    if not case.image.startswith("phantom:") or not case.route_labels:
        return None
    if case.id not in _CHAINS:
        if len(_CHAINS) > 64:
            _CHAINS.clear()
        _CHAINS[case.id] = chains_to(phantom_sample(case), int(case.route_labels[0]), case.target_rc)
    return _CHAINS[case.id]


def _joined(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> np.ndarray:
    return route_rc if inputs.mask is None else join_ends(route_rc, case.source_rc, case.target_rc, inputs.mask)


def topological(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> bool:
    """Topological path success (``evaluation.route_metrics``), route ends joined through the lumen."""
    return bool(topological_success(_joined(case, inputs, route_rc), case_truth(case, inputs)).success)


def arrival_two_sided(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> bool:
    """Two-sided arrival (``evaluation.route_metrics``): reaches the target, 90 % precision and 90 % recall."""
    return bool(two_sided_arrival(_joined(case, inputs, route_rc), case_truth(case, inputs))["arrival"])


Scorer = Callable[[Case, CaseInputs, np.ndarray], bool]
MEASURED: dict[str, Scorer] = {"topological": topological, "arrival_two_sided": arrival_two_sided}
"""Scorers that ``run_cases`` takes from one ``route_measures`` call per route (same definitions, computed once)."""
SCORERS: dict[str, Scorer] = {
    "topological": topological,
    "arrival_two_sided": arrival_two_sided,
    "disambiguation": disambiguation,
    "arrival": arrival,
}
"""Table III's counted metrics: topological path success and two-sided arrival (primary; definitions in
``evaluation.route_metrics``), the older pixel metrics disambiguation and arrival (secondary, ``planning.metrics``);
a route that failed counts False for all."""


def oracle_scores(case: Case, inputs: CaseInputs, graph):
    """GraphScores from the ground-truth graph labels of a phantom or ARCADE case (see ``label_scores``)."""
    from angionav.planning.scores import label_scores

    if case.image.startswith("phantom:"):
        from angionav.graph.labels import label_phantom

        return label_scores(label_phantom(graph, phantom_sample(case)))
    if inputs.label_map is None:
        raise ValueError(f"case {case.id} has no label map: no ground-truth scores")
    from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT
    from angionav.graph.labels import label_arcade

    return label_scores(label_arcade(graph, inputs.label_map, SYNTAX_NAMES, SYNTAX_PARENT))


def _seed_of(case_id: str) -> int:
    import hashlib

    return int(hashlib.sha1(case_id.encode()).hexdigest()[:8], 16)


def pixel_cost_route(method: str, case: Case, inputs: CaseInputs) -> Callable:
    """The pipeline's ``route_fn`` of a random walk or a ceiling: ``plan_with_pixel_costs`` on the pipeline's
    graph with random edge weights (``random_walk``, seeded by the case id) or the uncapped off-route pixel costs
    (the ceilings: 1 per skeleton pixel farther than r + 4 px from the true route, 1e-3 on it; a long, wholly wrong
    edge costs more than a short one)."""
    from angionav.planning.planners import plan_with_pixel_costs

    if method not in ("random_walk", *CEILINGS):
        raise ValueError(f"'{method}' is not a pixel-cost method")

    def route(graph, source_rc, target_rc, snap_tolerance_px):
        if method == "random_walk":
            costs, search, clusters = random_pixel_costs(graph.edge_paths, _seed_of(case.id)), "node", "graph"
        else:
            costs = off_route_pixel_costs(graph.edge_paths, graph_truth(case, inputs, graph))
            search = "node" if method == "ceiling_node" else "transition"
            clusters = "crossing" if method == "ceiling_crossing" else "graph"
        return plan_with_pixel_costs(
            graph, source_rc, target_rc, costs, search=search, snap_tolerance_px=snap_tolerance_px, clusters=clusters
        )

    return route


def cluster_kinds(graph, sample, tags: list[dict] | None = None) -> dict[int, str]:
    """group index -> "bifurcation", "crossing-x", "crossing-side" or "other" from the phantom's truth
    (``graph.labels.label_phantom`` node types; a crossing group takes the type of the nearest crossing tag)."""
    from angionav.graph.labels import BIFURCATION_TYPE, CROSSING_TYPE, label_phantom

    lab = label_phantom(graph, sample)
    out = {}
    centres = np.array([c.rc for c in sample.crossings]).reshape(-1, 2)
    for g, grp in enumerate(graph.groups):
        t = int(lab.node_type[grp.nodes[0]])
        if t == CROSSING_TYPE and len(centres):
            rc = graph.node_rc[grp.nodes].mean(0)
            near = int(np.argmin(np.linalg.norm(centres - rc, axis=1)))
            kind = tags[near]["type"] if tags else "x"
            out[g] = "crossing-x" if kind == "x" else "crossing-side"
        elif t == BIFURCATION_TYPE:
            out[g] = "bifurcation"
        else:
            out[g] = "other"
    return out


def _graph_scale(inputs: CaseInputs, graph) -> float:
    return float((np.asarray(graph.shape, float) / np.asarray(inputs.image.shape, float)).mean())


def route_measures(case: Case, inputs: CaseInputs, route_rc: np.ndarray | None, graph, kinds=None) -> dict:
    """Topological success, two-sided arrival (reached, precision, recall) of a route (image pixels, ends already
    joined), its vessel walk (phantom cases; None for others) and its per-junction transitions at the clusters of
    ``graph`` that the true route passes (``j_<kind>_n`` / ``j_<kind>_ok``; ``kinds``: group -> kind, default
    "other")."""
    out: dict[str, Any] = {f"j_{k}_{x}": 0 for k in KINDS for x in ("n", "ok")}
    if case.true_route_rc is None:
        return {
            **out,
            "topological": False,
            "vessel_walk": None,
            "arrival_two_sided": False,
            "reached": False,
            "precision": 0.0,
            "recall": 0.0,
        }
    truth = case_truth(case, inputs)
    arr = two_sided_arrival(route_rc, truth)
    chains = point_chains(case)
    out.update(
        topological=bool(topological_success(route_rc, truth).success),
        vessel_walk=None if chains is None else vessel_walk(route_rc, chains, case.target_rc),
        arrival_two_sided=bool(arr["arrival"]),
        reached=bool(arr["reached"]),
        precision=round(float(arr["precision"]), 4),
        recall=round(float(arr["recall"]), 4),
    )
    if graph is not None:
        truth_g = graph_truth(case, inputs, graph)
        route_g = None if route_rc is None else np.asarray(route_rc, np.float64) * _graph_scale(inputs, graph)
        for j in junction_transitions(route_g, truth_g, graph_clusters(graph, truth_g, kinds)):
            out[f"j_{j['kind']}_n"] += 1
            out[f"j_{j['kind']}_ok"] += int(j["correct"])
    return out


def graph_truth(case: Case, inputs: CaseInputs, graph):
    """The case's RouteTruth in the graph's pixel grid (the pipeline builds the graph on the image's own grid
    for ground-truth masks; a segmenter's grid is scaled)."""
    truth = case_truth(case, inputs)
    scale = np.asarray(graph.shape, float) / np.asarray(inputs.image.shape, float)
    if np.allclose(scale, 1.0):
        return truth
    s = float(scale.mean())
    chain = [
        ChainVessel.from_polyline(
            v.label, v.points_rc * scale, v.radius_px * s, None if v.branch_arc is None else v.branch_arc * s
        )
        for v in truth.chain
    ]
    return RouteTruth(chain, truth.target_rc * scale, truth.path_rc * scale, truth.radius_px * s)
