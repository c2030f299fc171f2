"""``plan_route``: the four planners over one vessel graph, each ending with the smoothing step.

Planners (costs are unitless; lengths are divided by the image diagonal in graph units):

* ``dijkstra``: shortest path by arc length on the skeleton graph (the paper's first baseline).
* ``heuristic``: transition search with the explicit rules of ``heuristic.JunctionRules`` (direction
  continuity, diameter consistency, crossing tests) plus ``length_weight`` * normalised length.
* ``gat``: the paper's method: shortest path on ``-log p_ij`` (a split edge pays its length fraction),
  plus optional geometric priors as additive edge costs: ``curvature_weight * theta_ij`` (rad) and
  ``diameter_prior_weight * |log(d_ij / median d)|``, and ``length_weight`` * normalised length.
* ``gat_transitions``: search over (junction, incoming edge) states paying ``-log q(group, a, b)`` per
  continuation, plus ``edge_weight * -log p_ij`` and ``length_weight`` * normalised length.
* ``gat_ranked``: the ``ranker.k`` cheapest ``gat_transitions`` routes, and of those the one a route ranker
  (``planning.ranking.RouteRanker``, fitted to the GAT's scores) scores highest: route-level evidence (widths
  along the route, turns across bands, junctions passed twice) that no single continuation score sees.
* ``gat_verified``: the ``verifier.k`` cheapest ``gat_transitions`` routes, and of those the one a route verifier
  (``planning.verifier.RouteVerifier``) scores highest: a 1D convolution over the image evidence sampled along
  each candidate (attenuation, widths, turns, junctions), plus the ranker's route features.
* ``crossing_aware``: search over (junction, incoming edge) states on the crossing-aware clusters of
  ``graph.crossings`` (long bridges of shallow crossings and merged bands joined into one cluster, arms paired
  into through-paths by a maximum-weight matching). At a cluster called a crossing, leaving by any arm but the
  incoming arm's partner costs ``crossing_penalty``; elsewhere continuations are free (the target decides at a
  bifurcation; ``turn_weight`` adds a cost per radian of turn there); pieces cost their normalised length.
  It needs no model scores (``scores`` is ignored).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from angionav.graph.types import VesselGraph
from angionav.planning.errors import PlanningError
from angionav.planning.heuristic import JunctionRules
from angionav.planning.routing_graph import SearchGraph, prepare
from angionav.planning.scores import GraphScores
from angionav.planning.search import Step, node_search, transition_search, transition_search_k
from angionav.planning.smoothing import smooth_path

PLANNERS = (
    "dijkstra",
    "heuristic",
    "gat",
    "gat_transitions",
    "gat_ranked",
    "gat_verified",
    "crossing_aware",
    "route_map",
)
CROSSING_CLUSTERS = {"straight_deg": 30.0, "band_min_length": 0.7}
"""``crossing_aware``'s cluster settings (chosen on phantom training seeds 0-59, 82 crossing cases)."""
_EPS = 1e-6


@dataclass
class PlannedRoute:
    """A planned route.

    Attributes:
        planner: planner name; cost: total search cost (unitless, planner-specific).
        nodes: key nodes passed, in order (virtual split points excluded).
        edges: graph edges traversed, in order (a split edge appears once per traversal).
        pixel_path: (K, 2) int skeleton pixels (row, col) from the snapped source to the snapped target.
        smoothed_path: (M, 2) float (row, col) continuous trajectory inside the mask.
        length: arc length of ``pixel_path`` in graph units (mm when spacing is known, else px).
        decisions: one dict per junction group passed: group, rc (mean (row, col) of its nodes), edge_in,
            edge_out, probability (model continuation or edge probability, None without scores),
            is_crossing_predicted (node-type head when scored, else the crossing rule).
        source_snap_px, target_snap_px: distance (px) from the given points to the snapped pixels.
        choice_probability: ``gat_ranked`` / ``gat_verified``: the chooser's probability for this route among its
            candidates (the softmax of its scores: the conditional logit it was fitted as; the verifier's divided
            by its fitted ``temperature`` first); None for the other planners. README, "Route choice probability":
            how often routes at each probability were right on validation cases.
    """

    planner: str
    cost: float
    nodes: list[int]
    edges: list[int]
    pixel_path: np.ndarray
    smoothed_path: np.ndarray
    length: float
    decisions: list[dict] = field(default_factory=list)
    source_snap_px: float = 0.0
    target_snap_px: float = 0.0
    choice_probability: float | None = None


