"""Topological path success, two-sided arrival and the per-junction measures on hand-built cases."""

import numpy as np
import pytest

from angionav.evaluation.route_metrics import (
    ChainVessel,
    Cluster,
    RouteTruth,
    configuration_accuracy,
    densify,
    join_ends,
    junction_transitions,
    score_route,
    straight_line,
    topological_success,
    truth_from_polyline,
    two_sided_arrival,
)

P = np.array([[100.0, 20.0], [100.0, 320.0]])  # parent, left to right along row 100, radius 4


def _truth(vessels, radii, branch_arcs, route_parts):
    chain = [
        ChainVessel.from_polyline(i, np.asarray(v, float), r, b)
        for i, (v, r, b) in enumerate(zip(vessels, radii, branch_arcs))
    ]
    path = np.concatenate([np.asarray(p, float) for p in route_parts])
    path = densify(path, 0.5)
    return RouteTruth(chain, path[-1].copy(), path, np.full(len(path), float(min(radii))))


def _walk(*points):
    """8-connected-ish pixel route through the given corner points."""
    return np.rint(densify(np.asarray(points, float), 1.0))


@pytest.fixture
def branch_with_x():
    """Parent P, child C leaving it at column 150 (arc 130) towards (250, 300), and an unrelated vessel X that
    crosses C at (175, 225) at 90 degrees."""
    c = np.array([[100.0, 150.0], [250.0, 300.0]])
    truth = _truth([P, c], [4.0, 3.0], [130.0, None], [[[100, 20], [100, 150]], [[250, 300]]])
    return truth, c


def test_true_route_passes_and_noise_is_tolerated(branch_with_x):
    truth, _ = branch_with_x
    route = _walk([100, 20], [100, 150], [250, 300])
    assert topological_success(route, truth).success
    jitter = route + np.random.default_rng(0).integers(-1, 2, size=route.shape)
    assert topological_success(jitter, truth).success
    assert two_sided_arrival(route, truth)["arrival"]


def test_wrong_turn_at_x_crossing_fails(branch_with_x):
    truth, _ = branch_with_x
    wrong = _walk([100, 20], [100, 150], [175, 225], [275, 125])  # turns onto X at the crossing
    res = topological_success(wrong, truth)
    assert not res.success and res.fail_index > 0 and res.furthest_vessel == 1
    assert not two_sided_arrival(wrong, truth)["arrival"]
    clusters = [Cluster((175.0, 225.0), 10.0, "crossing-x")]
    assert junction_transitions(_walk([100, 20], [100, 150], [250, 300]), truth, clusters)[0]["correct"]
    rec = junction_transitions(wrong, truth, clusters)[0]
    assert rec["passed"] and not rec["correct"]


def test_straight_line_fails(branch_with_x):
    truth, _ = branch_with_x
    line = straight_line((100, 20), (250, 300))
    assert not topological_success(line, truth).success
    assert not two_sided_arrival(line, truth)["arrival"]


def test_switch_away_from_branch_point_fails():
    """The route runs along the parent past the child's branch point and cuts across to the child later."""
    c = np.array([[100.0, 150.0], [160.0, 210.0], [160.0, 300.0]])
    truth = _truth([P, c], [4.0, 3.0], [130.0, None], [[[100, 20], [100, 150]], [[160, 210], [160, 300]]])
    assert topological_success(_walk([100, 20], [100, 150], [160, 210], [160, 300]), truth).success
    shortcut = _walk([100, 20], [100, 280], [160, 280], [160, 300])
    assert not topological_success(shortcut, truth).success


def test_shortcut_through_a_loop_fails():
    """One vessel that loops over itself at (100, 120): the route jumps across the self-crossing."""
    loop = np.array([[100.0, 20.0], [100.0, 200.0], [180.0, 200.0], [180.0, 120.0], [40.0, 120.0]])
    truth = _truth([loop], [4.0], [None], [loop])
    assert topological_success(_walk(*loop), truth).success
    shortcut = _walk([100, 20], [100, 120], [40, 120])
    assert np.linalg.norm(shortcut[-1] - truth.target_rc) <= 1.0  # it does reach the target
    assert not topological_success(shortcut, truth).success
    arr = two_sided_arrival(shortcut, truth)
    assert arr["reached"] and arr["precision"] > 0.9 and arr["recall"] < 0.9 and not arr["arrival"]


