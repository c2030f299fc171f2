"""Planners on hand-built graphs where each answer is known."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from planning_graphs import (
    BIF,
    CROSS,
    E_LAD_D,
    E_LAD_P,
    E_LCX_D,
    E_LCX_P,
    E_LM,
    LAD_END,
    OSTIUM,
    crossing_graph,
    make_graph,
)

from angionav.graph.types import JunctionGroup
from angionav.planning import GraphScores, PlanningError, plan_route
from angionav.planning.planners import plan_routes

SRC, TGT = (2, 32), (58, 42)  # ostium and LAD end of crossing_graph
TRUE_EDGES = [E_LM, E_LAD_P, E_LAD_D]
SHORTCUT_EDGES = [E_LM, E_LCX_P, E_LAD_D]


def crossing_scores(straight=0.95, switch=0.05, edge_prob=None) -> GraphScores:
    """Scores a correct model would give crossing_graph: go straight at X (group 1), anything at B (group 0)."""
    q = {}
    ext_b, ext_x = [E_LM, E_LAD_P, E_LCX_P], [E_LAD_P, E_LCX_P, E_LAD_D, E_LCX_D]
    for a in ext_b:
        for b in ext_b:
            if a != b:
                q[(0, a, b)] = 0.5
    straight_pairs = {(E_LAD_P, E_LAD_D), (E_LCX_P, E_LCX_D)}
    for a in ext_x:
        for b in ext_x:
            if a != b:
                q[(1, a, b)] = straight if (a, b) in straight_pairs or (b, a) in straight_pairs else switch
    prob = np.full(5, 0.9) if edge_prob is None else np.asarray(edge_prob, float)
    node_type = np.tile([0.0, 1.0, 0.0], (5, 1))
    node_type[CROSS] = [0.0, 0.1, 0.9]
    return GraphScores(edge_prob=prob, transition_prob=q, node_type_prob=node_type, crossing_class=2)


def test_dijkstra_takes_the_shortcut_through_the_crossing():
    route = plan_route(crossing_graph(), SRC, TGT, planner="dijkstra")
    assert route.edges == SHORTCUT_EDGES
    assert route.nodes == [OSTIUM, BIF, CROSS, LAD_END]
    g = crossing_graph()
    expected = sum(np.linalg.norm(np.diff(g.edge_paths[e], axis=0), axis=1).sum() for e in SHORTCUT_EDGES)
    assert route.length == pytest.approx(expected)
    assert route.cost == pytest.approx(expected)


def test_heuristic_never_turns_at_a_degree4_crossing():
    route = plan_route(crossing_graph(), SRC, TGT, planner="heuristic")
    assert route.edges == TRUE_EDGES
    at_x = [d for d in route.decisions if d["group"] == 1][0]
    assert at_x["is_crossing_predicted"] and (at_x["edge_in"], at_x["edge_out"]) == (E_LAD_P, E_LAD_D)


def test_gat_with_uniform_edge_scores_cannot_tell_straight_from_across():
    # Both routes have three edges of p = 0.9: -log p ties, the length prior picks the shortcut.
    route = plan_route(crossing_graph(), SRC, TGT, planner="gat", scores=crossing_scores())
    assert route.edges == SHORTCUT_EDGES
    assert route.cost == pytest.approx(-3 * np.log(0.9) + route.length / np.hypot(64, 64))


def test_gat_follows_low_edge_probability():
    scores = crossing_scores(edge_prob=[0.9, 0.9, 0.1, 0.9, 0.9])
    assert plan_route(crossing_graph(), SRC, TGT, planner="gat", scores=scores).edges == TRUE_EDGES


def test_gat_transitions_with_correct_scores_passes_the_crossing_straight():
    route = plan_route(crossing_graph(), SRC, TGT, planner="gat_transitions", scores=crossing_scores())
    assert route.edges == TRUE_EDGES
    assert [(d["group"], d["edge_in"], d["edge_out"]) for d in route.decisions] == [
        (0, E_LM, E_LAD_P),
        (1, E_LAD_P, E_LAD_D),
    ]
    assert route.decisions[1]["probability"] == pytest.approx(0.95)
    assert route.decisions[1]["is_crossing_predicted"] and not route.decisions[0]["is_crossing_predicted"]
    expected = -np.log(0.5) - np.log(0.95) - 3 * np.log(0.9) + route.length / np.hypot(64, 64)
    assert route.cost == pytest.approx(expected)


def test_gat_transitions_with_inverted_scores_switches():
    route = plan_route(
        crossing_graph(), SRC, TGT, planner="gat_transitions", scores=crossing_scores(straight=0.05, switch=0.95)
    )
    assert route.edges == SHORTCUT_EDGES


def test_scores_reused_across_queries_plan_as_fresh_ones():
    """GraphScores keep the continuation costs and crossing probabilities a query derived (``_memo``) for the next
    query on the graph: the routes, costs and decisions are those planned with fresh scores."""
    graph, shared = crossing_graph(), crossing_scores()
    for _ in range(2):
        for planner in ("gat_transitions", "gat"):
            for k in (1, 3):
                if planner == "gat" and k > 1:
                    continue
                got = plan_routes(graph, SRC, TGT, planner=planner, scores=shared, k=k)
                want = plan_routes(crossing_graph(), SRC, TGT, planner=planner, scores=crossing_scores(), k=k)
                assert [(r.edges, r.cost, r.decisions) for r in got] == [(r.edges, r.cost, r.decisions) for r in want]
    assert shared._memo  # filled by the first query
    assert shared.crossing_probability([CROSS]) == pytest.approx(0.9)


def test_gat_planners_need_scores():
    with pytest.raises(PlanningError, match="needs model scores"):
        plan_route(crossing_graph(), SRC, TGT, planner="gat")


def test_unknown_planner_lists_valid_names():
    with pytest.raises(ValueError, match="dijkstra, heuristic, gat, gat_transitions"):
        plan_route(crossing_graph(), SRC, TGT, planner="astar")


def test_source_far_from_centreline_is_a_clear_error():
    g = crossing_graph()
    sk = np.argwhere(g.skeleton)
    dist = np.min(np.linalg.norm(sk - np.array([40, 62]), axis=1))
    assert dist > 15
    with pytest.raises(PlanningError, match=rf"source \(x=62, y=40\) is {dist:.1f} px .*tolerance 15 px"):
        plan_route(g, (40, 62), TGT)


def test_disconnected_components_are_named():
    g = make_graph([(5, 5), (5, 30), (40, 10), (40, 50)], [(0, 1, []), (2, 3, [])])
    with pytest.raises(
        PlanningError,
        match=r"different vessel components: source on \(26 px, x 5..30, y 5..5\), "
        r"target on \(41 px, x 10..50, y 40..40\)",
    ):
        plan_route(g, (5, 6), (40, 49))


def test_points_snap_onto_the_middle_of_an_edge():
    g = crossing_graph()
    route = plan_route(g, (31, 9), TGT, planner="dijkstra")
    path = g.edge_paths[E_LAD_P]
    k = int(np.argmin(np.linalg.norm(path - np.array([31, 9]), axis=1)))
    assert tuple(route.pixel_path[0]) == tuple(path[k])
    assert route.edges == [E_LAD_P, E_LAD_D] and route.nodes == [CROSS, LAD_END]
    assert route.source_snap_px == pytest.approx(np.linalg.norm(path[k] - np.array([31, 9])))
    # 8-connected, no repeated pixel at the joints.
    steps = np.abs(np.diff(route.pixel_path, axis=0)).max(axis=1)
    assert steps.min() == 1 and steps.max() == 1


def test_source_and_target_on_one_edge():
    g = crossing_graph()
    path = g.edge_paths[E_LAD_P]
    route = plan_route(g, tuple(path[5]), tuple(path[20]), planner="heuristic")
    assert route.edges == [E_LAD_P] and route.nodes == []
    np.testing.assert_array_equal(route.pixel_path, path[5:21])


def test_smoothed_path_is_continuous_inside_the_mask_with_fixed_ends():
    g = crossing_graph()
    route = plan_route(g, SRC, TGT, planner="heuristic")
    sm = route.smoothed_path
    idx = np.rint(sm).astype(int)
    assert g.mask[idx[:, 0], idx[:, 1]].all()
    np.testing.assert_allclose(sm[0], route.pixel_path[0])
    np.testing.assert_allclose(sm[-1], route.pixel_path[-1])
    assert np.linalg.norm(np.diff(sm, axis=0), axis=1).max() <= 1.01


def cluster_graph():
    """A row-32 vessel crossed obliquely by another: two junctions J1, J2 joined by a 6 px bridge."""
    nodes = [(32, 2), (32, 61), (4, 20), (60, 44), (32, 29), (32, 35)]
    edges = [(0, 4, []), (4, 5, []), (5, 1, []), (2, 4, []), (5, 3, [])]
    group = JunctionGroup(nodes=[4, 5], internal_edges=[1], external_edges=[0, 2, 3, 4])
    return make_graph(nodes, edges, groups=[group])


def test_heuristic_passes_a_bridge_cluster_straight():
    g = cluster_graph()
    route = plan_route(g, (32, 2), (32, 61), planner="heuristic")
    assert route.edges == [0, 1, 2]
    assert route.decisions == [
        dict(group=0, rc=(32.0, 32.0), edge_in=0, edge_out=2, probability=None, is_crossing_predicted=True)
    ]
    assert len(route.pixel_path) == 60


def test_heuristic_refuses_to_switch_vessel_at_a_cluster_crossing_but_dijkstra_does():
    g = cluster_graph()
    assert plan_route(g, (32, 2), (60, 44), planner="dijkstra").edges == [0, 1, 4]
    with pytest.raises(PlanningError, match="no route"):
        plan_route(g, (32, 2), (60, 44), planner="heuristic")


def test_heuristic_prefers_the_straighter_and_matching_diameter_branch():
    # A Y junction at (20, 32): the left branch bends 45 deg, the right 10 deg; the same length to one target
    # would tie for dijkstra, so ask where the rules send a route that has to choose: both branches reunite.
    nodes = [(2, 32), (20, 32), (56, 32), (40, 12), (40, 36)]
    edges = [(0, 1, []), (1, 3, []), (1, 4, []), (3, 2, []), (4, 2, [])]
    g = make_graph(nodes, edges, diameters=[5, 5, 5, 5, 5])
    assert plan_route(g, (2, 32), (56, 32), planner="heuristic", length_weight=0.0).edges == [0, 2, 4]
    thin = make_graph(nodes, edges, diameters=[5, 5, 1, 5, 1])
    route = plan_route(thin, (2, 32), (56, 32), planner="heuristic", length_weight=0.0, diameter_weight=2.0)
    assert route.edges == [0, 1, 3]


def test_label_scores_turn_graph_labels_into_confident_probabilities():
    from angionav.graph.labels import GraphLabels
    from angionav.planning.scores import label_scores

    labels = GraphLabels(
        edge_vessel=np.array([0, 1, 2]),
        edge_valid=np.array([1, 0, 1]),
        edge_is_bridge=np.zeros(3, bool),
        node_type=np.array([0, 2, 1]),
        transitions=np.array([[0, 0, 1], [0, 0, 2]]),
        transition_label=np.array([1, 0]),
    )
    s = label_scores(labels, num_node_types=4, confidence=0.9)
    np.testing.assert_allclose(s.edge_prob, [0.9, 0.1, 0.9])
    assert s.transition_prob == pytest.approx({(0, 0, 1): 0.9, (0, 1, 0): 0.9, (0, 0, 2): 0.1, (0, 2, 0): 0.1})
    np.testing.assert_allclose(s.node_type_prob.sum(1), 1.0)
    assert s.crossing_probability([1]) == pytest.approx(0.9)


@pytest.mark.parametrize("seed", range(10))
def test_every_planner_returns_a_connected_skeleton_path_or_a_planning_error(seed):
    """Random line drawings (loops, crossings, spurs) through the real graph builder; 8 random queries each."""
    from scipy.ndimage import binary_dilation
    from skimage.draw import line as draw_line

    from angionav.graph import build_vessel_graph
    from angionav.graph.graph_data import graph_to_data
    from angionav.planning import score_graph
    from angionav.reasoning.gat import GATReasoner

    rng = np.random.default_rng(seed)
    mask = np.zeros((64, 64), bool)
    for _ in range(5):
        r0, c0, r1, c1 = rng.integers(2, 62, 4)
        rr, cc = draw_line(r0, c0, r1, c1)
        mask[rr, cc] = True
    graph = build_vessel_graph(binary_dilation(mask, iterations=1), min_spur_length=3.0)
    if graph.num_edges == 0:
        pytest.skip("drawing produced no edges")
    torch.manual_seed(seed)
    scores = score_graph(GATReasoner(hidden=8, heads=2), graph, graph_to_data(graph))
    bridges = {e for grp in graph.groups for e in grp.internal_edges}
    skel = np.concatenate([p for e, p in enumerate(graph.edge_paths) if e not in bridges])  # snappable pixels
    for _ in range(8):
        src, tgt = skel[rng.integers(len(skel))], skel[rng.integers(len(skel))]
        for planner in ("dijkstra", "heuristic", "gat", "gat_transitions"):
            try:
                route = plan_route(graph, tuple(src), tuple(tgt), planner=planner, scores=scores)
            except PlanningError as err:
                assert "\n" not in str(err)
                continue
            path = route.pixel_path
            assert tuple(path[0]) == tuple(src) and tuple(path[-1]) == tuple(tgt)
            assert graph.skeleton[path[:, 0], path[:, 1]].all()
            if len(path) > 1:
                assert np.abs(np.diff(path, axis=0)).max() <= 1


def test_a_route_from_a_self_loop_leaves_through_the_junction_without_reentering_the_loop():
    # Junction J (30, 32) with a loop through (10, 12) and (10, 52) and a tail down to (60, 32).
    g = make_graph([(30, 32), (60, 32)], [(0, 0, [(10, 12), (10, 52)]), (0, 1, [])])
    path = g.edge_paths[0]
    src = tuple(path[len(path) // 3])
    scores = GraphScores(edge_prob=np.array([0.9, 0.9]), transition_prob={(0, 0, 1): 0.9, (0, 1, 0): 0.9})
    for planner in ("dijkstra", "heuristic", "gat", "gat_transitions"):
        route = plan_route(g, src, (60, 32), planner=planner, scores=scores)
        assert route.edges == [0, 1] and route.nodes == [0, 1]
        # The shorter way round the loop: back to the path start, not on through the far side.
        np.testing.assert_array_equal(route.pixel_path[: len(path) // 3 + 1], path[: len(path) // 3 + 1][::-1])
