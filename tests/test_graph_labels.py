"""Labels from known truth: a hand-made phantom sample (crossing + bifurcation) and a hand-made SYNTAX map."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT
from angionav.data.phantom.types import Bifurcation, Crossing, PhantomSample, Vessel
from angionav.graph import JUNCTION, build_vessel_graph, transition_pairs
from angionav.graph.labels import (
    BIFURCATION_TYPE,
    CROSSING_TYPE,
    ENDPOINT_TYPE,
    label_arcade,
    label_phantom,
)

SIZE = 96


def _vessel(vid: int, parent: int | None, a: tuple[int, int], b: tuple[int, int], branch_index: int = -1) -> Vessel:
    """Straight vessel from pixel a to pixel b (row, col), radius 2.5 px, sampled every pixel."""
    n = int(np.hypot(b[0] - a[0], b[1] - a[1])) + 1
    rc = np.linspace(a, b, n)
    zeros = np.zeros(n)
    return Vessel(
        id=vid,
        name=f"v{vid}",
        parent=parent,
        branch_index=branch_index,
        points_3d=np.c_[rc, zeros],
        radius_mm=zeros + 0.5,
        points_rc=rc,
        radius_px=zeros + 2.5,
        depth_mm=zeros + 700.0 + 10 * vid,
    )


def _draw(vessels: list[Vessel]) -> tuple[np.ndarray, np.ndarray]:
    """Mask and vessel-id map (the later vessel is in front)."""
    vid = np.full((SIZE, SIZE), -1, np.int16)
    for v in vessels:
        m = np.zeros((SIZE, SIZE), np.uint8)
        (r0, c0), (r1, c1) = v.points_rc[0].astype(int), v.points_rc[-1].astype(int)
        cv2.line(m, (c0, r0), (c1, r1), 1, 5)
        vid[m > 0] = v.id
    return vid >= 0, vid


@pytest.fixture
def sample() -> PhantomSample:
    """Vessel 0 runs along row 48; vessel 1 (unrelated) crosses it at column 25; vessel 2 branches off
    vessel 0 at column 65 and runs down-right."""
    v0 = _vessel(0, None, (48, 5), (48, 90))
    v1 = _vessel(1, None, (5, 25), (90, 25))
    v2 = _vessel(2, 0, (48, 65), (88, 90), branch_index=60)
    mask, vid = _draw([v0, v1, v2])
    return PhantomSample(
        image=np.where(mask, 0.4, 0.9).astype(np.float32),
        mask=mask,
        vessel_id=vid,
        vessels=[v0, v1, v2],
        bifurcations=[Bifurcation(rc=v0.points_rc[60], parent=0, child=2)],
        crossings=[Crossing(rc=np.array([48.0, 25.0]), a=0, b=1, depth_separation_mm=10.0)],
        routes=[],
        spacing=(1.0, 1.0),
        geometry={},
    )


def test_phantom_labels_types_vessels_and_transitions(sample: PhantomSample) -> None:
    g = build_vessel_graph(sample.mask, image=sample.image)
    lab = label_phantom(g, sample)
    junctions = np.flatnonzero(g.node_kind == JUNCTION)
    assert len(junctions) == 2
    cross = junctions[np.argmin(np.abs(g.node_rc[junctions, 1] - 25))]
    bif = junctions[np.argmin(np.abs(g.node_rc[junctions, 1] - 65))]
    assert lab.node_type[cross] == CROSSING_TYPE and lab.node_type[bif] == BIFURCATION_TYPE
    assert set(lab.node_type[g.node_kind != JUNCTION]) == {ENDPOINT_TYPE}
    assert lab.edge_valid.tolist() == [1] * g.num_edges
    # Each edge's vessel is the one it was drawn from: judge by where the edge's middle pixel lies.
    for e, path in enumerate(g.edge_paths):
        r, c = path[len(path) // 2]
        expected = 1 if abs(c - 25) <= 2 else (0 if abs(r - 48) <= 2 else 2)
        assert lab.edge_vessel[e] == expected, (e, path[len(path) // 2])
    np.testing.assert_array_equal(lab.transitions, transition_pairs(g))
    by_pair = {(int(a), int(b)): int(y) for (_, a, b), y in zip(lab.transitions, lab.transition_label)}
    for (a, b), y in by_pair.items():
        va, vb = lab.edge_vessel[a], lab.edge_vessel[b]
        # Continue on one vessel, or parent <-> child at the bifurcation; switching 0 <-> 1 is wrong.
        assert y == int(va == vb or {va, vb} == {0, 2}), (a, b, va, vb)
    assert sum(by_pair.values()) == 2 + 3  # crossing: 2 straight-on ways; bifurcation: all 3
    assert not lab.edge_is_bridge.any()


def test_spurious_skeleton_piece_is_invalid(sample: PhantomSample) -> None:
    mask = sample.mask.copy()
    mask[5:12, 60:90] = True  # a blob of clutter away from every vessel
    g = build_vessel_graph(mask)
    lab = label_phantom(g, sample)
    far = [e for e, p in enumerate(g.edge_paths) if p[:, 0].max() < 14]
    assert far and all(lab.edge_valid[e] == 0 and lab.edge_vessel[e] == -1 for e in far)
    assert lab.edge_valid.sum() == g.num_edges - len(far)


def _oblique_crossing_sample() -> PhantomSample:
    """Two unrelated straight vessels crossing obliquely at (48, 47.5), 5 mm apart in depth."""
    v0 = _vessel(0, None, (30, 5), (66, 90))
    v1 = _vessel(1, None, (66, 5), (30, 90))
    mask, vid = _draw([v0, v1])
    return PhantomSample(
        image=np.ones((SIZE, SIZE), np.float32),
        mask=mask,
        vessel_id=vid,
        vessels=[v0, v1],
        bifurcations=[],
        crossings=[Crossing(rc=np.array([48.0, 47.5]), a=0, b=1, depth_separation_mm=5.0)],
        routes=[],
        spacing=(1.0, 1.0),
        geometry={},
    )


def test_oblique_crossing_bridge_belongs_to_both_vessels() -> None:
    s = _oblique_crossing_sample()
    mask = s.mask
    g = build_vessel_graph(mask, cluster_max_length=20.0)
    (grp,) = g.groups
    assert len(grp.internal_edges) == 1
    lab = label_phantom(g, s)
    assert lab.edge_is_bridge.tolist() == [e in grp.internal_edges for e in range(g.num_edges)]
    assert (lab.node_type[grp.nodes] == CROSSING_TYPE).all()
    assert lab.transition_label.sum() == 2  # of the 6 ways through, only the two straight ones


def test_arcade_labels_follow_the_syntax_tree() -> None:
    # Segment 5 (left main) splits into 6 (LAD proximal) and 11 (circumflex); segment 12a (class of "12a")
    # crosses 6 without being its parent or child.
    cls = {name: i for i, name in enumerate(SYNTAX_NAMES)}
    seg = np.full((SIZE, SIZE), -1, np.int16)

    def paint(name: str, a: tuple[int, int], b: tuple[int, int]) -> None:
        m = np.zeros((SIZE, SIZE), np.uint8)
        cv2.line(m, a, b, 1, 5)
        seg[m > 0] = cls[name]

    paint("5", (5, 48), (40, 48))  # cv2 points are (x, y): segment 5 runs along row 48
    paint("6", (40, 48), (90, 48))
    paint("11", (40, 48), (85, 85))
    paint("12a", (70, 10), (70, 58))  # down column 70, crossing segment 6 at (48, 70)
    g = build_vessel_graph(seg >= 0)
    lab = label_arcade(g, seg, SYNTAX_NAMES, SYNTAX_PARENT)
    names = {e: SYNTAX_NAMES[v] for e, v in enumerate(lab.edge_vessel)}
    assert sorted(names.values()) == sorted(["5", "6", "6", "11", "12a", "12a"])
    types = {tuple(g.node_rc[grp.nodes[0]] // 10): lab.node_type[grp.nodes[0]] for grp in g.groups}
    assert sorted(types.values()) == [BIFURCATION_TYPE, CROSSING_TYPE]
    for (_, a, b), y in zip(lab.transitions, lab.transition_label):
        pair = {names[int(a)], names[int(b)]}
        assert y == int(pair in ({"5", "6"}, {"5", "11"}, {"6"}, {"12a"})), pair
    assert lab.edge_valid.all()


def test_crossing_split_by_a_long_bridge_keeps_both_vessels_continuous() -> None:
    s = _oblique_crossing_sample()
    mask = s.mask
    g = build_vessel_graph(mask, cluster_max_length=5.0)  # the ~17 px bridge is not internal here
    assert len(g.groups) == 2
    lab = label_phantom(g, s)
    (bridge,) = np.flatnonzero(lab.edge_is_bridge)
    assert all(bridge in grp.external_edges for grp in g.groups)
    # At each group: the bridge continues both vessels; the two outer branches belong to different ones.
    for (_, a, b), y in zip(lab.transitions, lab.transition_label):
        assert y == int(bridge in (a, b)), (a, b)


@pytest.mark.parametrize("cluster_max_length", [5.0, 30.0])
def test_arcade_crossing_bridge_carries_both_segments(cluster_max_length: float) -> None:
    # Segment 8 (LAD apical) and 14b cross obliquely; the map keeps 8 where they overlap.
    cls = {name: i for i, name in enumerate(SYNTAX_NAMES)}
    seg = np.full((SIZE, SIZE), -1, np.int16)
    for name, a, b in (("14b", (5, 30), (90, 66)), ("8", (5, 66), (90, 30))):
        m = np.zeros((SIZE, SIZE), np.uint8)
        cv2.line(m, a, b, 1, 5)
        seg[m > 0] = cls[name]
    g = build_vessel_graph(seg >= 0, cluster_max_length=cluster_max_length)
    lab = label_arcade(g, seg, SYNTAX_NAMES, SYNTAX_PARENT)
    (bridge,) = np.flatnonzero(lab.edge_is_bridge)
    assert SYNTAX_NAMES[lab.edge_vessel[bridge]] == "8"
    assert (lab.node_type[g.node_kind == JUNCTION] == CROSSING_TYPE).all()
    names = {e: SYNTAX_NAMES[v] for e, v in enumerate(lab.edge_vessel)}
    for (_, a, b), y in zip(lab.transitions, lab.transition_label):
        # Through the bridge both segments continue; switching between the outer branches of 8 and 14b is wrong.
        assert y == int(bridge in (a, b) or names[int(a)] == names[int(b)]), (names[int(a)], names[int(b)])
    assert lab.transition_label.sum() == (2 if cluster_max_length > 20 else 4)