def test_child_to_parent_return_fails():
    """C leaves P at column 100, loops below and above P, crossing it at columns 180 and 260, and ends below P.
    The route leaves C at the first crossing, runs along P and rejoins C at the second: every pixel is near
    some chain vessel, but the walk would have to return from the child into its parent."""
    c = np.array([[100.0, 100.0], [150.0, 130.0], [150.0, 180.0], [50.0, 180.0], [50.0, 260.0], [150.0, 260.0]])
    truth = _truth([P, c], [4.0, 3.0], [80.0, None], [[[100, 20], [100, 100]], c[1:]])
    assert topological_success(_walk([100, 20], *c), truth).success
    ret = _walk([100, 20], [100, 100], [150, 130], [150, 180], [100, 180], [100, 260], [150, 260])
    assert np.linalg.norm(ret[-1] - truth.target_rc) <= 1.0
    dist = [
        np.linalg.norm(ret[:, None] - v.points_rc[None], axis=2).min(1) - (v.radius_px.max() + 4) for v in truth.chain
    ]
    assert (np.minimum(*dist) <= 0.5).all()  # every route pixel is on P or on C
    assert not topological_success(ret, truth).success


def test_route_must_end_at_target(branch_with_x):
    truth, _ = branch_with_x
    short = _walk([100, 20], [100, 150], [200, 250])
    res = topological_success(short, truth)
    assert not res.success and not res.reached_target and res.fail_index == -1


def test_truth_from_polyline_cuts_runs_into_a_chain():
    path = np.array([[100.0, 20.0], [100.0, 150.0], [250.0, 300.0]])
    dense = densify(path, 1.0)
    labels = np.where(dense[:, 1] <= 150, 1, 3)
    truth = truth_from_polyline(dense, labels, np.full(len(dense), 3.0))
    assert [v.label for v in truth.chain] == [1, 3]
    assert truth.chain[0].branch_arc == pytest.approx(130.0, abs=1.0)
    assert topological_success(_walk([100, 20], [100, 150], [250, 300]), truth).success
    assert not topological_success(_walk([100, 20], [100, 300], [250, 300]), truth).success


def test_configuration_accuracy_counts_whole_clusters():
    trans = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 4, 5], [1, 4, 6], [1, 5, 6]])
    truth = np.array([1, 0, 0, 0, 1, 0])
    pred = np.array([0.9, 0.2, 0.1, 0.6, 0.8, 0.1])  # group 1 wrong on one pair
    acc = configuration_accuracy(trans, pred, truth, kinds={0: "crossing-x", 1: "bifurcation"})
    assert acc["all"] == (1, 2) and acc["crossing-x"] == (1, 1) and acc["bifurcation"] == (0, 1)


def test_score_route_reports_every_measure(branch_with_x):
    truth, _ = branch_with_x
    out = score_route(_walk([100, 20], [100, 150], [250, 300]), truth, [Cluster((175.0, 225.0), 10.0)])
    assert out["topological"] and out["arrival"] and out["junctions"][0]["correct"]
    assert score_route(None, truth)["topological"] is False


def test_join_ends_only_through_the_lumen(branch_with_x):
    truth, _ = branch_with_x
    mask = np.zeros((300, 330), bool)
    mask[96:105, 10:160] = True
    route = _walk([100, 20], [100, 150])
    joined = join_ends(route[3:-3], (100, 20), (100, 150), mask)
    assert np.allclose(joined[0], (100, 20)) and np.allclose(joined[-1], (100, 150))
    outside = join_ends(route[3:], (130, 20), (100, 150), mask)  # (130, 20) is outside the lumen
    assert np.allclose(outside[0], route[3]) and len(outside) == len(route) - 3


