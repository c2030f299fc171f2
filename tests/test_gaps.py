"""Routes over a broken mask (angionav.graph.gaps): gap edges and point extensions on minimal paths."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from torch import nn

from angionav.errors import PointError
from angionav.graph import gaps as G
from angionav.outputs import write_outputs
from angionav.pipeline import Pipeline
from angionav.plan_cli import summary
from angionav.planning import PlanningError
from angionav.segmentation.inference import Segmenter


class FixedProbs(nn.Module):
    """A 'network' that returns the logits of a fixed probability map, whatever the image."""

    def __init__(self, probs: np.ndarray) -> None:
        super().__init__()
        p = np.clip(probs, 1e-4, 1 - 1e-4)
        self.register_buffer("logits", torch.from_numpy(np.log(p / (1 - p))).float()[None, None])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.logits.expand(len(x), -1, -1, -1)


def broken_vessel(shape=(64, 128), gap=(50, 62), faint=0.4, tail_to=None):
    """A horizontal vessel (rows 30..33) with a gap of columns ``gap`` where the probability is only ``faint``
    (below the 0.5 threshold, so the mask breaks), optionally a faint tail (p 0.3) from column 100 on."""
    probs = np.full(shape, 0.01)
    probs[30:34, 5 : shape[1] - 5] = 0.95
    probs[30:34, gap[0] : gap[1]] = faint
    if tail_to is not None:
        probs[30:34, 100:] = 0.01
        probs[30:34, 100:tail_to] = 0.3
    image = np.where(probs > 0.2, 0.3, 0.8).astype(np.float32)
    return image, probs


def pipeline(probs, **gaps) -> Pipeline:
    seg = Segmenter(FixedProbs(probs), threshold=0.5)
    return Pipeline(seg, planner="dijkstra", gaps=gaps if gaps else {}, graph_cfg={"min_spur_length": 3})


def test_gap_bridged_by_minimal_path_on_a_broken_vessel():
    _, probs = broken_vessel()
    mask = probs >= 0.5
    bridges = G.find_gap_bridges(mask, probs, G.GapSettings())
    assert len(bridges) == 1
    b = bridges[0]
    off = b.path_rc[b.off_mask]
    # the minimal path stays in the faint vessel (rows 30..33) across the gap's 12 columns
    assert off[:, 0].min() >= 30 and off[:, 0].max() <= 33
    assert set(range(50, 62)) <= set(off[:, 1].tolist())
    assert b.mean_prob == pytest.approx(0.4, abs=1e-6)
    assert 11 <= b.length_px <= 15


def looped_break(faint=0.4):
    """A vessel along row 50 broken at columns 100-108, whose far side still hangs on the same mask piece, far
    round a loop (down column 196, back along row 138, up column 11): one piece, so no piece-joining gap edge."""
    m = np.zeros((160, 220), bool)
    m[49:52, 10:100] = m[49:52, 109:200] = m[49:140, 195:198] = m[137:140, 10:198] = m[49:140, 10:13] = True
    probs = np.where(m, 0.95, 0.02)
    probs[49:52, 100:109] = faint
    return m, probs


def test_same_piece_bridge_over_a_break_whose_sides_join_only_far_round():
    mask, probs = looped_break()
    assert G.find_gap_bridges(mask, probs, G.GapSettings()) == []  # off by default: pieces only
    bridges = G.find_gap_bridges(mask, probs, G.GapSettings(same_piece_detour=3.0))
    assert len(bridges) == 1  # the two endpoints facing each other give one bridge
    off = bridges[0].path_rc[bridges[0].off_mask]
    assert set(range(100, 109)) <= set(off[:, 1].tolist()) and off[:, 0].min() >= 49 and off[:, 0].max() <= 51
    assert bridges[0].mean_prob == pytest.approx(0.4)
    # too faint for a same-piece bridge (same_piece_min_prob 0.1), though enough for a piece-joining one (0.01)
    mask, probs = looped_break(faint=0.05)
    assert G.find_gap_bridges(mask, probs, G.GapSettings(same_piece_detour=3.0)) == []


def test_same_piece_bridge_needs_a_detour_and_the_vessel_direction():
    mask, probs = looped_break()
    # a way round beside the break, within the search window (about 95 px against 10 px straight): near at
    # detour 10 (limit 120 px), far at detour 3 (limit 50 px)
    mask[49:60, 79:82] = mask[57:60, 79:128] = mask[49:60, 125:128] = True
    probs = np.maximum(probs, 0.95 * mask)
    assert G.find_gap_bridges(mask, probs, G.GapSettings(same_piece_detour=10.0)) == []
    assert len(G.find_gap_bridges(mask, probs, G.GapSettings(same_piece_detour=3.0))) == 1
    # a tip that points away from the other piece's pixels is not bridged to them
    m = np.zeros((80, 80), bool)
    m[10:13, 10:60] = m[10:60, 57:60] = m[57:60, 20:60] = True  # a U, its lower arm ending at column 20
    p = np.where(m, 0.95, 0.02)
    p[20:57, 18:23] = 0.5  # a faint stripe from that tip up to the upper arm, at right angles to the tip's vessel
    assert G.find_gap_bridges(m, p, G.GapSettings(same_piece_detour=3.0)) == []


def test_no_gap_edge_where_the_image_shows_no_vessel():
    _, probs = broken_vessel(faint=0.001)  # below the default min_gap_prob (0.01)
    assert G.find_gap_bridges(probs >= 0.5, probs, G.GapSettings()) == []


def test_pipeline_routes_over_the_gap_and_flags_it(tmp_path):
    image, probs = broken_vessel()
    with pytest.raises(PlanningError, match="different vessel components"):
        Pipeline(Segmenter(FixedProbs(probs)), planner="dijkstra").plan(image, [10, 31], [115, 31])
    result = pipeline(probs).plan(image, [10, 31], [115, 31])
    assert result.gap_edges == 1
    assert [p["kind"] for p in result.off_mask] == ["gap"]
    part = result.off_mask[0]
    assert part["mean_prob"] == pytest.approx(0.4, abs=1e-6)
    assert 50 <= part["rc"][:, 1].min() and part["rc"][:, 1].max() <= 62
    assert result.graph.edge_attrs["gap_kind"].max() == G.GAP
    png, js = write_outputs(result, tmp_path, "r")
    record = json.loads(js.read_text())
    assert record["off_mask"][0]["kind"] == "gap" and record["off_mask"][0]["mean_prob"] == pytest.approx(0.4)
    # plan.py's line names the stretch for the operator to check; a route on the mask has no such note
    assert f"; 1 stretch off the vessel mask ({part['length_px']:.0f} px): check" in summary(result)
    on_mask = pipeline(probs).plan(image, [10, 31], [45, 31])
    assert on_mask.off_mask == [] and "off the vessel mask" not in summary(on_mask)


def test_off_mask_target_within_reach_is_connected_and_flagged():
    image, probs = broken_vessel(gap=(0, 0), tail_to=123)
    target = [120, 31]  # 21 px beyond the mask's end at column 99, on the faint tail
    with pytest.raises(PointError, match="from the nearest vessel"):
        Pipeline(Segmenter(FixedProbs(probs)), planner="dijkstra").plan(image, [10, 31], target)
    result = pipeline(probs).plan(image, [10, 31], target)
    kinds = [p["kind"] for p in result.off_mask]
    assert kinds == ["target_extension"]
    assert result.off_mask[0]["mean_prob"] == pytest.approx(0.3, abs=0.02)
    assert result.route_pixels_rc[-1][1] >= 118
    assert result.to_json()["off_mask"][0]["kind"] == "target_extension"


def test_target_beyond_reach_is_a_one_line_error():
    image, probs = broken_vessel(shape=(64, 260), gap=(0, 0))
    probs[:, 120:] = 0.01
    with pytest.raises(PointError) as err:
        pipeline(probs, reach_px=80.0).plan(image, [10, 31], [240, 31])
    message = str(err.value)
    assert "\n" not in message and "target [240, 31] is 121.0 px from the nearest vessel" in message
    assert "reach of 80 px" in message


def test_pieces_of_source_and_target_joined_beyond_the_gap_edge_length():
    # a 55 px break: longer than max_gap_px (40), so no gap edge; connect_px joins the two pieces of the points
    image, probs = broken_vessel(gap=(40, 95), faint=0.3)
    mask = probs >= 0.5
    short = dict(max_gap_px=40.0, vesselness_weight=0.0)
    assert G.find_gap_bridges(mask, probs, G.GapSettings(**short)) == []
    with pytest.raises(PlanningError, match="different vessel components"):
        pipeline(probs, connect_px=0.0, **short).plan(image, [10, 31], [115, 31])
    result = pipeline(probs, connect_px=80.0, **short).plan(image, [10, 31], [115, 31])
    assert [p["kind"] for p in result.off_mask] == ["gap"]
    part = result.off_mask[0]
    assert part["mean_prob"] == pytest.approx(0.3, abs=0.02)
    assert 38 <= part["rc"][:, 1].min() and part["rc"][:, 1].max() <= 97
    # not plausible: the same break with no vessel in the probabilities stays unjoined
    _, empty = broken_vessel(gap=(40, 95), faint=0.01)
    strict = G.GapSettings(connect_px=80.0, min_gap_prob=0.1)
    assert G.connect_points(empty >= 0.5, empty, (31, 10), (31, 115), strict) is None
    # too long for the setting
    assert G.connect_points(mask, probs, (31, 10), (31, 115), G.GapSettings(connect_px=40.0)) is None


def test_connect_points_leaves_points_on_one_piece_alone():
    _, probs = broken_vessel(gap=(0, 0))
    assert G.connect_points(probs >= 0.5, probs, (31, 10), (31, 115), G.GapSettings(connect_px=80.0)) is None


def test_vesselness_guides_a_link_the_model_gives_no_probability():
    # the model sees nothing in the break (p 0.001), but the image shows a dark vessel there
    image, probs = broken_vessel(gap=(50, 62), faint=0.001)
    image[30:34, 50:62] = 0.3
    mask = probs >= 0.5
    strict = dict(connect_px=80.0, min_gap_prob=0.1)
    assert G.find_gap_bridges(mask, probs, G.GapSettings(**strict)) == []
    with pytest.raises(PlanningError, match="different vessel components"):
        pipeline(probs, vesselness_weight=0.0, **strict).plan(image, [10, 31], [115, 31])
    result = pipeline(probs, vesselness_weight=0.5, **strict).plan(image, [10, 31], [115, 31])
    assert [p["kind"] for p in result.off_mask] == ["gap"]
    part = result.off_mask[0]
    assert part["rc"][:, 0].min() >= 29 and part["rc"][:, 0].max() <= 34  # along the dark vessel, not around it
    assert part["mean_prob"] < 0.01  # reported: the model's probability, not the vesselness
    v = G.vesselness_probability(image, mask)
    assert v[31, 56] > 0.3 and v[10, 56] < 0.05


def test_vesselness_guides_an_extension_to_a_target_the_model_misses():
    image, probs = broken_vessel(gap=(0, 0))
    probs[30:34, 100:] = 0.001  # the model stops at column 99 ...
    image[30:34, 100:123] = 0.3  # ... but the image shows the vessel going on
    target = [120, 31]
    with pytest.raises(PointError, match="no plausible vessel path"):
        pipeline(probs, vesselness_weight=0.0).plan(image, [10, 31], target)
    result = pipeline(probs, vesselness_weight=0.5).plan(image, [10, 31], target)
    assert [p["kind"] for p in result.off_mask] == ["target_extension"]
    assert result.off_mask[0]["rc"][:, 0].max() <= 34 and result.route_pixels_rc[-1][1] >= 118


def test_sato_dark_equals_skimage_sato():
    from skimage.filters import sato

    rng = np.random.default_rng(0)
    image, _ = broken_vessel(shape=(80, 96))
    image = (image + 0.05 * rng.standard_normal(image.shape)).astype(np.float32)
    image[10:60, 70:72] -= 0.4  # a thin vertical vessel besides the horizontal one
    ours = G.sato_dark(image, (1.0, 2.0, 3.0))
    ref = sato(image, sigmas=(1.0, 2.0, 3.0), black_ridges=True, mode="reflect")
    np.testing.assert_allclose(ours, ref, rtol=1e-4, atol=1e-5 * float(ref.max()))
    assert ours[30:34, 30].max() > 5 * np.median(ours)  # the filter answers on the vessel


def test_gap_cost_factor_prefers_the_vessel_over_a_gap_shortcut():
    from angionav.graph.build import build_vessel_graph
    from angionav.planning import plan_route

    # a U-shaped vessel whose two arms are also joined by a painted gap: with a high gap cost the route follows
    # the vessel around, with cost factor 1 it takes the shorter gap.
    mask = np.zeros((60, 60), bool)
    mask[10:13, 4:50] = mask[40:43, 4:50] = mask[10:43, 47:50] = True
    kind = np.zeros(mask.shape, np.uint8)
    kind[13:40, 20:21] = G.GAP
    painted = mask | (kind > 0)
    graph = build_vessel_graph(painted, min_spur_length=2)
    G.annotate_edges(graph, kind, np.where(painted, 0.9, 0.01))
    assert graph.edge_attrs["gap_kind"].max() == G.GAP
    short = plan_route(graph, (11, 6), (41, 6), gap_cost_factor=1.0)
    around = plan_route(graph, (11, 6), (41, 6), gap_cost_factor=5.0)
    assert around.pixel_path[:, 1].max() >= 47 > short.pixel_path[:, 1].max()


def test_gap_eval_failure_kinds():
    from angionav.evaluation.gap_eval import failure_kind

    assert failure_kind("source [1, 2] is 30.0 px from the nearest vessel: beyond the reach of 80 px") == "source_far"
    assert failure_kind("target [1, 2] is 30.0 px from the nearest vessel (limit 15 px") == "target_far"
    assert failure_kind("source and target lie on different vessel components: ...") == "components"
    assert failure_kind("planner 'dijkstra' found no route") == "other"


def test_gap_eval_scores_routes_and_sanity_rows_on_arcade_cases():
    """The whole-pipeline ARCADE evaluation judges routes with Table III's scorers, and its sanity rows separate:
    the true route passes every scorer; the straight line from source to target passes fewer (on ARCADE it can
    pass where the labelled vessel is nearly straight: arcade-val-1-6, the first case, is)."""
    from pathlib import Path

    import pytest

    repo = Path(__file__).resolve().parents[1]
    arcade = repo.parent / "shared" / "data" / "arcade"
    if not (arcade / "syntax" / "val").is_dir():
        pytest.skip("ARCADE data (../shared/data/arcade) not present")
    from angionav.evaluation.gap_eval import run

    report = run(
        repo / "models" / "arcade_scarunet",
        str(repo / "experiments" / "cases" / "arcade_val.jsonl"),
        str(arcade),
        max_cases=3,
        progress=False,
    )
    sanity = report["summary"]["sanity"]
    assert sanity["true_route"] == {"cases": 3, "topological": 3, "arrived_two_sided": 3, "arrived": 3}
    assert sanity["straight_line"]["topological"] < 3 and sanity["straight_line"]["arrived_two_sided"] < 3
    for row in report["per_case"]:
        assert isinstance(row["topological"], bool) and isinstance(row["arrived_two_sided"], bool)
        if row["error"]:
            assert not (row["topological"] or row["arrived_two_sided"] or row["arrived"])
    on = report["summary"]["gaps_on"]
    assert on["topological"] == sum(r["topological"] for r in report["per_case"] if r["setting"] == "gaps_on")


def test_near_target_off_the_mask_is_extended_with_extend_near_px():
    """A target 10 px beyond the mask's end (within max_point_distance_px, 15) is snapped by default, so the route
    stops short of it with gaps.extend_near_px=0; with the default (3 px) it is connected along the faint tail and
    the route reaches it. A near target without a plausible extension is still snapped, not refused."""
    image, probs = broken_vessel(gap=(0, 0), tail_to=123)
    target = [109, 31]  # the mask ends at column 99
    assert G.GapSettings().extend_near_px == 3.0
    short = pipeline(probs, extend_near_px=0.0).plan(image, [10, 31], target)
    assert short.off_mask == [] and short.route_pixels_rc[-1][1] <= 100
    reached = pipeline(probs, extend_near_px=3.0).plan(image, [10, 31], target)
    assert [p["kind"] for p in reached.off_mask] == ["target_extension"]
    assert abs(int(reached.route_pixels_rc[-1][1]) - 109) <= 1
    image, probs = broken_vessel(gap=(0, 0), tail_to=100)
    probs[:, 100:] = 0.001  # nothing beyond the mask's end: no plausible extension (min_point_prob 0.01)
    snapped = pipeline(probs, extend_near_px=3.0, vesselness_weight=0.0).plan(image, [10, 31], target)
    assert snapped.off_mask == [] and snapped.route_pixels_rc[-1][1] <= 100
