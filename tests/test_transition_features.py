"""The local junction geometry of transitions (``graph.transition_features``) that the continuation head reads."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from angionav.graph import build_vessel_graph
from angionav.graph.graph_data import graph_to_data
from angionav.graph.transition_features import TRANSITION_FEATURES, transition_geometry
from angionav.reasoning.gat import GATReasoner


def _tubes(polylines, shape=(256, 256), radius=3):
    mask = np.zeros(shape, np.uint8)
    for pts in polylines:
        pts = np.asarray(pts, np.int32)[:, ::-1]
        cv2.polylines(mask, [pts.reshape(-1, 1, 2)], False, 1, thickness=2 * radius + 1)
    return mask.astype(bool)


def _column(name: str) -> int:
    return TRANSITION_FEATURES.index(name)


def _far_tube(graph, edge, node_set, polylines) -> int:
    path = graph.edge_paths[edge]
    u = int(graph.edges[edge][0])
    far = path[-1] if u in node_set else path[0]
    d = [min(np.linalg.norm(np.linspace(p[0], p[1], 300) - far, axis=1)) for p in np.asarray(polylines, float)]
    return int(np.argmin(d))


@pytest.mark.parametrize("angle_deg", [60, 75, 90])  # shallower: two junctions and a bridge, two groups
def test_an_x_crossing_pairs_each_vessel_with_itself(angle_deg):
    c, half = np.array([128.0, 128.0]), 110.0
    t = np.deg2rad(angle_deg)
    tubes = [[c - half * np.array([0.0, 1.0]), c + half * np.array([0.0, 1.0])]]
    tubes.append([c - half * np.array([np.sin(t), np.cos(t)]), c + half * np.array([np.sin(t), np.cos(t)])])
    graph = build_vessel_graph(_tubes(tubes))
    (g,) = [k for k, grp in enumerate(graph.groups) if len(set(grp.external_edges)) == 4]
    data = graph_to_data(graph)
    rows = data.transitions.numpy()
    feats = data.transition_geometry.numpy()
    assert feats.shape == (len(rows), len(TRANSITION_FEATURES))
    nodes = set(graph.groups[g].nodes)
    for (gg, a, b), f in zip(rows, feats):
        if gg != g:
            continue
        same = _far_tube(graph, a, nodes, tubes) == _far_tube(graph, b, nodes, tubes)
        assert f[_column("partner")] == float(same)
        assert f[_column("arms")] == 4
        if same:
            assert f[_column("cos_turn_near")] > np.cos(np.deg2rad(25))
            assert f[_column("turn_excess")] < np.deg2rad(10)
        else:
            assert f[_column("cos_turn_near")] < np.cos(np.deg2rad(angle_deg) - np.deg2rad(15))


def test_a_side_branch_has_three_arms_and_the_parent_is_the_straight_continuation():
    parent, branch = [[128, 10], [128, 246]], [[128, 128], [20, 128]]
    graph = build_vessel_graph(_tubes([parent, branch]))
    feats = transition_geometry(graph)
    (g,) = [k for k, grp in enumerate(graph.groups) if len(set(grp.external_edges)) == 3]
    rows = [(a, b, f) for (gg, a, b), f in zip(graph_to_data(graph).transitions.numpy(), feats) if gg == g]
    assert len(rows) == 3 and all(f[_column("arms")] == 3 and f[_column("partner")] == 0 for *_, f in rows)
    straight = max(rows, key=lambda r: r[2][_column("cos_turn_near")])
    assert straight[2][_column("cos_turn_near")] > 0.9 and straight[2][_column("turn_excess")] < 0.2
    assert all(f[_column("cos_turn_near")] < 0.3 for a, b, f in rows if (a, b) != straight[:2])


def test_the_continuation_head_reads_the_junction_geometry_when_asked():
    c = np.array([128.0, 128.0])
    graph = build_vessel_graph(_tubes([[c - [0, 110], c + [0, 110]], [c - [110, 0], c + [110, 0]]]))
    data = graph_to_data(graph)
    torch.manual_seed(0)
    net = GATReasoner(pair_geometry=True).eval()
    net(data)  # materialise the lazy layers
    out = net(data)["transition_logit"]
    assert out.shape == (len(data.transitions),) and torch.isfinite(out).all()
    changed = data.clone()
    changed.transition_geometry = torch.zeros_like(data.transition_geometry)
    assert not torch.allclose(net(changed)["transition_logit"], out)  # the columns reach the head
    del changed.transition_geometry
    with pytest.raises(ValueError, match="transition_geometry"):
        net(changed)
    plain = GATReasoner().eval()
    plain(data)
    assert not any(k.startswith("pair_norm") for k in plain.state_dict())  # old models load unchanged


def test_widths_are_the_masks_distance_transform_beside_the_junction():
    """abs_log_width_ratio and width_rel_sum read the mask's exact distance transform (scipy's, as the definition)
    on each arm's 3rd-15th pixel from its junction node: a 2 px branch off a 6 px vessel."""
    from scipy import ndimage

    mask = _tubes([[(128, 10), (128, 246)]], radius=6) | _tubes([[(128, 128), (20, 128)]], radius=2)
    graph = build_vessel_graph(mask)
    trans = graph_to_data(graph).transitions.numpy()
    feats = transition_geometry(graph, trans)
    radius = ndimage.distance_transform_edt(mask)
    checked = 0
    for (g, a, b), f in zip(trans.tolist(), feats):
        nodes = set(graph.groups[g].nodes)
        width = {}
        for e in (a, b):
            path = graph.edge_paths[e] if int(graph.edges[e][0]) in nodes else graph.edge_paths[e][::-1]
            width[e] = float(np.median(radius[path[3:16, 0], path[3:16, 1]]))
        assert f[_column("abs_log_width_ratio")] == pytest.approx(abs(np.log(width[a] / width[b])), rel=1e-6)
        checked += 1
    assert checked >= 3 and feats[:, _column("abs_log_width_ratio")].max() > np.log(2.0)  # thin into thick