def test_uncapped_ceiling_costs_grow_with_wrong_length():
    """A long, wholly wrong edge costs more than a short wrong one (clipped p = exp(-off) made both 13.8)."""
    from angionav.evaluation.route_metrics import off_route_pixel_costs

    path = densify(np.array([[10.0, 10.0], [10.0, 100.0]]), 1.0)
    truth = truth_from_polyline(path, np.zeros(len(path), int), np.full(len(path), 2.0))
    short_wrong = np.stack([np.full(20, 30), np.arange(10, 30)], 1)
    long_wrong = np.stack([np.full(80, 30), np.arange(10, 90)], 1)
    on_route = np.stack([np.full(80, 10), np.arange(10, 90)], 1)
    cost = [c.sum() for c in off_route_pixel_costs([short_wrong, long_wrong, on_route], truth)]
    assert cost[1] > cost[0] > 14 and cost[2] < 1
    capped = [-np.log(np.clip(np.exp(-c), 1e-6, 1)) for c in cost[:2]]
    assert capped[0] == capped[1]  # why the old ceiling was wrong


def test_ceiling_route_prefers_fewer_wrong_pixels_over_shorter_length():
    """Two ways from S to T: a long one that leaves the true route for ~20 px, a short one wrong for ~34 px."""
    from planning_graphs import make_graph

    from angionav.evaluation.route_metrics import off_route_pixel_costs
    from angionav.planning.planners import plan_with_pixel_costs

    nodes = [(10, 10), (10, 110)]
    graph = make_graph(
        nodes,
        [
            (0, 1, [(10, 50), (30, 60), (10, 70)]),  # on the route but for a 20 px bump
            (0, 1, [(45, 40), (45, 80)]),
        ],  # short cut far from the route
        shape=(64, 128),
    )
    path = densify(np.array([[10.0, 10.0], [10.0, 110.0]]), 1.0)
    truth = truth_from_polyline(path, np.zeros(len(path), int), np.full(len(path), 2.0))
    costs = off_route_pixel_costs(graph.edge_paths, truth)
    assert 14 < costs[0].sum() < costs[1].sum()
    route = plan_with_pixel_costs(graph, (10, 10), (10, 110), costs)
    assert route.edges == [0]


def _tree():
    """A parent P (id 0) along row 100; its children C (1, the vessel meant: from column 150 to (250, 300)),
    D (2, from column 60, crossing C at (175, 225) where the two only overlap in 2D) and E (3, from column 250,
    passing through C's end (250, 300) in 2D)."""
    from types import SimpleNamespace

    def vessel(vid, parent, branch_index, points, radius):
        points = np.asarray(points, float)
        return SimpleNamespace(
            id=vid, parent=parent, branch_index=branch_index, points_rc=points, radius_px=np.full(len(points), radius)
        )

    return SimpleNamespace(
        vessels=[
            vessel(0, None, -1, [[100.0, c] for c in (20.0, 60.0, 150.0, 250.0, 320.0)], 4.0),
            vessel(1, 0, 2, [[100.0, 150.0], [250.0, 300.0]], 3.0),
            vessel(2, 0, 1, [[100.0, 60.0], [225.0, 335.0]], 3.0),
            vessel(3, 0, 3, [[100.0, 250.0], [300.0, 317.0]], 3.0),
        ]
    )


def test_vessel_walk_accepts_another_real_vessel_to_the_pixel_and_refuses_a_jump():
    from angionav.evaluation.route_metrics import phantom_chain, point_chains, vessel_walk

    sample = _tree()
    target = (250.0, 300.0)
    chains = point_chains(sample, 0, target)
    assert sorted(c[-1].label for c in chains) == [1, 3]  # C ends there and E passes it in 2D
    chain = phantom_chain(sample, [0, 1])
    assert chain[0].branch_arc == pytest.approx(130.0)
    truth = RouteTruth(chain, np.asarray(target), np.asarray([target]), np.ones(1))
    meant = _walk([100, 20], [100, 150], [250, 300])
    other = _walk([100, 20], [100, 250], [250, 300])  # along E, which passes the target pixel
    jump = _walk([100, 20], [100, 60], [175, 225], [250, 300])  # down D, onto C where they only overlap
    assert topological_success(meant, truth).success and vessel_walk(meant, chains, target)
    assert not topological_success(other, truth).success and vessel_walk(other, chains, target)
    assert not topological_success(jump, truth).success and not vessel_walk(jump, chains, target)
    assert not vessel_walk(straight_line((100, 20), target), chains, target)
    assert point_chains(sample, 5, target) == []  # another tree's root: no chain