def concat_routes(legs: Sequence[PlannedRoute]) -> PlannedRoute:
    """One route through the legs' ends, in order (a route planned through via points leg by leg): paths,
    nodes, edges and decisions joined (a point or node shared by two legs kept once), costs and lengths summed;
    ``choice_probability`` the product of the legs' (each leg chosen among its own candidates), None when any is."""
    if not legs:
        raise ValueError("no legs to join")

    def joined(parts):
        out = [np.asarray(parts[0])]
        for part in parts[1:]:
            part = np.asarray(part)
            same = len(out[-1]) and len(part) and np.array_equal(out[-1][-1], part[0])
            out.append(part[1:] if same else part)
        return np.concatenate(out)

    nodes: list[int] = []
    for leg in legs:
        nodes += leg.nodes[1:] if nodes and leg.nodes and leg.nodes[0] == nodes[-1] else leg.nodes
    probs = [leg.choice_probability for leg in legs]
    return PlannedRoute(
        planner=legs[0].planner,
        cost=float(sum(leg.cost for leg in legs)),
        nodes=nodes,
        edges=[e for leg in legs for e in leg.edges],
        pixel_path=joined([leg.pixel_path for leg in legs]),
        smoothed_path=joined([leg.smoothed_path for leg in legs]),
        length=float(sum(leg.length for leg in legs)),
        decisions=[d for leg in legs for d in leg.decisions],
        source_snap_px=legs[0].source_snap_px,
        target_snap_px=legs[-1].target_snap_px,
        choice_probability=None if any(p is None for p in probs) else float(np.prod(probs)),
    )


def _edge_costs(
    graph: VesselGraph, scores: GraphScores | None, planner: str, curvature_weight: float, diameter_weight: float
) -> np.ndarray:
    """(E,) per-edge cost of the GAT planners before length scaling."""
    if scores is None:
        raise PlanningError(f"planner '{planner}' needs model scores (scores=score_graph(model, graph, data))")
    p = np.clip(np.asarray(scores.edge_prob, dtype=np.float64), _EPS, 1 - _EPS)
    if len(p) != graph.num_edges:
        raise ValueError(f"scores cover {len(p)} edges but the graph has {graph.num_edges}")
    cost = -np.log(p) if scores.edge_cost is None else np.asarray(scores.edge_cost, dtype=np.float64)
    if curvature_weight:
        cost = cost + curvature_weight * graph.edge_features["turning_angle"]
    if diameter_weight:
        d = np.maximum(graph.edge_features["diameter"], _EPS)
        cost = cost + diameter_weight * np.abs(np.log(d / np.median(d)))
    return cost


def _transition_cost_fn(scores: GraphScores):
    memo = scores._memo.setdefault("neg_log_q", {})  # the same continuations recur in every query on a graph

    def cost(group: int, a: int, b: int) -> float:
        key = (group, a, b)
        if key not in memo:
            q = scores.transition_prob.get(key)
            if q is None:
                raise ValueError(f"scores have no continuation probability for group {group}, edges {a} -> {b}")
            memo[key] = -float(np.log(np.clip(q, _EPS, 1 - _EPS)))
        return memo[key]

    return cost


