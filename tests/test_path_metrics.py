"""Disambiguation success and target arrival on hand-built paths with hand-computed answers."""

from __future__ import annotations

import numpy as np
import pytest

from angionav.planning.metrics import CaseCrossing, disambiguation_success, path_labels, route_coverage, target_arrival


def row_path(row, c0, c1):
    cols = np.arange(c0, c1 + 1) if c1 >= c0 else np.arange(c0, c1 - 1, -1)
    return np.stack([np.full(len(cols), row), cols], 1)


def col_path(col, r0, r1):
    return row_path(col, r0, r1)[:, ::-1]


def test_coverage_is_the_length_fraction_within_tolerance():
    path = row_path(10, 0, 20)  # 20 px long
    true = np.array([[10.0, 0.0], [10.0, 10.0]])  # cols 0..12 lie within 2 px
    # weights: col 0 -> 0.5, cols 1..12 -> 1 each: 12.5 of 20 px.
    assert route_coverage(path, true, tol_px=2.0) == pytest.approx(12.5 / 20)
    assert route_coverage(path, true, tol_px=10.0) == pytest.approx(1.0)


def test_target_arrival_needs_both_reaching_and_90_percent_on_route():
    true = np.array([[10.0, 0.0], [10.0, 40.0]])
    on = row_path(11, 0, 40)  # 1 px off the true route everywhere
    assert target_arrival(on, true, (10, 40))
    assert not target_arrival(on[:30], true, (10, 40))  # stops 11 px short
    detour = np.concatenate(
        [row_path(10, 0, 15), col_path(15, 11, 20), row_path(20, 16, 30), col_path(30, 19, 10), row_path(10, 31, 40)]
    )
    # Off the true route: rows 13..20 at col 15 and 30 plus row 20 -> well over 10 % of the length.
    assert not target_arrival(detour, true, (10, 40))
    near = np.concatenate([row_path(10, 0, 37), [[11, 38], [12, 39], [12, 40]]])
    assert target_arrival(near, true, (10, 40))


def crossing_world():
    """Vessel 1 along row 32, vessel 2 along col 32; they cross at (32, 32). Vessel 3 (child of 1) leaves
    vessel 1 at col 10 downwards."""
    lab = np.full((64, 64), -1, dtype=np.int16)
    lab[30:35, :] = 1
    lab[:, 30:35] = 2
    lab[35:, 8:13] = 3
    cross = CaseCrossing(rc=(32.0, 32.0), radius_px=5.0, vessels=(1, 2), on_route=True)
    return lab, cross


def test_straight_through_the_crossing_succeeds_and_turning_fails():
    lab, cross = crossing_world()
    straight = row_path(32, 0, 63)
    assert disambiguation_success(straight, lab, [cross], route_labels={1}, related=set())
    turn = np.concatenate([row_path(32, 0, 32), col_path(32, 33, 63)])
    assert not disambiguation_success(turn, lab, [cross], route_labels={1}, related=set())


def test_a_route_that_misses_a_crossing_on_the_true_route_fails():
    lab, cross = crossing_world()
    assert not disambiguation_success(row_path(32, 0, 20), lab, [cross], route_labels={1}, related=set())


def test_shortcut_through_an_off_route_crossing_fails_but_passing_it_straight_is_fine():
    lab, cross = crossing_world()
    off = CaseCrossing(rc=cross.rc, radius_px=5.0, vessels=(1, 2), on_route=False)
    # True route: vessel 1 then its child 3 at col 10; the crossing is not on it.
    to_child = np.concatenate([row_path(32, 0, 10), col_path(10, 33, 63)])
    assert disambiguation_success(to_child, lab, [off], route_labels={1, 3}, related={frozenset((1, 3))})
    shortcut = np.concatenate([col_path(32, 0, 32), row_path(32, 31, 0)])
    assert not disambiguation_success(shortcut, lab, [off], route_labels={1}, related=set())
    passing = col_path(32, 0, 63)
    assert disambiguation_success(passing, lab, [off], route_labels={2}, related=set())


def test_parent_child_change_at_a_crossing_of_those_two_vessels_is_a_switch():
    lab, cross = crossing_world()
    turn = np.concatenate([row_path(32, 0, 32), col_path(32, 33, 63)])
    # Even when 1 and 2 are parent and child elsewhere, changing between them at their crossing is a shortcut.
    assert not disambiguation_success(turn, lab, [cross], route_labels={1, 2}, related={frozenset((1, 2))})


