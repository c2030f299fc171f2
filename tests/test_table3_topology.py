"""Table III's topological rows through ``evaluate.py table=table3`` (every case through ``Pipeline``) equal an
independent computation on the phantom's own graph: the graph built once from the ground-truth mask, each planner
called directly (``plan_route``), the ceilings and the random walk by ``plan_with_pixel_costs``, every route scored
by ``route_metrics.score_route``. This is how the former stand-alone crossing runner scored the 301 crossing cases;
the test fails if the one path drifts from it (graph, planner options, end joins, clusters or metrics)."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from conftest import REPO

CASES = REPO / "experiments" / "cases" / "phantom_crossings_test.jsonl"
METHODS = (
    "true_route",
    "straight_line",
    "random_walk",
    "dijkstra",
    "heuristic",
    "crossing_aware",
    "ceiling_node",
    "ceiling_state",
    "ceiling_crossing",
)
KINDS = ("crossing-x", "crossing-side", "bifurcation", "other")


def reference_outcomes(case) -> dict[str, tuple]:
    """method -> (topological, two-sided arrival, reached, junctions (kind, correct)...) computed directly."""
    from angionav.data.phantom.generate import generate_phantom
    from angionav.evaluation import route_metrics as R
    from angionav.evaluation.case_scoring import cluster_kinds
    from angionav.evaluation.table3 import planner_options
    from angionav.graph import build_vessel_graph
    from angionav.planning import PLANNERS, PlanningError, plan_route
    from angionav.planning.planners import plan_with_pixel_costs

    options = planner_options(REPO / "conf" / "planner", PLANNERS)
    sample = generate_phantom(int(case.image.split(":")[1]), case.meta.get("phantom_config"))
    # The sample's mm spacing, as the former runner built it: lengths in px or mm give the same routes.
    graph = build_vessel_graph(sample.mask, tuple(sample.spacing), image=sample.image)
    truth = R.phantom_truth(case, sample)
    clusters = R.graph_clusters(graph, truth, cluster_kinds(graph, sample, case.meta.get("crossing_tags")))
    seed = int(hashlib.sha1(case.id.encode()).hexdigest()[:8], 16)
    out = {}
    for m in METHODS:
        try:
            if m == "true_route":
                path = truth.path_rc
            elif m == "straight_line":
                path = R.straight_line(case.source_rc, case.target_rc)
            elif m in PLANNERS:
                path = plan_route(graph, case.source_rc, case.target_rc, planner=m, **options.get(m, {})).pixel_path
            else:
                costs = (
                    R.random_pixel_costs(graph.edge_paths, seed)
                    if m == "random_walk"
                    else R.off_route_pixel_costs(graph.edge_paths, truth)
                )
                path = plan_with_pixel_costs(
                    graph,
                    case.source_rc,
                    case.target_rc,
                    costs,
                    search="transition" if m in ("ceiling_state", "ceiling_crossing") else "node",
                    clusters="crossing" if m == "ceiling_crossing" else "graph",
                ).pixel_path
        except PlanningError:
            path = None
        if m not in ("true_route", "straight_line"):
            path = R.join_ends(path, case.source_rc, case.target_rc, sample.mask)
        res = R.score_route(path, truth, clusters)
        per_kind = {k: [0, 0] for k in KINDS}
        for j in res["junctions"]:
            per_kind[j["kind"]][0] += 1
            per_kind[j["kind"]][1] += int(j["correct"])
        out[m] = (bool(res["topological"]), bool(res["arrival"]), bool(res["reached"]), per_kind)
    return out


@pytest.mark.slow
def test_table3_topological_rows_equal_the_direct_computation(tmp_path):
    """Two held-out crossing cases (one image): every method's per-case outcome, and the row counts."""
    import pandas as pd
    from hydra import compose, initialize_config_dir

    from angionav.evaluation import entry
    from angionav.planning.cases import read_cases

    lines = CASES.read_text().splitlines()[:2]
    path = tmp_path / "cases.jsonl"
    path.write_text("\n".join(lines) + "\n")
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                "table=table3",
                f"out_dir={tmp_path / 'results'}",
                f"table3.cases.phantom={path}",
                "table3.planners=[dijkstra,heuristic,crossing_aware]",
                f"table3.planner_conf={REPO / 'conf' / 'planner'}",
            ],
        )
    entry.run(cfg)
    per_case = pd.read_csv(tmp_path / "results" / "table3_cases.csv")
    table = pd.read_csv(tmp_path / "results" / "table3.csv")
    assert table["planner"].tolist() == [
        "true_route",
        "straight_line",
        "random_walk",
        "dijkstra",
        "heuristic",
        "crossing_aware",
        "ceiling_node",
        "ceiling_state",
        "ceiling_crossing",
    ]
    expected_topological = {m: 0 for m in METHODS}
    for case in read_cases(path):
        ref = reference_outcomes(case)
        assert ref["true_route"][0] and not ref["straight_line"][0]  # the reference itself separates
        for m, (topo, arrival, reached, per_kind) in ref.items():
            got = per_case[(per_case["case"] == case.id) & (per_case["planner"] == m)].iloc[0]
            assert (bool(got["topological"]), bool(got["arrival_two_sided"]), bool(got["reached"])) == (
                topo,
                arrival,
                reached,
            ), (case.id, m)
            for kind, (n, ok) in per_kind.items():
                assert (got[f"j_{kind}_n"], got[f"j_{kind}_ok"]) == (n, ok), (case.id, m, kind)
            expected_topological[m] += topo
            # The true chain is one of the point's chains: a topological success is a vessel walk.
            assert bool(got["vessel_walk"]) >= topo, (case.id, m)
        assert per_case[(per_case["case"] == case.id) & (per_case["planner"] == "true_route")]["vessel_walk"].all()
    for _, row in table.iterrows():
        assert row["topological_successes"] == expected_topological[row["planner"]]
        assert row["vessel_walk_n"] == 2 and row["vessel_walk_successes"] >= row["topological_successes"]
        assert row["cases"] == 2 and isinstance(row["commit"], str)
    # The command and the resolved config are written beside the table.
    written = (tmp_path / "results" / "table3_config.yaml").read_text()
    assert "command: python evaluate.py table=table3" in written and f"phantom: {path}" in written