def crossing_routing(graph: VesselGraph, **cluster_kwargs):
    """(RoutingGraph over the crossing-aware clusters of ``graph``, CrossingClusters), cached with the graph."""
    from angionav.graph.crossings import crossing_clusters, with_clusters
    from angionav.planning.routing_graph import RoutingGraph

    base = prepare(graph)
    key = ("crossing-clusters", tuple(sorted(cluster_kwargs.items())))
    if key not in base.rules_cache:
        cc = crossing_clusters(graph, **cluster_kwargs)
        base.rules_cache[key] = (RoutingGraph(with_clusters(graph, cc)), cc)
    return base.rules_cache[key]


def _crossing_cost_fn(cc, penalty: float, rules: JunctionRules | None = None, turn_weight: float = 0.0):
    def cost(group: int, a: int, b: int) -> float:
        partner = cc.partner.get(group)
        if partner is None:
            return turn_weight * rules.turns(group)[(a, b)] if turn_weight and rules is not None else 0.0
        return 0.0 if partner.get(a) == b else penalty

    return cost


def _component_summary(sg: SearchGraph, labels: np.ndarray, node: int) -> str:
    """'N px, x a..b, y c..d' for the component holding ``node``."""
    members = set(np.flatnonzero(labels == labels[node]).tolist())
    pix = [sg.routing.pixels(pc, True) for pc in sg.pieces if pc.u in members]
    pts = np.concatenate(pix) if pix else np.zeros((1, 2), dtype=int)
    pts = np.unique(pts, axis=0)
    (r0, c0), (r1, c1) = pts.min(0), pts.max(0)
    return f"{len(pts)} px, x {c0}..{c1}, y {r0}..{r1}"


def _assemble(
    sg: SearchGraph, steps: list[Step], rules: JunctionRules, scores: GraphScores | None, planner: str
) -> tuple[list[int], list[int], np.ndarray, list[dict]]:
    """Nodes, edges, pixel path and junction decisions of a route given as directed pieces."""
    graph, routing = sg.routing.graph, sg.routing
    nodes, edges, chunks = [], [], []
    for p, a, b in steps:
        pc = sg.pieces[p]
        forward = (pc.u == a and pc.v == b) if pc.u != pc.v else True
        px = routing.pixels(pc, forward)
        chunks.append(px if not chunks else px[1:])
        if not edges or edges[-1] != pc.parent or (a < graph.num_nodes):
            edges.append(pc.parent)
        for n in (a, b):
            if n < graph.num_nodes and (not nodes or nodes[-1] != n):
                nodes.append(n)
    decisions, i = [], 0
    while i < len(steps):
        g = sg.group_of(steps[i][2])
        if g < 0 or i + 1 >= len(steps):
            i += 1
            continue
        j = i + 1
        while j < len(steps) and sg.pieces[steps[j][0]].parent in routing.groups[g].internal_edges:
            j += 1
        if j >= len(steps):
            break
        e_in, e_out = sg.pieces[steps[i][0]].parent, sg.pieces[steps[j][0]].parent
        prob, crossing = None, rules.is_crossing(g)
        if scores is not None:
            prob = (
                scores.transition_prob.get((g, e_in, e_out))
                if planner == "gat_transitions"
                else float(scores.edge_prob[e_out])
            )
            pc_cross = scores.crossing_probability(routing.groups[g].nodes)
            crossing = crossing if pc_cross is None else pc_cross > 0.5
        rc = graph.node_rc[routing.groups[g].nodes].mean(0)
        decisions.append(
            dict(
                group=g,
                rc=(float(rc[0]), float(rc[1])),
                edge_in=int(e_in),
                edge_out=int(e_out),
                probability=None if prob is None else float(prob),
                is_crossing_predicted=bool(crossing),
            )
        )
        i = j
    pixel_path = np.concatenate(chunks).astype(np.int64) if chunks else np.zeros((0, 2), dtype=np.int64)
    return nodes, edges, pixel_path, decisions


