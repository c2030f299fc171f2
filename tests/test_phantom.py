"""The phantom's geometry and ground truth: checked against the 3D tree, not just run."""

from collections import defaultdict

import networkx as nx
import numpy as np
import pytest
from scipy.spatial import cKDTree

from angionav.data.phantom import CArm, PhantomConfig, centreline_graph, generate_phantom
from angionav.data.phantom.realism import vessel_contrast
from angionav.data.phantom.truth import true_routes
from angionav.data.phantom.types import Crossing, Vessel

SEEDS = range(8)


@pytest.fixture(scope="module")
def samples():
    return [generate_phantom(s) for s in SEEDS]


def test_same_seed_same_output_and_seeds_differ():
    a, b, c = generate_phantom(3, {"size": 128}), generate_phantom(3, {"size": 128}), generate_phantom(4, {"size": 128})
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.vessel_id, b.vessel_id)
    assert [v.name for v in a.vessels] == [v.name for v in b.vessels]
    assert [tuple(x.rc) for x in a.crossings] == [tuple(x.rc) for x in b.crossings]
    assert not np.array_equal(a.image, c.image)


def test_image_mask_and_id_map_conventions(samples):
    for s in samples:
        assert s.image.shape == (512, 512) and s.image.dtype == np.float32
        assert 0.0 <= s.image.min() and s.image.max() <= 1.0
        assert s.mask.dtype == bool and s.vessel_id.dtype == np.int16
        np.testing.assert_array_equal(s.vessel_id >= 0, s.mask)
        assert 0.01 < s.mask.mean() < 0.08
        assert vessel_contrast(s.image, s.mask) > 0.08  # vessels darker than the background around them


def test_one_tree_per_image_chosen_by_seed(samples):
    trees = {s.geometry["tree"] for s in samples}
    assert trees == {"left", "right"}
    for s in samples:
        roots = [v.name for v in s.vessels if v.parent is None]
        assert roots == (["LM"] if s.geometry["tree"] == "left" else ["RCA"])
    only_right = generate_phantom(0, {"trees": ["right"], "size": 64})
    assert only_right.geometry["tree"] == "right"


def test_murray_law_at_every_bifurcation(samples):
    for s in samples:
        groups = defaultdict(list)
        for v in s.vessels:
            if v.parent is not None:
                groups[(v.parent, v.branch_index)].append(v.radius_mm[0] ** 3)
        assert groups
        for (parent, b), children in groups.items():
            r = s.vessels[parent].radius_mm
            downstream = r[b + 1] ** 3 if b + 1 < len(r) else 0.0  # a terminal split shares all the flow
            assert r[b] ** 3 == pytest.approx(downstream + sum(children), rel=1e-9)


def test_radii_taper_and_stay_in_coronary_range(samples):
    for s in samples:
        for v in s.vessels:
            assert np.all(np.diff(v.radius_mm) <= 0)
            assert 0.3 < v.radius_mm.min() and v.radius_mm.max() < 2.5
            widths = 2 * v.radius_px
            assert 1.5 < widths.min() and widths.max() < 20


def test_lengths_and_branching_angles_are_anatomical(samples):
    for s in samples:
        for v in s.vessels:
            length = np.linalg.norm(np.diff(v.points_3d, axis=0), axis=1).sum()
            lo, hi = {"LM": (4, 17), "LAD": (80, 170), "LCX": (45, 130), "RCA": (90, 180)}.get(
                v.name[:3].rstrip("0123456789"), (12, 95)
            )
            assert lo <= length <= hi, (v.name, length)
            if v.parent is None:
                continue
            parent = s.vessels[v.parent]
            b = v.branch_index
            t_parent = parent.points_3d[b] - parent.points_3d[max(b - 4, 0)]
            t_child = v.points_3d[4] - v.points_3d[0]
            cos = t_parent @ t_child / np.linalg.norm(t_parent) / np.linalg.norm(t_child)
            angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
            assert 10 < angle < 135, (v.name, angle)  # the PDA may leave the crux's U-turn backwards
            np.testing.assert_array_equal(v.points_3d[0], parent.points_3d[b])


def test_mask_covers_centrelines_and_nothing_far_from_them(samples):
    for s in samples:
        points = np.concatenate([v.points_rc for v in s.vessels])
        pix = np.rint(points).astype(int)
        inside = np.all((pix >= 0) & (pix < 512), axis=1)
        assert s.mask[pix[inside, 0], pix[inside, 1]].all()
        pixels = np.stack(np.nonzero(s.mask), axis=1)
        explained = np.zeros(len(pixels), bool)
        for v in s.vessels:
            dist, nearest = cKDTree(v.points_rc).query(pixels)
            # centreline points are <= 2.2 px apart: allow half a spacing between a point and the segment
            explained |= dist <= np.maximum(v.radius_px[nearest], 0.75) + 1.2
        assert explained.all()  # every mask pixel lies inside some vessel's projected tube


