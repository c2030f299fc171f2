"""Table III: every planner over a set of cases, on ground-truth or predicted masks.

``run_table3`` returns the per-case results and one row per planner with successes / cases, rates and 95 %
Wilson intervals for disambiguation success and target arrival (definitions in ``planning.metrics``). Only
apparent-crossing cases count (``only_crossing=True``), as in the paper's Table III.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from angionav.planning import PLANNERS, PlanningError, plan_route
from angionav.planning.cases import Case, CaseInputs, load_inputs
from angionav.planning.metrics import disambiguation_success, target_arrival, route_coverage
from angionav.planning.scores import score_graph

PAPER_TABLE3 = {
    "dijkstra": {"disambiguation": (12, 20), "arrival": (11, 20)},
    "heuristic": {"disambiguation": (15, 20), "arrival": (14, 20)},
    "gat": {"disambiguation": (19, 20), "arrival": (18, 20)},
}
"""The paper's Table III (successes, cases) on its clinical DSA images; it has no ``gat_transitions`` row."""

PLANNER_TITLES = {
    "dijkstra": "Shortest path (Dijkstra on vessel skeleton)",
    "heuristic": "Heuristic (topology features + rules)",
    "gat": "GAT edge scores (-log p shortest path)",
    "gat_transitions": "GAT continuations (junction-state search)",
}


@dataclass
class Table3Result:
    """Per-case results (one dict per case x planner) and the Table III rows (one per planner)."""

    per_case: list[dict] = field(default_factory=list)
    rows: list[dict] = field(default_factory=list)


def score_case(case: Case, inputs: CaseInputs, planned_path: np.ndarray | None) -> dict:
    """Both metrics of one planned pixel path (None = planning failed: both False). Without a label map, vessel
    labels are unknown: on-route crossings are still judged by the true route, shortcuts cannot be seen."""
    if planned_path is None or case.true_route_rc is None:
        return dict(disambiguation=False, arrival=False, coverage=0.0)
    labels = inputs.label_map if inputs.label_map is not None else np.full(inputs.image.shape, -1, np.int64)
    dis = disambiguation_success(planned_path, labels, case.crossings, set(case.route_labels),
                                 case.related_pairs(), case.true_route_rc)
    return dict(disambiguation=bool(dis),
                arrival=target_arrival(planned_path, case.true_route_rc, case.target_rc),
                coverage=route_coverage(planned_path, case.true_route_rc))


def run_table3(
    cases: Sequence[Case],
    planners: Sequence[str] = PLANNERS,
    masks: str = "ground_truth",
    segment: Callable[[np.ndarray], np.ndarray] | None = None,
    reasoner=None,
    featurize: Callable | None = None,
    graph_kwargs: dict | None = None,
    build_graph: Callable | None = None,
    planner_kwargs: dict[str, dict] | None = None,
    arcade_root: str | Path | None = None,
    base_dir: str | Path = ".",
    dataset: str | None = None,
    only_crossing: bool = True,
    scores_fn: Callable | None = None,
    variant: str = "",
    keep_paths: bool = False,
) -> Table3Result:
    """Plan every case with every planner and score the routes.

    Args:
        cases: planning cases (see ``planning.cases``); each needs a true route and a label map source.
        planners: planner names, a subset of PLANNERS.
        masks: "ground_truth" (the case's mask: planning alone) or "predicted" (``segment(image)``: the whole
            pipeline).
        segment: image (H, W) float32 -> (H, W) bool mask; required for ``masks="predicted"``.
        reasoner: a GATReasoner-like model (see ``score_graph``); required by ``gat`` / ``gat_transitions``.
        featurize: (graph, image) -> PyG Data with the features the reasoner was trained on.
        graph_kwargs: keyword arguments of ``build_vessel_graph`` (spacing and image are filled in).
        build_graph: (mask, spacing, image) -> VesselGraph replacing ``build_vessel_graph`` (e.g. a trained
            reasoner's ``build_graph``, so graphs are built as its training graphs were).
        planner_kwargs: planner name -> extra keyword arguments of ``plan_route``.
        arcade_root, base_dir: where ``arcade:`` cases and relative case paths resolve.
        dataset: name written in the rows (default: the cases' ``dataset``).
        only_crossing: count only apparent-crossing cases.
        scores_fn: (case, inputs, graph) -> GraphScores replacing the reasoner (e.g. ``oracle_scores``: the
            ground-truth labels, an upper bound of what the GAT planners can do on these graphs).
        variant: appended to the method names and stored in the rows (e.g. "ground-truth scores").
        keep_paths: also keep each planned pixel path ((K, 2) array or None) as ``path`` in the per-case dicts
            (for figures; the Table III CSVs leave it out).
    Returns:
        Table3Result; a row holds dataset, masks, planner, title, cases, ``disambiguation_*`` and
        ``arrival_*`` successes / rate / lo / hi (from ``evaluation.tables.rate_row``) and the paper's numbers.
    """
    from angionav.evaluation.tables import rate_row
    from angionav.graph import build_vessel_graph

    unknown = [p for p in planners if p not in PLANNERS]
    if unknown:
        raise ValueError(f"unknown planners {unknown}; valid planners: {', '.join(PLANNERS)}")
    if masks not in ("ground_truth", "predicted"):
        raise ValueError(f"masks must be 'ground_truth' or 'predicted', got '{masks}'")
    if masks == "predicted" and segment is None:
        raise ValueError("masks='predicted' needs segment=(image -> mask)")
    needs_scores = any(p.startswith("gat") for p in planners)
    if needs_scores and scores_fn is None and (reasoner is None or featurize is None):
        raise ValueError("the gat planners need reasoner= and featurize= (or scores_fn=)")
    chosen = [c for c in cases if c.is_crossing_case or not only_crossing]
    result = Table3Result()
    cache_key, cached = None, None
    for case in chosen:
        key = (case.image, case.mask)
        if key != cache_key:
            inputs = load_inputs(case, base_dir, arcade_root)
            mask = inputs.mask if masks == "ground_truth" else np.asarray(segment(inputs.image), dtype=bool)
            if build_graph is not None:
                graph = build_graph(mask, inputs.spacing, inputs.image)
            else:
                graph = build_vessel_graph(mask, inputs.spacing, image=inputs.image, **(graph_kwargs or {}))
            scores, score_ms = None, 0.0
            if needs_scores:
                t0 = time.perf_counter()
                scores = scores_fn(case, inputs, graph) if scores_fn is not None else \
                    score_graph(reasoner, graph, featurize(graph, inputs.image))
                score_ms = 1000 * (time.perf_counter() - t0)
            cache_key, cached = key, (inputs, graph, scores, score_ms)
        inputs, graph, scores, score_ms = cached
        for planner in planners:
            t0 = time.perf_counter()
            try:
                route = plan_route(graph, case.source_rc, case.target_rc, planner=planner, scores=scores,
                                   **(planner_kwargs or {}).get(planner, {}))
                path, error = route.pixel_path, ""
            except PlanningError as err:
                path, error = None, str(err)
            plan_ms = 1000 * (time.perf_counter() - t0)
            result.per_case.append(dict(case=case.id, dataset=dataset or case.dataset, masks=masks, planner=planner,
                                        **score_case(case, inputs, path), plan_ms=plan_ms,
                                        score_ms=score_ms if planner.startswith("gat") else 0.0, error=error,
                                        **({"path": path} if keep_paths else {})))
    for planner in planners:
        mine = [r for r in result.per_case if r["planner"] == planner]
        if not mine:
            continue
        title = PLANNER_TITLES[planner] + (f" [{variant}]" if variant else "")
        row = rate_row(title, {"disambiguation": sum(r["disambiguation"] for r in mine),
                                                 "arrival": sum(r["arrival"] for r in mine)}, len(mine))
        paper = {} if variant else PAPER_TABLE3.get(planner, {})
        row.update(dataset=dataset or mine[0]["dataset"], masks=masks, planner=planner, variant=variant,
                   paper_disambiguation="{} / {}".format(*paper["disambiguation"]) if paper else "",
                   paper_arrival="{} / {}".format(*paper["arrival"]) if paper else "",
                   failures=sum(bool(r["error"]) for r in mine))
        result.rows.append(row)
    return result