def test_unlabelled_pixels_take_the_nearest_label_within_reach():
    lab, _ = crossing_world()
    labels = path_labels(np.array([[28, 5], [26, 5], [40, 20]]), lab)
    assert labels.tolist() == [1, -1, -1]  # 2 px from row 30 -> 1; 4 px -> none; far -> none


def crossing_case_file(tmp_path):
    """A case file for the hand-built crossing (image, mask, label map, true route LM + LAD); returns (path, case)."""
    from planning_graphs import E_LAD_D, E_LAD_P, E_LCX_D, E_LCX_P, E_LM, crossing_graph
    from scipy.spatial import cKDTree

    from angionav.planning.cases import Case, write_cases

    g = crossing_graph()
    vessels = {0: [E_LM], 1: [E_LAD_P, E_LAD_D], 2: [E_LCX_P, E_LCX_D]}
    pts = np.concatenate([g.edge_paths[e] for v in vessels.values() for e in v])
    owner = np.concatenate([np.full(len(g.edge_paths[e]), v) for v, es in vessels.items() for e in es])
    rr, cc = np.nonzero(g.mask)
    labels = np.full(g.mask.shape, -1, np.int64)
    labels[rr, cc] = owner[cKDTree(pts).query(np.stack([rr, cc], 1))[1]]
    np.save(tmp_path / "image.npy", np.where(g.mask, 0.3, 0.9).astype(np.float32))
    np.save(tmp_path / "mask.npy", g.mask)
    np.save(tmp_path / "labels.npy", labels)
    true = np.concatenate([g.edge_paths[E_LM], g.edge_paths[E_LAD_P][1:], g.edge_paths[E_LAD_D][1:]]).astype(float)
    case = Case(
        id="x",
        image="image.npy",
        mask="mask.npy",
        labels="labels.npy",
        source_rc=(2.0, 32.0),
        target_rc=(58.0, 42.0),
        true_route_rc=true,
        route_labels=[0, 1],
        related=[(0, 1), (0, 2)],
        crossings=[CaseCrossing(rc=(50.0, 32.0), radius_px=8.0, vessels=(1, 2), on_route=True)],
    )
    path = write_cases(tmp_path / "cases.jsonl", [case])
    return path, case


def threshold_segmenter():
    """A 'trained' 1x1-conv segmenter with known output: vessel iff intensity < 0.5 (the case images are 0.3 / 0.9)."""
    import torch

    from angionav.segmentation.inference import Segmenter

    net = torch.nn.Conv2d(1, 1, 1)
    with torch.no_grad():
        net.weight.fill_(-40.0), net.bias.fill_(20.0)
    return Segmenter(net.eval(), 0.5, None, 1, run_id="toy/threshold")


def test_table3_scores_each_planner_on_a_case_file(tmp_path):
    """End to end on a hand-built crossing through Pipeline: the real graph builder, both baselines, both metrics."""
    from angionav.evaluation.table3 import PlanningRequestError, Variant, run_cases
    from angionav.planning.cases import Case, read_cases, write_cases

    path, case = crossing_case_file(tmp_path)
    both = Variant("", ["dijkstra", "heuristic"])
    rows, per_case = run_cases(read_cases(path), both, base_dir=tmp_path, graph_cfg={"min_spur_length": 3.0})
    by = {r["planner"]: r for r in per_case}
    assert not by["dijkstra"]["disambiguation"] and not by["dijkstra"]["arrival"]
    assert by["heuristic"]["disambiguation"] and by["heuristic"]["arrival"]
    rows = {r["planner"]: r for r in rows}
    assert rows["heuristic"]["disambiguation"].startswith("1 / 1 (100.0%)") and rows["dijkstra"]["cases"] == 1
    assert rows["dijkstra"]["paper_disambiguation"] == "12 / 20"
    # The whole-pipeline path: masks from a segmenter (a threshold of the image) give the same answer.
    pred_rows, pred = run_cases(
        read_cases(path), both, threshold_segmenter(), "predicted", tmp_path, graph_cfg={"min_spur_length": 3.0}
    )
    assert [(r["planner"], r["disambiguation"], r["arrival"]) for r in pred] == [
        ("dijkstra", False, False),
        ("heuristic", True, True),
    ]
    assert {r["masks"] for r in pred_rows} == {"predicted"}
    with pytest.raises(PlanningRequestError, match="needs a segmentation run"):
        run_cases(read_cases(path), both, None, "predicted", tmp_path)
    # Without a label map the on-route crossing is still judged against the true route.
    unlabelled = Case(**{**case.__dict__, "labels": None})
    _, res = run_cases([unlabelled], both, base_dir=tmp_path, graph_cfg={"min_spur_length": 3.0})
    assert [r["disambiguation"] for r in res] == [False, True]
    # A case's own via point on the true vessel, away from the crossing, takes Dijkstra the right way round.
    via = Case(**{**case.__dict__, "via_rc": [tuple(case.true_route_rc[37])]})
    _, res = run_cases(
        read_cases(write_cases(tmp_path / "via.jsonl", [via])),
        both,
        base_dir=tmp_path,
        graph_cfg={"min_spur_length": 3.0},
    )
    assert [(r["planner"], r["topological"], r["disambiguation"]) for r in res] == [
        ("dijkstra", True, True),
        ("heuristic", True, True),
    ]


