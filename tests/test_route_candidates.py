"""k cheapest routes (Yen on the junction-state graph), the labelled strand search and the route ranker."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from planning_graphs import E_LAD_D, E_LAD_P, E_LCX_D, E_LCX_P, E_LM, crossing_graph, make_graph
from test_planners import SRC, TGT, TRUE_EDGES, crossing_scores

from angionav.planning import PlanningError, plan_route
from angionav.planning.planners import plan_routes
from angionav.planning.ranking import ROUTE_FEATURES, RouteRanker, fit_ranker, route_features
from angionav.planning.routing_graph import SearchGraph, prepare
from angionav.planning.search import _transition_moves, strand_search, transition_search, transition_search_k


def _search_graph(graph, target=TGT):
    routing = prepare(graph)
    src, tgt = routing.snap(SRC, 5.0, "source"), routing.snap(target, 5.0, "target")
    sg = SearchGraph(routing, [src, tgt])
    return sg, *sg.point_nodes


def _all_loopless_costs(sg, s, t, piece_cost, transition_cost) -> list[float]:
    """Every route of the state graph with no repeated state, by depth-first enumeration (independent of Yen)."""
    neighbours, is_goal = _transition_moves(sg, t, piece_cost, transition_cost)
    out = []

    def walk(state, seen, cost):
        if is_goal(state):
            out.append(cost)
            return
        for nxt, step in neighbours(state):
            if nxt not in seen and np.isfinite(step):
                walk(nxt, seen | {nxt}, cost + step)

    start = (-1, s, -1)
    walk(start, {start}, 0.0)
    return sorted(out)


def ladder_graph():
    """A ladder with two rungs between an ostium (0) and an end (7): several loopless routes and loops."""
    nodes = [(2, 32), (12, 32), (22, 20), (22, 44), (36, 20), (36, 44), (48, 32), (60, 32)]
    edges = [
        (0, 1, []),
        (1, 2, []),
        (1, 3, []),
        (2, 3, []),
        (2, 4, []),
        (3, 5, []),
        (4, 5, []),
        (4, 6, []),
        (5, 6, []),
        (6, 7, []),
    ]
    return make_graph(nodes, edges)


@pytest.mark.parametrize("graph_fn", [crossing_graph, ladder_graph])
def test_k_best_costs_equal_exhaustive_enumeration(graph_fn):
    graph = graph_fn()
    routing = prepare(graph)
    end = tuple(graph.node_rc[int(np.argmax(graph.node_rc[:, 0]))])
    sg = SearchGraph(routing, [routing.snap(SRC, 5.0, "source"), routing.snap(end, 5.0, "target")])
    s, t = sg.point_nodes

    def piece_cost(p):
        return sg.routing.piece_length(sg.pieces[p]) / 100.0

    def trans(g, a, b):  # an arbitrary asymmetric continuation cost
        return 0.1 + ((3 * a + 7 * b + g) % 5) / 4.0

    exhaustive = _all_loopless_costs(sg, s, t, piece_cost, trans)
    routes = transition_search_k(sg, s, t, piece_cost, trans, k=500)
    assert len(routes) == len(exhaustive) >= 2
    np.testing.assert_allclose([c for _, c in routes], exhaustive, rtol=1e-9)
    best = transition_search(sg, s, t, piece_cost, trans)
    assert routes[0][1] == pytest.approx(best[1])
    assert len({tuple(steps) for steps, _ in routes}) == len(routes)  # all distinct
    assert len(transition_search_k(sg, s, t, piece_cost, trans, k=3)) == min(3, len(exhaustive))


def test_plan_routes_first_is_plan_route_and_costs_do_not_decrease():
    graph, scores = crossing_graph(), crossing_scores()
    one = plan_route(graph, SRC, TGT, planner="gat_transitions", scores=scores)
    many = plan_routes(graph, SRC, TGT, planner="gat_transitions", scores=scores, k=4)
    assert many[0].edges == one.edges == TRUE_EDGES
    assert many[0].cost == pytest.approx(one.cost)
    costs = [r.cost for r in many]
    assert costs == sorted(costs) and len(many) >= 2
    assert many[1].edges != many[0].edges
    # The shortcut that switches vessel at the crossing is a later, costlier candidate.
    assert [E_LM, E_LCX_P, E_LAD_D] in [r.edges for r in many[1:]]


def test_k_best_needs_a_transition_planner():
    with pytest.raises(ValueError, match="transition-search planner"):
        plan_routes(crossing_graph(), SRC, TGT, planner="dijkstra", k=3)


def test_strand_search_keeps_its_vessel_through_the_crossing():
    """Labels = vessel ids: the LAD may branch from the left main only at the bifurcation (group 0)."""
    graph = crossing_graph()
    sg, s, t = _search_graph(graph)
    vessel = {E_LM: "LM", E_LAD_P: "LAD", E_LAD_D: "LAD", E_LCX_P: "LCX", E_LCX_D: "LCX"}

    def start(e):
        return [(vessel[e], 0.0)]

    def move(g, a, b, label):
        if vessel[b] == label:
            return [(label, 0.0)]
        return [(vessel[b], 0.0)] if label == "LM" and g == 0 else []

    def length(p):
        return sg.routing.piece_length(sg.pieces[p])

    steps, _ = strand_search(sg, s, t, length, start, move)
    assert [sg.pieces[p].parent for p, _, _ in steps] == TRUE_EDGES
    # Shortest length alone takes the LCX and switches at the crossing.
    free = strand_search(sg, s, t, length, start, lambda g, a, b, label: [(label, 0.0)])
    assert [sg.pieces[p].parent for p, _, _ in free[0]] == [E_LM, E_LCX_P, E_LAD_D]
    # A route must end on the LCX: it goes there straight on.
    ends = strand_search(sg, s, t, length, start, move, accept=lambda label: label == "LCX")
    assert ends is None  # the LCX does not reach the LAD's end


def test_route_features_separate_the_switch_from_the_straight_route():
    graph, scores = crossing_graph(), crossing_scores()
    cands = plan_routes(graph, SRC, TGT, planner="gat_transitions", scores=scores, k=4)
    feats = route_features(cands, graph, scores, {})
    assert feats.shape == (len(cands), len(ROUTE_FEATURES))
    col = ROUTE_FEATURES.index("max_neg_log_q")
    switch = [r.edges for r in cands].index([E_LM, E_LCX_P, E_LAD_D])
    assert feats[switch, col] > feats[0, col]
    assert feats[0, ROUTE_FEATURES.index("rank")] == 0.0


def test_fit_ranker_learns_a_separating_feature(tmp_path):
    rng = np.random.default_rng(0)
    feats, labels = [], []
    for _ in range(60):
        f = rng.normal(size=(4, len(ROUTE_FEATURES)))
        good = int(rng.integers(4))
        f[good, 3] -= 3.0  # the correct candidate has the lowest continuation cost
        feats.append(f)
        labels.append([i == good for i in range(4)])
    ranker = fit_ranker(feats, labels, k=4, l2=1e-3)
    assert ranker.weights[3] < 0
    assert sum(ranker.choose(f) == y.index(True) for f, y in zip(feats, labels)) >= 55
    ranker.save(tmp_path / "r.json")
    again = RouteRanker.load(tmp_path / "r.json")
    np.testing.assert_allclose(again.score(feats[0]), ranker.score(feats[0]))
    with pytest.raises(ValueError, match="nothing to fit"):
        fit_ranker([np.zeros((2, len(ROUTE_FEATURES)))], [[True, True]], k=2)


def _ranker(feature: str, weight: float, k: int = 4) -> RouteRanker:
    w = np.zeros(len(ROUTE_FEATURES))
    w[ROUTE_FEATURES.index(feature)] = weight
    return RouteRanker(w, np.zeros(len(w)), np.ones(len(w)), k)


def test_gat_ranked_returns_the_rankers_choice():
    graph, scores = crossing_graph(), crossing_scores()
    first = plan_route(graph, SRC, TGT, planner="gat_ranked", scores=scores, ranker=_ranker("rank", -1.0))
    assert first.edges == TRUE_EDGES and first.planner == "gat_ranked"
    worst = plan_route(graph, SRC, TGT, planner="gat_ranked", scores=scores, ranker=_ranker("max_neg_log_q", 1.0))
    assert worst.edges == [E_LM, E_LCX_P, E_LAD_D]  # a ranker that likes unlikely continuations takes the switch
    with pytest.raises(PlanningError, match="route ranker"):
        plan_route(graph, SRC, TGT, planner="gat_ranked", scores=scores)
    # The chosen route is smoothed as gat_transitions smooths its own (only the returned routes are).
    from angionav.planning.planners import plan_routes
    from angionav.planning.smoothing import smooth_path

    for sigma in (2.0, 4.0):
        both = plan_routes(
            graph, SRC, TGT, planner="gat_ranked", scores=scores, ranker=_ranker("rank", -1.0), k=2,
            smoothing_sigma_px=sigma,
        )  # fmt: skip
        plain = plan_routes(graph, SRC, TGT, planner="gat_transitions", scores=scores, k=2, smoothing_sigma_px=sigma)
        for got, want in zip(both, plain):
            np.testing.assert_allclose(got.smoothed_path, want.smoothed_path)
            np.testing.assert_allclose(got.smoothed_path, smooth_path(got.pixel_path, graph.mask, sigma))


def test_gat_ranked_options_are_valid_planner_options():
    from omegaconf import OmegaConf

    from angionav.config import conf_dir
    from angionav.settings import check_planner_options

    cfg = OmegaConf.load(conf_dir() / "planner" / "gat_ranked.yaml")
    check_planner_options(cfg.name, dict(cfg.options))
    with pytest.raises(Exception, match="unknown planner option"):
        check_planner_options("gat_ranked", {"ranker": 1.0})


def test_reasoner_loads_the_route_ranker_beside_its_weights(tmp_path):
    import shutil

    from angionav.errors import RunError
    from angionav.reasoning.loading import RANKER_FILE, Reasoner

    folder = tmp_path / "gat"
    shutil.copytree(Path(__file__).resolve().parents[1] / "models" / "phantom_gat", folder)
    (folder / RANKER_FILE).unlink(missing_ok=True)
    assert Reasoner.from_run(folder).ranker is None
    _ranker("rank", -1.0, k=3).save(folder / RANKER_FILE)
    assert Reasoner.from_run(folder).ranker.k == 3
    (folder / RANKER_FILE).write_text("{not json")
    with pytest.raises(RunError, match=RANKER_FILE):
        Reasoner.from_run(folder)


def test_table3_refuses_gat_ranked_without_a_ranker():
    from angionav.evaluation.table3 import PlanningRequestError, Variant, run_cases
    from angionav.reasoning.gat import GATReasoner
    from angionav.reasoning.loading import Reasoner

    bare = Reasoner(net=GATReasoner().eval())
    with pytest.raises(PlanningRequestError, match="route_ranker.json"):
        run_cases([], Variant("", ["gat_ranked"], True, None, None, bare))


def test_pipeline_refuses_gat_ranked_without_a_ranker():
    from angionav.errors import ConfigError
    from angionav.pipeline import Pipeline
    from angionav.reasoning.gat import GATReasoner
    from angionav.reasoning.loading import Reasoner

    with pytest.raises(ConfigError, match="route_ranker.json"):
        Pipeline(None, {}, Reasoner(net=GATReasoner().eval()), planner="gat_ranked")