def test_projection_matches_cone_beam_geometry():
    carm = CArm(
        primary_deg=0.0,
        secondary_deg=0.0,
        source_detector_mm=1000.0,
        source_isocentre_mm=750.0,
        detector_pixel_mm=0.5,
        size=101,
    )
    rc, depth, px_per_mm = carm.project(np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, -50.0, 20.0]]))
    np.testing.assert_allclose(rc[0], [50.0, 50.0])
    # 10 mm to the patient's left at the isocentre: magnification 1000/750, 0.5 mm pixels, to the right
    np.testing.assert_allclose(rc[1], [50.0, 50.0 + 10 * (1000 / 750) / 0.5])
    # 50 mm anterior (towards the detector) and 20 mm superior: up in the image, magnified 1000/800
    np.testing.assert_allclose(rc[2], [50.0 - 20 * (1000 / 800) / 0.5, 50.0])
    np.testing.assert_allclose(depth[:2], [750.0, np.hypot(750.0, 10.0)])
    np.testing.assert_allclose(px_per_mm[0], (1000 / 750) / 0.5)
    lao90 = CArm(90.0, 0.0, 1000.0, 750.0, 0.5, 101)  # source on the patient's right, ray to the left
    np.testing.assert_allclose(lao90.source, [-750.0, 0.0, 0.0], atol=1e-9)
    assert carm.isocentre_spacing_mm == pytest.approx(0.375)


def test_every_crossing_is_two_vessels_at_different_depths_on_the_same_pixels(samples):
    n = 0
    for s in samples:
        for c in s.crossings:
            a, b = s.vessels[c.a], s.vessels[c.b]
            pa, pb = a.points_rc[c.index_a], b.points_rc[c.index_b]
            # both projected tubes cover the crossing pixel
            assert np.linalg.norm(pa - c.rc) <= max(a.radius_px[c.index_a], 0.75) + 1.0
            assert np.linalg.norm(pb - c.rc) <= max(b.radius_px[c.index_b], 0.75) + 1.0
            # ... but in 3D they are apart, at the depths reported
            gap = np.linalg.norm(a.points_3d[c.index_a] - b.points_3d[c.index_b])
            assert gap > a.radius_mm[c.index_a] + b.radius_mm[c.index_b]
            assert c.depth_separation_mm == pytest.approx(abs(a.depth_mm[c.index_a] - b.depth_mm[c.index_b]))
            assert c.depth_separation_mm > 2.0
            r, col = np.rint(c.rc).astype(int)
            assert s.mask[r, col]
            front = c.a if a.depth_mm[c.index_a] < b.depth_mm[c.index_b] else c.b
            shown = s.vessel_id[r, col]
            assert shown == front or s.vessels[shown].depth_mm.min() < max(a.depth_mm.max(), b.depth_mm.max())
            assert 0 <= c.angle_deg <= 90 and c.area_px >= 3
            n += 1
    assert n >= len(samples)  # on average at least one crossing per image


def test_routes_run_from_the_ostium_to_every_distal_end(samples):
    for s in samples:
        # every vessel's end is a distal end except where the vessel splits (LM, RCA at the crux)
        split = {
            v.parent
            for v in s.vessels
            if v.parent is not None and v.branch_index == len(s.vessels[v.parent].points_rc) - 1
        }
        assert split == {0}
        assert {r.target for r in s.routes} == {v.id for v in s.vessels} - split
        for r in s.routes:
            chain = r.vessels
            assert s.vessels[chain[0]].parent is None and chain[-1] == r.target
            assert all(s.vessels[c].parent == p for p, c in zip(chain, chain[1:]))
            np.testing.assert_allclose(r.path_rc[0], s.vessels[chain[0]].points_rc[0])
            np.testing.assert_allclose(r.path_rc[-1], s.vessels[r.target].points_rc[-1])
            assert np.linalg.norm(np.diff(r.path_rc, axis=0), axis=1).max() < 4.0  # one continuous path