def test_a_new_scorer_is_one_more_entry(tmp_path):
    """Adding a metric to Table III: one function in the scorers mapping gives its columns in every row."""
    from angionav.evaluation.case_scoring import SCORERS
    from angionav.evaluation.table3 import Variant, run_cases
    from angionav.planning.cases import read_cases

    path, _ = crossing_case_file(tmp_path)
    long = {**SCORERS, "long": lambda case, inputs, route_rc: len(route_rc) > 40}
    rows, per_case = run_cases(
        read_cases(path),
        Variant("", ["dijkstra", "heuristic"]),
        base_dir=tmp_path,
        scorers=long,
        graph_cfg={"min_spur_length": 3.0},
        keep_paths=True,
    )
    for row in rows:
        mine = [r for r in per_case if r["planner"] == row["planner"]]
        assert row["long_successes"] == sum(len(r["path"]) > 40 for r in mine)
        assert row["disambiguation_successes"] == sum(r["disambiguation"] for r in mine)


def test_table3_from_evaluate_writes_csv_latex_provenance_and_per_case_results(tmp_path):
    import csv

    from conftest import REPO
    from hydra import compose, initialize_config_dir

    from angionav.evaluation import entry
    from angionav.evaluation.table3 import Variant, run_cases
    from angionav.planning.cases import read_cases

    path, _ = crossing_case_file(tmp_path)
    out = tmp_path / "results"
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                "table=table3",
                f"out_dir={out}",
                "name=t3",
                f"table3.cases.phantom={path}",
                "table3.planners=[dijkstra,heuristic]",
                "table3.masks=[ground_truth]",
                "table3.planner_conf=null",
                "table3.sanity=false",
                "table3.ceilings=false",
                "+table3.graph.min_spur_length=3.0",
            ],
        )
    entry.run(cfg)
    rows = list(csv.DictReader(open(out / "t3.csv")))
    direct, _ = run_cases(
        read_cases(path),
        Variant("", ["dijkstra", "heuristic"]),
        base_dir=tmp_path,
        dataset="phantom",
        graph_cfg={"min_spur_length": 3.0},
    )
    assert [
        (r["planner"], r["dataset"], int(r["disambiguation_successes"]), int(r["arrival_successes"])) for r in rows
    ] == [(r["planner"], "phantom", r["disambiguation_successes"], r["arrival_successes"]) for r in direct]
    assert {"commit", "segmentation_run", "reasoning_run", "segmentation_config_hash"} <= set(rows[0])
    tex = (out / "t3.tex").read_text()
    assert r"\begin{tabular}" in tex and f"commit {rows[0]['commit']}" in tex
    # how the rows' graphs were built: the override given, the defaults for the rest, in each row and the caption
    assert {r["graph_build"] for r in rows} == {
        "closing_radius=1 closing_shape=disk min_spur_length=3.0 cluster_max_length=12.0 skeleton_peel_px=0.0"
    }
    assert "graphs built with closing_radius=1" in tex.replace("\\_", "_")
    assert len(list(csv.DictReader(open(out / "t3_cases.csv")))) == 2