def plan_routes(
    graph: VesselGraph,
    source_rc: tuple[float, float],
    target_rc: tuple[float, float],
    planner: str = "dijkstra",
    scores: GraphScores | None = None,
    snap_tolerance_px: float = 15.0,
    length_weight: float = 1.0,
    angle_weight: float = 0.25,
    diameter_weight: float = 2.0,
    straight_deg: float = 40.0,
    curvature_weight: float = 0.0,
    diameter_prior_weight: float = 0.0,
    edge_weight: float = 1.0,
    smoothing_sigma_px: float = 2.0,
    crossing_penalty: float = 2.0,
    pairing_straight_deg: float = CROSSING_CLUSTERS["straight_deg"],
    band_min_length: float = CROSSING_CLUSTERS["band_min_length"],
    turn_weight: float = 0.0,
    gap_cost_factor: float = 1.0,
    k: int = 1,
    ranker=None,
    verifier=None,
    image: np.ndarray | None = None,
) -> list[PlannedRoute]:
    """The ``k`` cheapest routes from ``source_rc`` to ``target_rc`` (pixel (row, col)) on ``graph``, cheapest first
    (fewer when the graph has fewer; ``plan_route`` takes the first).

    Both points snap to the nearest centreline pixel (an edge may be split there virtually).

    Args:
        planner: one of PLANNERS. scores: GraphScores, required by ``gat`` and ``gat_transitions``; ``route_map``
            needs its ``pixel_cost`` (a route map's, ``reasoning.route_map``) and takes the cheapest route over
            (node, incoming edge) states on them (``plan_with_pixel_costs``; the other options do not apply).
        snap_tolerance_px: largest allowed distance (px) from a point to the centreline.
        length_weight: weight of arc length / image diagonal (all planners but ``dijkstra``, whose cost is
            the length itself). angle_weight, diameter_weight, straight_deg: heuristic rules (see
            ``heuristic``; defaults chosen on phantom validation seeds 50000+). curvature_weight,
            diameter_prior_weight: ``gat`` priors on theta_ij and |log(d_ij / median d)|. edge_weight: weight
            of -log p_ij in ``gat_transitions``.
        smoothing_sigma_px: Gaussian scale of the smoothing step (px).
        crossing_penalty, pairing_straight_deg, band_min_length, turn_weight: ``crossing_aware``: cost of
            leaving a crossing by a non-partner arm (in image diagonals of length), the largest turn of a
            through-path and the band length test of ``graph.crossings.crossing_clusters`` (``straight_deg``,
            ``band_min_length``), and cost per radian of turn at clusters that are not crossings.
        gap_cost_factor: an edge's length over gap or extension pixels (``graph.edge_attrs["gap_length"]``,
            see ``angionav.graph.gaps``) costs this many times a vessel's (1: no extra cost).
        k: how many routes; k > 1 needs a transition-search planner (``heuristic``, ``gat_transitions``,
            ``crossing_aware``: ``search.transition_search_k``, Yen's loopless routes on the state graph).
        ranker: the ``planning.ranking.RouteRanker`` of ``gat_ranked`` (required there; its ``k`` candidates are
            ranked and the chosen one comes first).
        verifier, image: the ``planning.verifier.RouteVerifier`` of ``gat_verified`` and the image on the graph's
            grid (both required there; the chosen of its ``verifier.k`` candidates comes first).

    Raises:
        PlanningError: a point is beyond the tolerance, the points lie on different components (message
            names both), or no route satisfies the planner's rules.
        ValueError: unknown planner.
    """
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner '{planner}'; valid planners: {', '.join(PLANNERS)}")
    if planner == "route_map":  # the ceiling's search on the route map's pixel costs
        if scores is None or scores.pixel_cost is None:
            raise PlanningError("planner 'route_map' needs a route map's pixel costs (a route model: route_run=...)")
        if k > 1:
            raise ValueError("k > 1 needs a transition-search planner, not 'route_map'")
        route = plan_with_pixel_costs(
            graph, source_rc, target_rc, scores.pixel_cost, search="transition", snap_tolerance_px=snap_tolerance_px
        )
        route.planner = "route_map"
        return [route]
    if planner in ("gat_ranked", "gat_verified"):  # gat_transitions' options: the candidates are its routes
        options = dict(
            snap_tolerance_px=snap_tolerance_px,
            length_weight=length_weight,
            edge_weight=edge_weight,
            smoothing_sigma_px=smoothing_sigma_px,
            gap_cost_factor=gap_cost_factor,
        )
        return _chosen_first(graph, source_rc, target_rc, planner, scores, ranker, verifier, image, k, options)
    routing = prepare(graph)
    cc = None
    if planner == "crossing_aware":
        routing, cc = crossing_routing(graph, straight_deg=pairing_straight_deg, band_min_length=band_min_length)
    src = routing.snap(source_rc, snap_tolerance_px, "source")
    tgt = routing.snap(target_rc, snap_tolerance_px, "target")
    sg = SearchGraph(routing, [src, tgt])
    s, t = sg.point_nodes
    labels = sg.components()
    if labels[s] != labels[t]:
        raise PlanningError(
            f"source and target lie on different vessel components: source on "
            f"({_component_summary(sg, labels, s)}), target on ({_component_summary(sg, labels, t)})"
        )
    rule_key = (angle_weight, diameter_weight if planner == "heuristic" else 0.0, straight_deg)
    if rule_key not in routing.rules_cache:
        routing.rules_cache[rule_key] = JunctionRules(graph, routing.groups, *rule_key)
    rules = routing.rules_cache[rule_key]
    frac = [routing.piece_length(pc) / max(routing.edge_length[pc.parent], _EPS) for pc in sg.pieces]
    if routing.edge_length.max(initial=0.0) <= 0:
        frac = [1.0] * len(sg.pieces)
    gap_len = graph.edge_attrs.get("gap_length") if graph.edge_attrs else None
    if gap_len is not None and len(gap_len) != len(routing.edge_length):
        gap_len = None  # a rewired routing graph (crossing_aware) has its own edges: no gap surcharge there yet
    extra = (
        [0.0] * len(sg.pieces)
        if gap_len is None or gap_cost_factor == 1.0
        else [(gap_cost_factor - 1.0) * frac[i] * float(gap_len[pc.parent]) for i, pc in enumerate(sg.pieces)]
    )
    norm_len = [(routing.piece_length(pc) + extra[i]) / routing.diag for i, pc in enumerate(sg.pieces)]
    if k > 1 and planner not in ("heuristic", "gat_transitions", "crossing_aware"):
        raise ValueError(f"k > 1 needs a transition-search planner, not '{planner}'")
    search = transition_search if k == 1 else (lambda *a: transition_search_k(*a, k=k))
    if s == t:
        found = ([], 0.0)
    elif planner == "dijkstra":
        found = node_search(sg, s, t, lambda p: routing.piece_length(sg.pieces[p]) + extra[p])
    elif planner == "heuristic":
        found = search(sg, s, t, lambda p: length_weight * norm_len[p], rules.cost)
    elif planner == "gat":
        ec = _edge_costs(graph, scores, planner, curvature_weight, diameter_prior_weight)
        found = node_search(sg, s, t, lambda p: frac[p] * ec[sg.pieces[p].parent] + length_weight * norm_len[p])
    elif planner == "crossing_aware":
        found = search(
            sg,
            s,
            t,
            lambda p: length_weight * norm_len[p],
            _crossing_cost_fn(
                cc, crossing_penalty, JunctionRules(graph, routing.groups) if turn_weight else None, turn_weight
            ),
        )
    else:
        ec = _edge_costs(graph, scores, planner, 0.0, 0.0)
        found = search(
            sg,
            s,
            t,
            lambda p: edge_weight * frac[p] * ec[sg.pieces[p].parent] + length_weight * norm_len[p],
            _transition_cost_fn(scores),
        )
    if k > 1 and s != t:
        found = found or None  # an empty list: no route
    if found is None:
        raise PlanningError(
            f"planner '{planner}' found no route from source (x={source_rc[1]:g}, y={source_rc[0]:g}) "
            f"to target (x={target_rc[1]:g}, y={target_rc[0]:g}) that its rules allow"
        )
    if k == 1 or s == t:
        return [_finish(sg, src, tgt, graph, *found, rules, scores, cc, planner, smoothing_sigma_px)]
    return [_finish(sg, src, tgt, graph, *f, rules, scores, cc, planner, smoothing_sigma_px) for f in found]


