"""Graph construction on hand-drawn masks with known answers, and features against the paper's equations."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy import ndimage as ndi

from angionav.graph import (
    ENDPOINT,
    JUNCTION,
    LOOP_ANCHOR,
    branch_direction,
    build_vessel_graph,
    transition_pairs,
)
from angionav.graph.features import edge_geometry, radius_at
from angionav.graph.skeleton import close_mask, skeleton_of
from angionav.planning import plan_route


def draw(size: int, lines: list[tuple[tuple[int, int], tuple[int, int]]], thickness: int = 5) -> np.ndarray:
    """(size, size) bool mask of thick lines; points are cv2 (x, y) = (col, row)."""
    m = np.zeros((size, size), np.uint8)
    for a, b in lines:
        cv2.line(m, a, b, 1, thickness)
    return m.astype(bool)


def oblique_cross(angle_deg: float, size: int = 128, half: int = 55) -> np.ndarray:
    """Two 5 px tubes crossing at the centre at ``angle_deg``."""
    t = math.radians(angle_deg / 2)
    dx, dy, c = half * math.cos(t), half * math.sin(t), size // 2
    return draw(
        size,
        [
            ((int(c - dx), int(c - dy)), (int(c + dx), int(c + dy))),
            ((int(c - dx), int(c + dy)), (int(c + dx), int(c - dy))),
        ],
    )


def reference_turning_angle(path: np.ndarray) -> float:
    """Eq. (turning angle) written as a plain loop over k."""
    u = np.diff(path.astype(float), axis=0)
    total = 0.0
    for k in range(len(path) - 2):
        cos = u[k] @ u[k + 1] / (np.linalg.norm(u[k]) * np.linalg.norm(u[k + 1]))
        total += math.acos(max(-1.0, min(1.0, cos)))
    return total / (len(path) - 2)


def test_y_shape_has_three_endpoints_one_junction_and_segment_lengths() -> None:
    # Stem 40 px straight down to (48, 48), arms at 45 degrees of 28*sqrt(2) = 39.6 px.
    g = build_vessel_graph(draw(96, [((48, 8), (48, 48)), ((48, 48), (20, 76)), ((48, 48), (76, 76))]))
    assert sorted(g.node_kind.tolist()) == [ENDPOINT] * 3 + [JUNCTION]
    assert g.num_edges == 3
    junction = int(np.flatnonzero(g.node_kind == JUNCTION)[0])
    assert g.degree()[junction] == 3
    assert np.abs(g.node_rc[junction] - [48, 48]).max() <= 3
    lengths = sorted(g.edge_features["length"])
    # The skeleton's junction sits ~2 px below the drawn one and the stem reaches ~1 px past its cap.
    np.testing.assert_allclose(lengths, [28 * 2**0.5, 28 * 2**0.5, 40.0], atol=4.0)
    for e, path in enumerate(g.edge_paths):  # paths run from node u to node v
        u, v = g.edges[e]
        assert tuple(path[0]) == tuple(g.node_rc[u]) and tuple(path[-1]) == tuple(g.node_rc[v])
    assert transition_pairs(g).tolist() == [[0, 0, 1], [0, 0, 2], [0, 1, 2]]


@pytest.mark.parametrize("thickness", [5, 9])
def test_right_angle_cross_is_one_degree_four_junction(thickness: int) -> None:
    g = build_vessel_graph(draw(96, [((48, 8), (48, 88)), ((8, 48), (88, 48))], thickness))
    assert (g.node_kind == JUNCTION).sum() == 1 and (g.node_kind == ENDPOINT).sum() == 4
    assert g.num_edges == 4
    j = int(np.flatnonzero(g.node_kind == JUNCTION)[0])
    assert g.degree()[j] == 4
    assert len(g.groups) == 1 and g.groups[0].internal_edges == [] and len(g.groups[0].external_edges) == 4
    dirs = np.array([branch_direction(g, e, j) for e in g.incident_edges(j)])
    expected = {(-1, 0), (1, 0), (0, -1), (0, 1)}
    assert {tuple(np.round(d).astype(int)) for d in dirs} == expected
    assert g.node_features["min_branch_angle"][j] == pytest.approx(math.pi / 2, abs=0.05)
    assert g.node_features["max_branch_angle"][j] == pytest.approx(math.pi, abs=0.05)
    assert len(transition_pairs(g)) == 6


def test_oblique_cross_forms_one_group_with_one_bridge() -> None:
    # 5 px tubes at 40 degrees skeletonise with a ~17 px bridge between two degree-3 junctions.
    g = build_vessel_graph(oblique_cross(40), cluster_max_length=20.0)
    junctions = np.flatnonzero(g.node_kind == JUNCTION)
    assert len(junctions) == 2 and (g.degree()[junctions] == 3).all()
    assert len(g.groups) == 1
    grp = g.groups[0]
    assert sorted(grp.nodes) == junctions.tolist()
    assert len(grp.internal_edges) == 1 and len(grp.external_edges) == 4
    bridge = grp.internal_edges[0]
    assert set(g.edges[bridge]) == set(junctions)
    assert g.edge_features["is_bridge"].tolist() == [float(e == bridge) for e in range(g.num_edges)]
    assert g.node_features["in_cluster"][junctions].tolist() == [1.0, 1.0]
    assert g.node_features["cluster_bridge_length"][junctions[0]] == g.edge_features["length"][bridge]
    # The external branches cross at 40 degrees.
    assert g.node_features["group_min_angle"][junctions[0]] == pytest.approx(math.radians(40), abs=0.1)
    assert transition_pairs(g).shape == (6, 3)
    # A tighter bridge limit splits the cluster into two single-junction groups.
    assert len(build_vessel_graph(oblique_cross(40), cluster_max_length=5.0).groups) == 2


def test_long_edge_back_into_a_cluster_is_a_way_through_not_a_bridge() -> None:
    # Two tubes 18 px apart, joined by a short bar near the top (a 17 px bridge: one cluster) and again at their
    # tips by a U (a 157 px edge between the same two junctions), as two branches that meet where they end.
    m = np.zeros((128, 96), np.uint8)
    cv2.line(m, (38, 6), (38, 90), 1, 5)
    cv2.line(m, (56, 6), (56, 90), 1, 5)
    cv2.line(m, (38, 30), (56, 30), 1, 5)
    cv2.ellipse(m, (47, 90), (9, 14), 0, 0, 180, 1, 5)
    g = build_vessel_graph(m.astype(bool), cluster_max_length=20.0)
    (grp,) = g.groups
    lengths = g.edge_features["length"]
    (bridge,) = grp.internal_edges
    assert lengths[bridge] < 20.0
    (u_edge,) = [e for e in grp.external_edges if lengths[e] > 100]  # the U: a way out of the cluster and back
    assert set(g.edges[u_edge]) == set(grp.nodes)
    assert g.edge_features["is_bridge"][u_edge] == 0.0
    assert any(u_edge in row[1:] for row in transition_pairs(g).tolist())
    # A point at the bottom of the U snaps onto it and is reached (a bridge could not be snapped to).
    route = plan_route(g, (8, 38), (104, 47), planner="dijkstra")
    assert np.linalg.norm(route.pixel_path[-1] - np.array([104, 47])) <= 3
    assert route.pixel_path[:, 0].max() >= 100


def test_only_an_edge_that_leaves_the_cluster_is_a_way_through() -> None:
    from planning_graphs import make_graph

    from angionav.graph.build import junction_groups

    # Junctions A (20, 20) and B (20, 30), stems up from each; between them a straight 10 px bridge, a 16 px arc
    # that bulges 6 px (the far side of a small hole: still a bridge) and a U that reaches 30 px down.
    g = make_graph(
        [(20, 20), (20, 30), (2, 20), (2, 30)],
        [(0, 2, []), (1, 3, []), (0, 1, []), (0, 1, [(26, 25)]), (0, 1, [(50, 20), (50, 30)])],
        shape=(64, 64),
    )
    (grp,) = junction_groups(g, cluster_max_length=14.0)
    assert sorted(grp.internal_edges) == [2, 3]
    assert sorted(grp.external_edges) == [0, 1, 4]


def test_bridge_grows_as_crossing_angle_shrinks() -> None:
    lengths = []
    for angle in (60, 40, 30):
        g = build_vessel_graph(oblique_cross(angle), cluster_max_length=40.0)
        (grp,) = g.groups
        lengths.append(g.edge_features["length"][grp.internal_edges].sum())
    assert lengths[0] < lengths[1] < lengths[2]


def test_ring_is_kept_as_loop_anchor_with_self_loop() -> None:
    m = np.zeros((96, 96), np.uint8)
    cv2.circle(m, (48, 48), 30, 1, 5)
    g = build_vessel_graph(m.astype(bool))
    assert g.node_kind.tolist() == [LOOP_ANCHOR]
    assert g.edges.tolist() == [[0, 0]]
    path = g.edge_paths[0]
    assert tuple(path[0]) == tuple(path[-1])
    assert g.edge_features["length"][0] == pytest.approx(2 * math.pi * 30, rel=0.1)
    assert g.edge_features["chord_ratio"][0] == 0.0
    assert g.groups == []


def test_loop_hanging_on_a_junction_is_a_way_through() -> None:
    m = np.zeros((96, 96), np.uint8)
    cv2.circle(m, (48, 40), 20, 1, 5)
    cv2.line(m, (48, 60), (48, 92), 1, 5)  # a tail leaving the ring downwards
    g = build_vessel_graph(m.astype(bool))
    assert sorted(g.node_kind.tolist()) == [ENDPOINT, JUNCTION]
    j = int(np.flatnonzero(g.node_kind == JUNCTION)[0])
    loop = int(np.flatnonzero(g.edges[:, 0] == g.edges[:, 1])[0])
    assert g.edges[loop].tolist() == [j, j] and g.degree()[j] == 3
    (grp,) = g.groups
    assert grp.internal_edges == [] and sorted(grp.external_edges) == [0, 1]
    assert transition_pairs(g).tolist() == [[0, 0, 1]]


def test_short_spur_is_pruned_and_long_side_branch_kept() -> None:
    base = [((10, 48), (86, 48))]
    short_twig = ((40, 48), (40, 42))  # 6 px off the tube's centreline: below L_min = 10
    long_twig = ((60, 48), (60, 20))
    g = build_vessel_graph(draw(96, base + [short_twig, long_twig], 3) | draw(96, base))
    assert g.num_edges == 3 and (g.node_kind == JUNCTION).sum() == 1
    assert g.pruned == {"spurs": 1, "pieces": 0, "pixels": 0}
    j = int(np.flatnonzero(g.node_kind == JUNCTION)[0])
    assert abs(g.node_rc[j, 1] - 60) <= 2
    kept = build_vessel_graph(draw(96, base + [short_twig, long_twig], 3) | draw(96, base), min_spur_length=0)
    assert (kept.node_kind == JUNCTION).sum() == 2
    # An isolated speck is a piece shorter than L_min, removed by the same rule.
    speck = draw(96, base)
    speck[5, 5] = True
    speck[80:83, 10:16] = True  # a 6 px piece
    pruned = build_vessel_graph(speck)
    assert pruned.num_nodes == 2 and pruned.pruned == {"spurs": 0, "pieces": 1, "pixels": 1}


def test_turning_angle_of_straight_line_is_zero_and_of_l_path_matches_equation() -> None:
    g = build_vessel_graph(draw(64, [((0, 31), (63, 31))]))
    assert g.num_edges == 1
    straight = g.edge_paths[0][3:-3]  # ends curl a pixel towards the tube's centre
    assert edge_geometry([straight], (1.0, 1.0), np.zeros(len(straight)))["turning_angle"][0] == 0.0
    # Hand-made L: 5 steps right, one 90 degree turn, 5 steps down: theta = (pi/2) / (11 - 2).
    l_path = np.array([(0, c) for c in range(6)] + [(r, 5) for r in range(1, 6)])
    theta = edge_geometry([l_path], (1.0, 1.0), np.zeros(11))["turning_angle"][0]
    assert theta == pytest.approx((math.pi / 2) / 9)
    drawn = build_vessel_graph(draw(64, [((10, 10), (10, 50)), ((10, 50), (50, 50))]))
    path = drawn.edge_paths[0]
    assert drawn.edge_features["turning_angle"][0] == pytest.approx(reference_turning_angle(path))


def test_length_under_anisotropic_spacing_matches_equation() -> None:
    spacing = (0.5, 0.25)  # mm per row, mm per column
    path = np.array([(0, 0), (0, 1), (0, 2), (1, 3), (2, 3)])
    # steps: two along columns (0.25 each), one diagonal (sqrt(0.5^2+0.25^2)), one along rows (0.5)
    expected = 2 * 0.25 + math.hypot(0.5, 0.25) + 0.5
    assert edge_geometry([path], spacing, np.zeros(5))["length"][0] == pytest.approx(expected)
    mask = draw(64, [((5, 20), (58, 20))])  # horizontal tube: column steps only
    px = build_vessel_graph(mask)
    mm = build_vessel_graph(mask, spacing=spacing)
    u = np.diff(px.edge_paths[0], axis=0) * np.array(spacing)
    assert mm.edge_features["length"][0] == pytest.approx(np.linalg.norm(u, axis=1).sum())
    assert mm.edge_paths[0].tolist() == px.edge_paths[0].tolist()  # the topology is spacing-free


def test_diameter_of_tube_from_distance_transform() -> None:
    mask = np.zeros((64, 64), bool)
    mask[28:35] = True  # a 7 px band across the image
    g = build_vessel_graph(mask)
    assert g.num_edges == 1
    path = g.edge_paths[0]
    edt = ndi.distance_transform_edt(mask)[path[:, 0], path[:, 1]]
    assert g.edge_features["diameter"][0] == pytest.approx(2 * edt.mean())
    # D(p) on the centre row is 4 px (to rows 27 and 35), so d = 8 = width + 1 except where the
    # skeleton's ends curl off the centre row (D = 3 there).
    assert (edt == 4).mean() > 0.9 and set(edt.tolist()) <= {3.0, 4.0}
    d_px = g.edge_features["diameter"][0]
    assert 7.8 < d_px <= 8.0
    assert g.node_features["max_diameter"].tolist() == [d_px, d_px]
    mm = build_vessel_graph(mask, spacing=(0.3, 0.3)).edge_features["diameter"][0]
    assert mm == pytest.approx(0.3 * d_px)


def test_radius_at_matches_scipy_edt_with_anisotropic_sampling() -> None:
    rng = np.random.default_rng(0)
    mask = ndi.binary_opening(rng.random((64, 64)) > 0.35, iterations=1)
    rc = np.argwhere(mask)
    ref = ndi.distance_transform_edt(mask, sampling=(0.7, 0.4))[rc[:, 0], rc[:, 1]]
    np.testing.assert_allclose(radius_at(mask, rc, (0.7, 0.4)), ref)


def test_node_features_aggregate_incident_edges() -> None:
    g = build_vessel_graph(draw(96, [((48, 8), (48, 48)), ((48, 48), (20, 76)), ((48, 48), (76, 76))]))
    j = int(np.flatnonzero(g.node_kind == JUNCTION)[0])
    ef, nf = g.edge_features, g.node_features
    assert nf["mean_turning_angle"][j] == pytest.approx(ef["turning_angle"].mean())
    assert nf["max_diameter"][j] == pytest.approx(ef["diameter"].max())
    assert nf["mean_length"][j] == pytest.approx(ef["length"].mean())
    assert nf["degree"][j] == 3.0


def test_crossing_is_darker_than_its_vessels() -> None:
    a = draw(96, [((48, 8), (48, 88))])
    b = draw(96, [((8, 48), (88, 48))])
    image = (1.0 - 0.4 * a - 0.4 * b).astype(np.float32)  # overlapping contrast adds up
    g = build_vessel_graph(a | b, image=image)
    j = int(np.flatnonzero(g.node_kind == JUNCTION)[0])
    assert g.node_features["intensity"][j] == pytest.approx(0.2, abs=0.05)
    assert g.node_features["intensity_contrast"][j] < -0.3
    assert build_vessel_graph(a | b).node_features["intensity"][j] == 0.0


def test_bad_inputs_say_what_is_wrong() -> None:
    with pytest.raises(ValueError, match=r"mask must be \(H, W\)"):
        build_vessel_graph(np.zeros((2, 8, 8), bool))
    with pytest.raises(ValueError, match="image shape"):
        build_vessel_graph(np.zeros((8, 8), bool), image=np.zeros((4, 4)))
    with pytest.raises(ValueError, match="closing shape"):
        build_vessel_graph(np.zeros((8, 8), bool), closing_shape="star")
    assert build_vessel_graph(np.zeros((8, 8), bool)).num_nodes == 0


def test_bounding_box_skeleton_equals_full_image_skeleton() -> None:
    from skimage.morphology import skeletonize

    rng = np.random.default_rng(0)
    for _ in range(10):  # masks touching the image border included
        m = ndi.binary_opening(rng.random((48, 64)) > 0.4)
        np.testing.assert_array_equal(skeleton_of(m), skeletonize(m))
    assert not skeleton_of(np.zeros((8, 8), bool)).any()


def test_pruning_in_place_equals_tracing_the_pruned_skeleton() -> None:
    from angionav.graph.prune import prune_spurs
    from angionav.graph.skeleton import path_lengths_px, pixel_graph, trace_graph

    base = [((10, 48), (86, 48)), ((60, 48), (60, 20))]
    twigs = [((40, 48), (40, 42)), ((20, 48), (16, 44)), ((86, 48), (90, 40)), ((86, 48), (90, 56))]
    masks = [draw(96, base + twigs, 3) | draw(96, base), oblique_cross(40), draw(96, twigs, 3)]
    for mask in masks:
        skel, raw, _ = prune_spurs(skeleton_of(close_mask(mask, 1)), 10.0)
        again = trace_graph(pixel_graph(skel))
        assert sorted(raw.node_kind.tolist()) == sorted(again.node_kind.tolist())
        assert len(raw.edges) == len(again.edges)
        np.testing.assert_allclose(
            np.sort(path_lengths_px(raw.edge_paths)), np.sort(path_lengths_px(again.edge_paths)), atol=3.0
        )