def test_pixel_cost_routes_of_the_pipeline_know_the_answer():
    """The ceiling's route function, run by Pipeline on a ground-truth mask, follows the true route; the random walk
    is seeded by the case (same case, same route)."""
    from angionav.evaluation.case_scoring import pixel_cost_route
    from angionav.evaluation.table3 import Variant, run_cases
    from angionav.planning.cases import read_cases

    case = read_cases(CASES)[0]
    rows, per_case = run_cases([case], Variant("", ["ceiling_node", "random_walk", "true_route"]), keep_paths=True)
    by = {r["planner"]: r for r in per_case}
    assert by["ceiling_node"]["topological"] and by["true_route"]["topological"]
    assert by["ceiling_node"]["recall"] > 0.9
    _, again = run_cases([case], Variant("", ["random_walk"]), keep_paths=True)
    assert np.array_equal(again[0]["path"], by["random_walk"]["path"])
    with pytest.raises(ValueError, match="not a pixel-cost method"):
        pixel_cost_route("dijkstra", case, None)


def _densify_loop(pts, step):
    """The segment-by-segment definition of densify (the vectorised one must give the same numbers)."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(out)


def test_vectorised_densify_equals_the_segment_loop():
    from angionav.evaluation.route_metrics import densify as route_densify
    from angionav.planning.metrics import densify

    rng = np.random.default_rng(0)
    for t in range(300):
        k = int(rng.integers(2, 40))
        pts = [rng.random((k, 2)) * 512, rng.integers(0, 512, (k, 2)), np.cumsum(rng.integers(-1, 2, (k, 2)), 0)][t % 3]
        for step in (0.25, 0.5, 1.0, 2.0):
            want = _densify_loop(pts, step)
            assert np.array_equal(densify(pts, step), want)
            assert np.array_equal(route_densify(pts, step), want)
    assert len(densify(np.array([[3.0, 4.0], [3.0, 6.0]]), 0.5)) == 5  # 2 px at 0.5 px: 4 steps + the start
    assert densify(np.zeros((1, 2)), 1.0).shape == (1, 2) and densify(np.zeros((0, 2)), 1.0).shape == (0, 2)