def _chosen_first(
    graph, source_rc, target_rc, planner: str, scores, ranker, verifier, image, k: int, options: dict
) -> list[PlannedRoute]:
    """``gat_ranked`` / ``gat_verified``: the ranker's (verifier's) choice among its ``k`` cheapest
    ``gat_transitions`` routes (planned with ``options``) first, then the other candidates, cheapest first; ``k``
    of them."""
    from angionav.planning.ranking import route_features

    model = ranker if planner == "gat_ranked" else verifier
    if model is None:
        what, file = (
            ("route ranker", "route_ranker.json")
            if planner == "gat_ranked"
            else ("route verifier", "route_verifier.pt")
        )
        raise PlanningError(f"planner '{planner}' needs a {what} (a reasoning model with {file})")
    if scores is None:
        raise PlanningError(f"planner '{planner}' needs model scores (scores=score_graph(model, graph, data))")
    if planner == "gat_verified" and image is None:
        raise PlanningError("planner 'gat_verified' needs the image (image=, on the graph's grid)")
    sigma = float(options.get("smoothing_sigma_px", 2.0))  # plan_routes' default
    cands = plan_routes(
        graph,
        source_rc,
        target_rc,
        planner="gat_transitions",
        scores=scores,
        k=max(model.k, 1),
        **{**options, "smoothing_sigma_px": 0.0},  # the chooser reads the skeleton paths: smooth only those returned
    )
    if planner == "gat_ranked":
        s = ranker.score(route_features(cands, graph, scores, scores.transition_geometry))
    else:
        s = verifier.score(cands, graph, scores, image, source_rc, target_rc)
    from angionav.planning.verifier import choice_probabilities

    s = np.asarray(s, dtype=np.float64)
    best = int(np.argmax(s)) if len(s) else 0  # ties: the cheaper, earlier candidate (as the choosers' choose)
    p = choice_probabilities(s, getattr(model, "temperature", 1.0))
    order = [best] + [i for i in range(len(cands)) if i != best]
    chosen = []
    for i in order[: max(k, 1)]:
        route = cands[i]
        route.planner = planner
        route.smoothed_path = smooth_path(route.pixel_path, graph.mask, sigma)
        route.choice_probability = float(p[i]) if len(p) else None
        chosen.append(route)
    return chosen


