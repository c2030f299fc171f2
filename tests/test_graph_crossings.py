"""Crossing-aware clusters: arm pairing on synthetic crossings at 15-90 degrees and on a side-by-side band."""

import cv2
import numpy as np
import pytest

from angionav.graph import build_vessel_graph
from angionav.graph.crossings import crossing_clusters, pair_arms, travel_turn


def _tubes(polylines, shape=(256, 256), radius=3):
    mask = np.zeros(shape, np.uint8)
    for pts in polylines:
        pts = np.asarray(pts, np.int32)[:, ::-1]  # (row, col) -> cv2 (x, y)
        cv2.polylines(mask, [pts.reshape(-1, 1, 2)], False, 1, thickness=2 * radius + 1)
    return mask.astype(bool)


def _arm_tube(graph, cc, g, edge, polylines):
    """Which tube an arm of cluster g belongs to: the tube nearest its far end."""
    path = graph.edge_paths[edge]
    node_rc = graph.node_rc[[n for n in graph.edges[edge] if n in cc.groups[g].nodes][0]]
    far = path[-1] if np.array_equal(path[0], node_rc) else path[0]
    dists = []
    for pts in polylines:
        dense = np.concatenate(
            [np.linspace(a, b, 200) for a, b in zip(np.asarray(pts[:-1], float), np.asarray(pts[1:], float))]
        )
        dists.append(np.linalg.norm(dense - far, axis=1).min())
    return int(np.argmin(dists))


def _check_pairs_follow_tubes(polylines):
    graph = build_vessel_graph(_tubes(polylines))
    cc = crossing_clusters(graph)
    crossings = [g for g in range(len(cc.groups)) if cc.is_crossing(g)]
    assert len(crossings) == 1, f"expected one crossing cluster, got {len(crossings)} of {len(cc.groups)} clusters"
    g = crossings[0]
    partner = cc.partner[g]
    assert len(partner) == 4
    for a, b in partner.items():
        assert _arm_tube(graph, cc, g, a, polylines) == _arm_tube(graph, cc, g, b, polylines)
    return graph, cc, g


@pytest.mark.parametrize("angle_deg", [15, 30, 45, 60, 90])
def test_x_crossing_arms_pair_along_each_tube(angle_deg):
    c, half = np.array([128.0, 128.0]), 110.0
    t = np.deg2rad(angle_deg)
    a = [c - half * np.array([0.0, 1.0]), c + half * np.array([0.0, 1.0])]
    d = np.array([np.sin(t), np.cos(t)])
    b = [c - half * d, c + half * d]
    graph, cc, g = _check_pairs_follow_tubes([a, b])
    if angle_deg <= 20:  # a shallow crossing skeletonises as two junctions and a long bridge: one merged cluster
        assert g in cc.merged and len(cc.groups[g].nodes) >= 2


def test_side_by_side_band_is_one_cluster_two_vessels_share():
    """Two tubes that run side by side for 60 px (crossing inside the band) and separate again."""
    a = [[60, 20], [126, 100], [130, 160], [196, 240]]
    b = [[196, 20], [130, 100], [126, 160], [60, 240]]
    graph, cc, g = _check_pairs_follow_tubes([a, b])
    assert g in cc.merged
    bridge = [e for e in cc.groups[g].internal_edges if len(graph.edge_paths[e]) >= 30]
    assert bridge, "the band's bridge is an internal edge of the merged cluster"


def test_two_bifurcations_in_a_row_are_not_merged():
    """A parent with two side branches 40 px apart on opposite sides: the bridge is the parent itself (not wider)."""
    parent = [[128, 10], [128, 246]]
    side1 = [[128, 100], [40, 60]]
    side2 = [[128, 140], [216, 180]]
    graph = build_vessel_graph(_tubes([parent, side1, side2]))
    cc = crossing_clusters(graph)
    assert not cc.merged and not any(cc.is_crossing(g) for g in range(len(cc.groups)))


def test_pair_arms_prefers_straight_continuations():
    dirs = {0: np.array([0.0, -1.0]), 1: np.array([0.0, 1.0]), 2: np.array([-1.0, 0.0]), 3: np.array([1.0, 0.0])}
    assert pair_arms(dirs, {k: 1.0 for k in dirs}) == {0: 1, 1: 0, 2: 3, 3: 2}
    assert travel_turn(dirs[0], dirs[1]) == pytest.approx(0.0)
    # three arms cannot pair completely; a T (one arm at 90 degrees to both others) has no straight partner
    assert pair_arms({k: dirs[k] for k in (0, 1, 2)}, {}) is None
