"""Case files (JSON Lines) and case generation from the phantom and ARCADE."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from angionav.planning.case_generation import TEST_SEED_START, phantom_cases, phantom_label_map
from angionav.planning.cases import Case, load_inputs, read_cases, write_cases
from angionav.planning.metrics import CaseCrossing


def test_jsonl_round_trip_keeps_every_field_and_uses_xy(tmp_path):
    case = Case(
        id="c1",
        image="img.npy",
        source_rc=(10.0, 3.0),
        target_rc=(40.5, 60.0),
        mask="mask.npy",
        true_route_rc=np.array([[10.0, 3.0], [11.0, 4.0]]),
        crossings=[CaseCrossing(rc=(20.0, 30.0), radius_px=7.5, vessels=(1, 2), on_route=True)],
        route_labels=[1, 3],
        related=[(1, 3)],
        spacing=(0.3, 0.3),
        meta={"note": "x"},
    )
    path = write_cases(tmp_path / "cases.jsonl", [case, case])
    lines = path.read_text().splitlines()
    assert len(lines) == 2
    obj = json.loads(lines[0])
    assert obj["source"] == [3.0, 10.0] and obj["target"] == [60.0, 40.5]  # [x, y]
    assert obj["crossings"][0]["xy"] == [30.0, 20.0]
    back = read_cases(path)[0]
    assert back.source_rc == case.source_rc and back.target_rc == case.target_rc
    np.testing.assert_allclose(back.true_route_rc, case.true_route_rc)
    assert back.crossings == case.crossings and back.related_pairs() == {frozenset((1, 3))}
    assert back.is_crossing_case and back.spacing == (0.3, 0.3) and back.meta == {"note": "x"}


def test_minimal_user_case_and_its_files(tmp_path):
    img = np.zeros((16, 16), np.float32)
    np.save(tmp_path / "img.npy", img)
    np.save(tmp_path / "mask.npy", img > -1)
    (tmp_path / "c.jsonl").write_text(
        '{"image": "img.npy", "mask": "mask.npy", "source": [1, 2], "target": [3, 4]}\n\n'
    )
    case = read_cases(tmp_path / "c.jsonl")[0]
    assert case.source_rc == (2.0, 1.0) and not case.is_crossing_case and case.dataset == "user"
    inputs = load_inputs(case, tmp_path)
    assert inputs.mask.all() and inputs.label_map is None and inputs.spacing == (1.0, 1.0)


def test_missing_key_and_bad_json_name_the_line(tmp_path):
    (tmp_path / "a.jsonl").write_text('{"image": "x.png", "source": [1, 2]}\n')
    with pytest.raises(ValueError, match=r"a.jsonl:1: missing required key 'target'"):
        read_cases(tmp_path / "a.jsonl")
    (tmp_path / "b.jsonl").write_text('{"image": "x.png", "source": [1, 2], "target": [1, 2]}\n{oops\n')
    with pytest.raises(ValueError, match=r"b.jsonl:2: not valid JSON"):
        read_cases(tmp_path / "b.jsonl")


def test_phantom_cases_follow_the_phantom_truth():
    from angionav.data.phantom.generate import generate_phantom

    seed = TEST_SEED_START
    cases = phantom_cases([seed])
    sample = generate_phantom(seed)
    crossing_routes = [r for r in sample.routes if r.crossings]
    assert len(cases) == len(crossing_routes) > 0
    for case, route in zip(cases, crossing_routes):
        assert case.is_crossing_case and case.image == f"phantom:{seed}"
        assert case.route_labels == route.vessels
        assert [i for i, c in enumerate(case.crossings) if c.on_route] == route.crossings
        np.testing.assert_allclose(case.source_rc, route.path_rc[0])
        # The stored route is a simplified polyline within 0.25 px of the phantom's.
        from scipy.spatial import cKDTree

        from angionav.planning.metrics import densify

        gap, _ = cKDTree(densify(case.true_route_rc, 0.05)).query(route.path_rc)
        assert gap.max() <= 0.26 and len(case.true_route_rc) < len(route.path_rc)
    inputs = load_inputs(cases[0])
    np.testing.assert_array_equal(inputs.mask, sample.mask)
    stale = Case(**{**cases[0].__dict__, "meta": {"mask_sha1": "0" * 16}})
    with pytest.raises(ValueError, match="generator changed"):
        load_inputs(stale)
    # Label map: inside the mask only; on a vessel's own centreline pixel it names that vessel.
    assert ((inputs.label_map >= 0) == sample.mask).all()
    v = sample.vessels[cases[0].route_labels[-1]]
    mid = np.rint(v.points_rc[len(v.points_rc) // 2]).astype(int)
    assert inputs.label_map[mid[0], mid[1]] == v.id


def test_phantom_label_map_picks_the_nearest_centreline():
    class V:
        def __init__(self, vid, pts):
            self.id, self.points_rc = vid, np.asarray(pts, float)

    class S:
        mask = np.zeros((10, 10), bool)
        mask[:, :] = True
        vessels = [V(0, [[2, 0], [2, 9]]), V(1, [[7, 0], [7, 9]])]

    lab = phantom_label_map(S())
    assert (lab[:5] == 0).all() and (lab[5:] == 1).all()


@pytest.mark.real_data
def test_arcade_cases_are_syntax_chains(arcade_root):
    from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT
    from angionav.planning.case_generation import arcade_cases
    from angionav.planning.metrics import path_labels

    cases = arcade_cases(arcade_root, "val", names=["4"])
    assert cases
    seg = load_inputs(cases[0], arcade_root=arcade_root).label_map
    for case in cases:
        chain = [SYNTAX_NAMES[c] for c in case.route_labels]
        assert chain[0] in ("1", "5") and chain == case.meta["chain"]
        assert all(p in SYNTAX_PARENT[c] for p, c in zip(chain[:-1], chain[1:]))
        labels = set(path_labels(case.true_route_rc, seg).tolist()) - {-1}
        assert set(case.route_labels) <= labels


def test_lineage_pairs_hold_every_ancestor():
    from angionav.planning.case_generation import lineage_pairs

    # 0 -> 1 -> 3, 0 -> 2; 4 has two possible parents (1 or 2), as SYNTAX "9" has 6 or 7.
    pairs = lineage_pairs({0: (), 1: (0,), 2: (0,), 3: (1,), 4: (1, 2)})
    assert pairs == [(0, 1), (0, 2), (0, 3), (0, 4), (1, 3), (1, 4), (2, 4)]


def test_arcade_polygon_crossings_skip_parent_child_and_siblings(tmp_path):
    from angionav.data.arcade import SYNTAX_NAMES
    from angionav.planning.case_generation import arcade_polygon_crossings

    idx = {n: i for i, n in enumerate(SYNTAX_NAMES)}

    def rect(cls, r0, c0, r1, c1):  # YOLO polygon, normalised x y pairs
        pts = [(c0, r0), (c1, r0), (c1, r1), (c0, r1)]
        return f"{cls} " + " ".join(f"{x / 100:.4f} {y / 100:.4f}" for x, y in pts)

    lines = [
        rect(idx["6"], 40, 0, 50, 60),  # LAD proximal, horizontal
        rect(idx["7"], 40, 55, 50, 100),  # its child: overlaps 6 where they join
        rect(idx["13"], 0, 20, 100, 30),  # distal LCX (child of 11) crossing the LAD: unrelated
        rect(idx["11"], 0, 40, 45, 48),
    ]  # LCX proximal: a sibling of 6 (both leave 5), overlapping it
    (tmp_path / "a.txt").write_text("\n".join(lines) + "\n")
    found = arcade_polygon_crossings(tmp_path / "a.txt", (100, 100))
    assert [tuple(SYNTAX_NAMES[s] for s in c["segments"]) for c in found] == [("6", "13")]
    assert found[0]["area_px"] >= 90 and abs(found[0]["rc"][0] - 45) < 1.5 and abs(found[0]["rc"][1] - 25) < 1.5


def test_end_clearance_flags_a_point_on_another_vessel():
    from types import SimpleNamespace

    from angionav.planning.case_generation import AMBIGUOUS_END_PX, end_clearance_px

    line = np.stack([np.full(50, 20.0), np.arange(50.0)], 1)  # a horizontal vessel, radius 3, at row 20
    other = SimpleNamespace(id=1, points_rc=line, radius_px=np.full(50, 3.0))
    own = SimpleNamespace(id=0, points_rc=line[:, ::-1], radius_px=np.full(50, 3.0))
    sample = SimpleNamespace(vessels=[own, other])
    assert end_clearance_px(sample, (21.0, 10.0), {0}) == pytest.approx(-2.0)  # inside the other lumen
    assert end_clearance_px(sample, (30.0, 10.0), {0}) == pytest.approx(7.0)
    assert end_clearance_px(sample, (21.0, 10.0), {0, 1}) == np.inf  # only the route's own vessels
    assert end_clearance_px(sample, (24.5, 10.0), {0}) < AMBIGUOUS_END_PX < end_clearance_px(sample, (26.0, 10.0), {0})


def test_committed_crossing_cases_carry_the_end_tags():
    from angionav.planning.cases import read_cases

    cases = read_cases(Path(__file__).resolve().parents[1] / "experiments/cases/phantom_crossings_test.jsonl")
    flags = [c.meta["ambiguous_end"] for c in cases]
    assert len(cases) == 301 and 0 < sum(flags) < len(cases)
    assert all(len(c.meta["end_clearance_px"]) == 2 for c in cases)