def _finish(sg, src, tgt, graph, steps, cost, rules, scores, cc, planner, smoothing_sigma_px) -> PlannedRoute:
    """A PlannedRoute from a search's directed pieces."""
    nodes, edges, pixel_path, decisions = _assemble(sg, steps, rules, scores if cc is None else None, planner)
    if cc is not None:
        for d in decisions:
            d["is_crossing_predicted"] = cc.is_crossing(d["group"])
    if len(pixel_path) == 0:
        pixel_path = np.array([src.rc], dtype=np.int64)
    metric = np.asarray(graph.spacing, dtype=np.float64)
    length = float(np.linalg.norm(np.diff(pixel_path, axis=0) * metric, axis=1).sum())
    return PlannedRoute(
        planner=planner,
        cost=float(cost),
        nodes=nodes,
        edges=edges,
        pixel_path=pixel_path,
        smoothed_path=smooth_path(pixel_path, graph.mask, smoothing_sigma_px),
        length=length,
        decisions=decisions,
        source_snap_px=src.distance_px,
        target_snap_px=tgt.distance_px,
    )


def plan_route(
    graph: VesselGraph, source_rc: tuple[float, float], target_rc: tuple[float, float], **options
) -> PlannedRoute:
    """Plan one route from ``source_rc`` to ``target_rc`` (pixel (row, col)) on ``graph``: the cheapest of
    ``plan_routes`` (same keyword options: planner, scores, tolerances, weights)."""
    return plan_routes(graph, source_rc, target_rc, k=1, **options)[0]