def _line(vid, parent, branch_index, start, direction, k=11):
    t = np.arange(k, dtype=float)[:, None]
    rc = np.asarray(start, float) + t * np.asarray(direction, float)
    pts = np.concatenate([rc, np.zeros((k, 1))], axis=1)
    ones = np.ones(k)
    return Vessel(vid, f"v{vid}", parent, branch_index, pts, ones, rc, ones, ones)


def test_route_passes_only_crossings_on_its_own_part_of_each_vessel():
    # LM (0) runs 10 px down; LAD (1) and LCX (2) leave its end; D1 (3) leaves LAD at index 4
    vessels = [
        _line(0, None, -1, (0, 0), (1, 0)),
        _line(1, 0, 10, (10, 0), (1, 1)),
        _line(2, 0, 10, (10, 0), (1, -1)),
        _line(3, 1, 4, (14, 4), (0, 1)),
    ]
    crossings = [
        Crossing(np.zeros(2), 2, 3, 5.0, index_a=6, index_b=2),  # LCX index 6 x D1
        Crossing(np.zeros(2), 0, 3, 5.0, index_a=3, index_b=8),  # LM index 3 x D1
        Crossing(np.zeros(2), 1, 2, 5.0, index_a=8, index_b=9),  # LAD beyond D1's origin x LCX
    ]
    routes = {r.target: r for r in true_routes(vessels, crossings)}
    assert set(routes) == {1, 2, 3}  # LAD's own distal end is a target too; LM ends in a split
    assert routes[3].vessels == [0, 1, 3] and routes[3].crossings == [0, 1]  # not LAD index 8 > 4
    assert routes[1].crossings == [1, 2]
    assert routes[2].crossings == [0, 1, 2]
    assert len(routes[3].path_rc) == 11 + 4 + 10


def test_crossings_are_common_enough_for_planning(samples):
    counts = [len(s.crossings) for s in samples]
    assert np.mean(counts) >= 1.0
    assert any(r.crossings for s in samples for r in s.routes)


def test_config_from_plain_dict_and_clear_errors():
    cfg = PhantomConfig.from_dict({"size": 64, "primary_angle_deg": [-10, 10], "trees": ["left"], "difficulty": "hard"})
    assert cfg.primary_angle_deg == (-10.0, 10.0) and cfg.trees == ("left",) and cfg.difficulty == 1.0
    assert cfg.image_params()["contrast_per_mm"] < PhantomConfig().image_params()["contrast_per_mm"]
    with pytest.raises(ValueError, match="unknown phantom parameters \\['sise'\\]"):
        PhantomConfig.from_dict({"sise": 64})
    with pytest.raises(ValueError, match="unknown tree 'middle'"):
        PhantomConfig(trees=("middle",))
    with pytest.raises(ValueError, match="difficulty must lie in \\[0, 1\\]"):
        PhantomConfig(difficulty=1.5)


def test_difficulty_and_catheter_change_the_image_but_not_the_ground_truth():
    easy, hard = (
        generate_phantom(2, {"size": 128, "difficulty": 0.0}),
        generate_phantom(2, {"size": 128, "difficulty": 1.0}),
    )
    np.testing.assert_array_equal(easy.mask, hard.mask)
    assert len(easy.crossings) == len(hard.crossings)
    assert vessel_contrast(hard.image, hard.mask) < 0.7 * vessel_contrast(easy.image, easy.mask)
    with_cath, without = generate_phantom(2, {"size": 128}), generate_phantom(2, {"size": 128, "catheter": False})
    np.testing.assert_array_equal(with_cath.mask, without.mask)  # the catheter is never vessel
    darker = (without.image - with_cath.image) > 0.05
    assert darker.sum() > 50 and darker[~with_cath.mask].sum() > 0.8 * darker.sum()


def test_centreline_graph_is_the_tree_with_bifurcations_at_degree_three(samples):
    for s in samples:
        graph = centreline_graph(s.vessels)
        assert nx.is_tree(graph)
        assert graph.number_of_nodes() == sum(len(v.points_rc) for v in s.vessels) - (len(s.vessels) - 1)
        branch_points = {(v.parent, v.branch_index) for v in s.vessels if v.parent is not None}
        assert {n for n, d in graph.degree() if d >= 3} == branch_points
        # leaves: the ostium and one distal end per true route
        assert sum(d == 1 for _, d in graph.degree()) == 1 + len(s.routes)
        for route in s.routes:
            end = (route.target, len(s.vessels[route.target].points_rc) - 1)
            path = nx.shortest_path(graph, (route.vessels[0], 0), end)
            assert len(path) == len(route.path_rc)
            np.testing.assert_allclose([graph.nodes[n]["rc"] for n in path], route.path_rc)