def oracle_scores(case: Case, inputs: CaseInputs, graph):
    """GraphScores from the ground-truth graph labels of a phantom or ARCADE case (see ``label_scores``)."""
    from angionav.planning.scores import label_scores

    if case.image.startswith("phantom:"):
        from angionav.data.phantom.generate import generate_phantom
        from angionav.graph.labels import label_phantom

        sample = generate_phantom(int(case.image.split(":", 1)[1]), case.meta.get("phantom_config"))
        return label_scores(label_phantom(graph, sample))
    if inputs.label_map is None:
        raise ValueError(f"case {case.id} has no label map: no ground-truth scores")
    from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT
    from angionav.graph.labels import label_arcade

    return label_scores(label_arcade(graph, inputs.label_map, SYNTAX_NAMES, SYNTAX_PARENT))


def ceiling_scores(case: Case, inputs: CaseInputs, graph, tol_px: float = 2.0):
    """Edge scores that know the answer: p_e = exp(-(number of e's pixels farther than ``tol_px`` from the true
    route)). Planned with ``gat`` (and a tiny length weight) this is the route of least off-route length the
    graph itself allows: a ceiling for every planner on these graphs, not a method."""
    from scipy.spatial import cKDTree

    from angionav.planning.metrics import densify
    from angionav.planning.scores import GraphScores

    tree = cKDTree(densify(case.true_route_rc))
    off = np.array([float((tree.query(p)[0] > tol_px).sum()) for p in graph.edge_paths])
    return GraphScores(edge_prob=np.exp(-off - 1e-3))


def write_table3(rows: list[dict], name: str = "table3", out_dir: str | Path = "experiments/results") -> tuple[Path, Path]:
    """Write Table III rows (from one or more ``run_table3`` calls) as CSV and LaTeX next to the paper's numbers."""
    from angionav.evaluation.tables import write_table

    columns = ["method", "dataset", "masks", "disambiguation", "arrival", "paper_disambiguation", "paper_arrival"]
    headers = {"method": "Method", "dataset": "Data", "masks": "Masks",
               "disambiguation": "Disambiguation success (k / n, rate, 95% CI)",
               "arrival": "Target arrival (k / n, rate, 95% CI)",
               "paper_disambiguation": "Paper disamb.", "paper_arrival": "Paper arrival"}
    caption = ("Apparent-crossing disambiguation and target arrival per planner (95% Wilson intervals); "
               "the paper's counts are on its 20 clinical DSA cases.")
    return write_table(rows, name, out_dir, columns=columns, headers=headers, caption=caption)


if __name__ == "__main__":
    from angionav.planning.table3_cli import main

    main()