def plan_with_pixel_costs(
    graph: VesselGraph,
    source_rc: tuple[float, float],
    target_rc: tuple[float, float],
    pixel_cost: list[np.ndarray],
    search: str = "node",
    snap_tolerance_px: float = 15.0,
    clusters: str = "graph",
) -> PlannedRoute:
    """The cheapest route when every skeleton pixel has its own cost (uncapped, any value >= 0).

    A piece (an edge, or the part of a split edge) costs the sum of ``pixel_cost[e][i]`` over its pixels
    i0 < i <= i1 (each pixel paid once along a route). Used for the ceilings of a graph (pixel cost 1 off the
    true route, a tiny cost on it: the route of least off-route length the graph allows) and the random-walk
    sanity row (a random cost per edge); ``search`` is "node" (states are nodes) or "transition" (states are
    (node, incoming edge), free continuations: a route may pass a junction more than once); ``clusters`` is
    "graph" (the graph's junction groups) or "crossing" (the crossing-aware clusters of ``crossing_aware``, with
    its default settings ``CROSSING_CLUSTERS``).
    """
    if len(pixel_cost) != graph.num_edges:
        raise ValueError(f"pixel_cost covers {len(pixel_cost)} edges but the graph has {graph.num_edges}")
    if search not in ("node", "transition"):
        raise ValueError(f"search must be 'node' or 'transition', got '{search}'")
    routing = prepare(graph) if clusters == "graph" else crossing_routing(graph, **CROSSING_CLUSTERS)[0]
    src = routing.snap(source_rc, snap_tolerance_px, "source")
    tgt = routing.snap(target_rc, snap_tolerance_px, "target")
    sg = SearchGraph(routing, [src, tgt])
    s, t = sg.point_nodes
    if sg.components()[s] != sg.components()[t]:
        raise PlanningError("source and target lie on different vessel components")
    cum = [np.concatenate([[0.0], np.cumsum(np.asarray(c, dtype=np.float64))]) for c in pixel_cost]

    def cost(p: int) -> float:
        pc = sg.pieces[p]
        return float(cum[pc.parent][pc.i1 + 1] - cum[pc.parent][pc.i0 + 1])

    if s == t:
        found = ([], 0.0)
    elif search == "node":
        found = node_search(sg, s, t, cost)
    else:
        found = transition_search(sg, s, t, cost, lambda g, a, b: 0.0)
    if found is None:
        raise PlanningError("no route between source and target")
    steps, total = found
    rules = routing.rules_cache.setdefault(("pixel-cost",), JunctionRules(graph, routing.groups))
    nodes, edges, pixel_path, decisions = _assemble(sg, steps, rules, None, "dijkstra")
    if len(pixel_path) == 0:
        pixel_path = np.array([src.rc], dtype=np.int64)
    metric = np.asarray(graph.spacing, dtype=np.float64)
    length = float(np.linalg.norm(np.diff(pixel_path, axis=0) * metric, axis=1).sum())
    return PlannedRoute(
        planner=f"pixel-cost/{search}",
        cost=float(total),
        nodes=nodes,
        edges=edges,
        pixel_path=pixel_path,
        smoothed_path=pixel_path.astype(np.float64),
        length=length,
        decisions=decisions,
        source_snap_px=src.distance_px,
        target_snap_px=tgt.distance_px,
    )
