"""Table III: every planner over case sets, on ground-truth or predicted masks, each case through ``Pipeline``.

Driven by ``python evaluate.py table=table3`` only (``conf/evaluate.yaml``, ``table3:``). Every case, given mask
or predicted, is planned by the same :class:`~angionav.pipeline.Pipeline` that ``plan.py`` runs: the image is put
on the segmenter's grid, the graph is built there with the reasoning run's graph settings, scored, planned and
mapped back to the image's pixels, where the metrics compare it with the case's true route.

A row counts successes over the cases for every scorer of :data:`SCORERS` (name -> function of
``(case, inputs, route_rc) -> bool``), with 95 % Wilson intervals. A new metric is one more entry there (and, to
show it in the LaTeX, in ``write_table3``'s ``metrics``). A row kind is a :class:`Variant` of
:func:`table3_variants`: which planners, which cases, which scores. Every row carries its provenance: the
evaluating commit and the id and config hash of the segmentation and reasoning runs that produced it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from angionav.errors import AngionavError
from angionav.evaluation.tables import rate_row, write_rate_table
from angionav.pipeline import Pipeline
from angionav.planning import PLANNERS, PlanningError
from angionav.planning.cases import Case, CaseInputs, load_inputs
from angionav.planning.metrics import disambiguation_success, route_coverage, target_arrival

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
    "crossing_aware": "Crossing-aware clusters (arm pairing, junction-state search)",
}
MASK_SOURCES = ("ground_truth", "predicted")


def _labels(inputs: CaseInputs) -> np.ndarray:
    # Without a label map vessel labels are unknown: on-route crossings are judged by the true route alone.
    return inputs.label_map if inputs.label_map is not None else np.full(inputs.image.shape, -1, np.int64)


def disambiguation(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> bool:
    return bool(
        disambiguation_success(
            route_rc, _labels(inputs), case.crossings, set(case.route_labels), case.related_pairs(), case.true_route_rc
        )
    )


def arrival(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> bool:
    return bool(target_arrival(route_rc, case.true_route_rc, case.target_rc))


_TRUTH: dict[str, Any] = {}


def case_truth(case: Case, inputs: CaseInputs):
    """The RouteTruth of a case (cached by case id): a phantom case's vessel chain from its 3D truth, any other
    case's from its true-route polyline cut into label runs (label map) with the mask's radius."""
    if case.id not in _TRUTH:
        if len(_TRUTH) > 64:
            _TRUTH.clear()
        from angionav.evaluation.route_metrics import radius_along, truth_from_polyline

        if case.image.startswith("phantom:"):
            from angionav.data.phantom.generate import generate_phantom
            from angionav.evaluation.route_metrics import phantom_truth

            sample = generate_phantom(int(case.image.split(":", 1)[1]), case.meta.get("phantom_config"))
            _TRUTH[case.id] = phantom_truth(case, sample)
        else:
            from angionav.planning.metrics import densify, path_labels

            path = densify(case.true_route_rc, 1.0)
            labels = path_labels(path, _labels(inputs))
            mask = inputs.mask if inputs.mask is not None else np.ones(inputs.image.shape, bool)
            _TRUTH[case.id] = truth_from_polyline(path, labels, radius_along(path, mask), case.target_rc)
    return _TRUTH[case.id]


def _joined(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> np.ndarray:
    from angionav.evaluation.route_metrics import join_ends

    return route_rc if inputs.mask is None else join_ends(route_rc, case.source_rc, case.target_rc, inputs.mask)


def topological(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> bool:
    """Topological path success (``evaluation.route_metrics``), route ends joined through the lumen."""
    from angionav.evaluation.route_metrics import topological_success

    return bool(topological_success(_joined(case, inputs, route_rc), case_truth(case, inputs)).success)


def arrival_two_sided(case: Case, inputs: CaseInputs, route_rc: np.ndarray) -> bool:
    """Two-sided arrival (``evaluation.route_metrics``): reaches the target, 90 % precision and 90 % recall."""
    from angionav.evaluation.route_metrics import two_sided_arrival

    return bool(two_sided_arrival(_joined(case, inputs, route_rc), case_truth(case, inputs))["arrival"])


Scorer = Callable[[Case, CaseInputs, np.ndarray], bool]
SCORERS: dict[str, Scorer] = {
    "topological": topological,
    "arrival_two_sided": arrival_two_sided,
    "disambiguation": disambiguation,
    "arrival": arrival,
}
"""Table III's counted metrics: topological path success and two-sided arrival (primary; definitions in
``evaluation.route_metrics``), the older pixel metrics disambiguation and arrival (secondary, ``planning.metrics``);
a route that failed counts False for all."""


class PlanningRequestError(ValueError):
    """A Table III request that cannot run as given (unknown planner, a missing run or case file)."""


@dataclass
class Variant:
    """One kind of row: ``planners`` on the crossing cases (or all, ``only_crossing=False``), scored by the
    reasoner of the pipeline or by ``scores_fn(case, inputs, graph)``; ``name`` is appended to the method."""

    name: str = ""
    planners: Sequence[str] = PLANNERS
    only_crossing: bool = True
    scores_fn: Callable | None = None
    planner_options: Mapping[str, dict] | None = None
    reasoner: Any = None
    reasoning_run: str | Path | None = None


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


def ceiling_scores(case: Case, inputs: CaseInputs, graph):
    """Edge costs that know the answer, uncapped: each edge costs its number of pixels farther than r + 4 px
    from the true route (``route_metrics.off_route_pixel_costs``; 1e-3 per pixel on it). Planned with ``gat``
    (length weight 0) this is the route of least off-route length the graph allows: the ceiling of the graph
    representation, not a method. (p = exp(-off) clipped at 1e-6 capped every edge at 13.8.)"""
    from angionav.evaluation.route_metrics import off_route_pixel_costs
    from angionav.planning.scores import GraphScores

    cost = np.array([c.sum() for c in off_route_pixel_costs(graph.edge_paths, _graph_truth(case, inputs, graph))])
    return GraphScores(edge_prob=np.full(graph.num_edges, 0.5), edge_cost=cost)


def random_scores(case: Case, inputs: CaseInputs, graph):
    """Random edge costs in [0, 1) seeded by the case id: planned with ``gat`` (length weight 0) this is the random
    skeleton walk sanity row (Dijkstra on random edge weights)."""
    import hashlib

    from angionav.planning.scores import GraphScores

    rng = np.random.default_rng(int(hashlib.sha1(case.id.encode()).hexdigest()[:8], 16))
    return GraphScores(edge_prob=np.full(graph.num_edges, 0.5), edge_cost=rng.random(graph.num_edges))


def _graph_truth(case: Case, inputs: CaseInputs, graph):
    """The case's RouteTruth in the graph's pixel grid (the pipeline builds the graph on the image's own grid
    for ground-truth masks; a segmenter's grid is scaled)."""
    from angionav.evaluation.route_metrics import ChainVessel, RouteTruth

    truth = case_truth(case, inputs)
    scale = np.asarray(graph.shape, float) / np.asarray(inputs.image.shape, float)
    if np.allclose(scale, 1.0):
        return truth
    s = float(scale.mean())
    chain = [
        ChainVessel.from_polyline(
            v.label, v.points_rc * scale, v.radius_px * s, None if v.branch_arc is None else v.branch_arc * s
        )
        for v in truth.chain
    ]
    return RouteTruth(chain, truth.target_rc * scale, truth.path_rc * scale, truth.radius_px * s)


def planner_options(folder: str | Path | None, planners: Sequence[str]) -> dict[str, dict]:
    """planner -> the ``options`` mapping of ``<folder>/<planner>.yaml`` (the Hydra ``planner`` group).

    A relative ``folder`` that does not exist from the working directory is read from the shipped configs
    (``conf/planner`` -> ``angionav.config.conf_dir() / "planner"``), so the command works from any folder.
    """
    from omegaconf import OmegaConf

    from angionav.config import conf_dir

    if folder and not Path(folder).is_dir() and not Path(folder).is_absolute():
        parts = Path(folder).parts
        shipped = conf_dir().joinpath(*parts[1:]) if parts and parts[0] == "conf" else conf_dir() / folder
        if shipped.is_dir():
            folder = shipped
    out = {}
    for name in planners:
        path = Path(folder) / f"{name}.yaml" if folder else None
        if path is not None and path.is_file():
            out[name] = dict(OmegaConf.to_container(OmegaConf.load(path).get("options") or {}, resolve=True))
    return out


def run_cases(
    cases: Sequence[Case],
    variant: Variant,
    segmenter=None,
    masks: str = "ground_truth",
    base_dir: str | Path = ".",
    arcade_root: str | Path | None = None,
    dataset: str | None = None,
    keep_paths: bool = False,
    scorers: Mapping[str, Scorer] | None = None,
    max_point_distance_px: float = 15.0,
    graph_cfg: Mapping[str, Any] | None = None,
    gaps: Mapping[str, Any] | None = None,
) -> tuple[list[dict], list[dict]]:
    """(rows, per_case) of one variant: every case with every planner through ``Pipeline``.

    ``masks="ground_truth"`` gives the case's mask to a pipeline without a segmenter (planning alone, on the
    image's own grid); ``"predicted"`` lets ``segmenter`` segment the image, on its grid (the whole pipeline).
    ``graph_cfg`` overrides the reasoning run's graph settings (as plan.py's ``graph``); ``gaps``: the pipeline's
    gap edges and point extensions (``angionav.graph.gaps.GapSettings`` keys, as plan.py's ``gaps``), None: off.
    """
    scorers = dict(SCORERS if scorers is None else scorers)
    unknown = [p for p in variant.planners if p not in PLANNERS]
    if unknown:
        raise PlanningRequestError(f"unknown planners {unknown}: choose from {', '.join(PLANNERS)}")
    if masks not in MASK_SOURCES:
        raise PlanningRequestError(f"masks must be one of {', '.join(MASK_SOURCES)}, got '{masks}'")
    if masks == "predicted" and segmenter is None:
        raise PlanningRequestError("masks=predicted needs a segmentation run")
    reasoner = variant.reasoner
    graph_cfg = {
        **(dict(reasoner.graph_cfg) if reasoner is not None else {}),
        **{k: v for k, v in dict(graph_cfg or {}).items() if v is not None},
    }  # null: the run's value
    pipes = {}
    for planner in variant.planners:
        if planner.startswith("gat") and reasoner is None:
            raise PlanningRequestError("the gat planners need table3.reasoning_run (a trained reasoning run)")
        pipes[planner] = Pipeline(
            segmenter if masks == "predicted" else None,
            graph_cfg,
            reasoner if planner.startswith("gat") else None,
            planner=planner,
            max_point_distance_px=max_point_distance_px,
            planner_options=(variant.planner_options or {}).get(planner),
            gaps=None if gaps is None else dict(gaps),
        )
    chosen = [c for c in cases if c.is_crossing_case or not variant.only_crossing]
    per_case: list[dict] = []
    inputs_key, inputs = None, None
    for case in chosen:
        if (case.image, case.mask) != inputs_key:  # cases on one image share its loading
            inputs, inputs_key = load_inputs(case, base_dir, arcade_root), (case.image, case.mask)
        for planner, pipe in pipes.items():
            fn = None if variant.scores_fn is None else (lambda g, c=case, i=inputs: variant.scores_fn(c, i, g))
            t0 = time.perf_counter()
            try:
                result = pipe.plan(
                    inputs.image,
                    case.source_rc[::-1],
                    case.target_rc[::-1],
                    mask=inputs.mask if masks == "ground_truth" else None,
                    spacing=inputs.spacing,
                    scores_fn=fn,
                )
                path, error = result.route_pixels_rc, ""
            except (PlanningError, AngionavError) as err:
                path, error = None, str(err)
            ms = 1000 * (time.perf_counter() - t0)
            ok = {
                name: (path is not None and case.true_route_rc is not None and bool(fn_(case, inputs, path)))
                for name, fn_ in scorers.items()
            }
            coverage = route_coverage(path, case.true_route_rc) if path is not None else 0.0
            per_case.append(
                dict(
                    case=case.id,
                    dataset=dataset or case.dataset,
                    masks=masks,
                    planner=planner,
                    variant=variant.name,
                    **ok,
                    coverage=coverage,
                    ms=ms,
                    error=error,
                    **({"path": path} if keep_paths else {}),
                )
            )
    rows = []
    for planner in variant.planners:
        mine = [r for r in per_case if r["planner"] == planner]
        if not mine:
            continue
        title = PLANNER_TITLES[planner] + (f" [{variant.name}]" if variant.name else "")
        row = rate_row(title, {name: sum(r[name] for r in mine) for name in scorers}, len(mine))
        paper = {} if variant.name else PAPER_TABLE3.get(planner, {})
        row.update(
            dataset=dataset or mine[0]["dataset"],
            masks=masks,
            planner=planner,
            variant=variant.name,
            paper_disambiguation="{} / {}".format(*paper["disambiguation"]) if paper else "",
            paper_arrival="{} / {}".format(*paper["arrival"]) if paper else "",
            failures=sum(bool(r["error"]) for r in mine),
        )
        rows.append(row)
    return rows, per_case


def _provenance(run, prefix: str) -> dict[str, str]:
    return {
        f"{prefix}_run": getattr(run, "run_id", "") if run is not None else "",
        f"{prefix}_config_hash": getattr(run, "config_hash", "") if run is not None else "",
    }


def segmentation_runs(segmentation_run, datasets: Sequence[str]) -> dict[str, Any]:
    """dataset -> segmentation run: one run for every dataset, or a ``{dataset: run}`` mapping."""
    if isinstance(segmentation_run, Mapping):
        unknown = sorted(set(segmentation_run) - set(datasets))
        if unknown:
            raise PlanningRequestError(
                f"segmentation_run names datasets without cases: {', '.join(unknown)} (cases: {', '.join(datasets)})"
            )
        return {d: segmentation_run.get(d) for d in datasets}
    return {d: segmentation_run for d in datasets}


def _load_segmenter(path):
    from angionav.runs import open_run
    from angionav.segmentation.inference import Segmenter

    seg = Segmenter.from_run(path)
    seg.config_hash = open_run(path, kind="segmentation").config_hash
    return seg


def _load_reasoner(path):
    from angionav.reasoning.loading import Reasoner
    from angionav.runs import open_run

    rsn = Reasoner.from_run(path)
    rsn.config_hash = open_run(path, kind="reasoning").config_hash
    return rsn


def evaluate_table3(
    cases: Mapping[str, str | Path],
    planners: Sequence[str],
    masks: Sequence[str] = MASK_SOURCES,
    reasoning_run: str | Path | None = None,
    segmentation_run=None,
    arcade_root: str | Path | None = None,
    max_cases: int | None = None,
    all_routes: bool = False,
    diagnostics: bool = False,
    compare: Mapping[str, str] | None = None,
    planner_conf: str | None = "conf/planner",
    max_point_distance_px: float = 15.0,
    graph: Mapping[str, Any] | None = None,
    gaps: Mapping[str, Any] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Table III for each ``dataset -> case file`` of ``cases`` and each mask source of ``masks``.

    Row kinds: the planners on apparent-crossing cases; ``all_routes``: on every case; ``compare``
    (``{label: reasoning run}``): the gat planners with other reasoners; ``diagnostics`` (ground-truth masks):
    the gat planners on ground-truth labels and the graph's ceiling.
    ``gaps``: gap edges and point extensions for every pipeline (as plan.py's ``gaps``), None: off.
    Returns (rows, per_case); every row has ``segmentation_run``, ``reasoning_run`` and their config hashes.
    """
    from angionav.planning.cases import read_cases

    if not cases:
        raise PlanningRequestError(
            "table3.cases is empty: give dataset=case-file pairs, "
            "e.g. +table3.cases.phantom=experiments/cases/phantom_test.jsonl"
        )
    missing = [str(p) for p in cases.values() if not Path(p).is_file()]
    if missing:
        raise PlanningRequestError(f"case file not found: {', '.join(missing)}")
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown:
        raise PlanningRequestError(f"unknown planners {unknown}: choose from {', '.join(PLANNERS)}")
    bad = [m for m in masks if m not in MASK_SOURCES]
    if bad:
        raise PlanningRequestError(f"unknown mask sources {bad}: choose from {', '.join(MASK_SOURCES)}")
    if any(p.startswith("gat") for p in planners) and not reasoning_run:
        raise PlanningRequestError("the gat planners need table3.reasoning_run (a trained reasoning run directory)")
    seg_runs = segmentation_runs(segmentation_run, list(cases))
    if "predicted" in masks:
        lacking = [d for d, run in seg_runs.items() if not run]
        if lacking:
            raise PlanningRequestError(
                "masks=predicted needs table3.segmentation_run (a trained segmentation run, "
                f"or one per dataset: {{dataset: run}}); none for {', '.join(lacking)}"
            )
    reasoner = _load_reasoner(reasoning_run) if any(p.startswith("gat") for p in planners) else None
    loaded = {run: _load_segmenter(run) for run in dict.fromkeys(seg_runs.values())} if "predicted" in masks else {}
    options = planner_options(planner_conf, PLANNERS)
    rows: list[dict[str, Any]] = []
    per_case: list[dict[str, Any]] = []
    for dataset, path in cases.items():
        chosen = read_cases(path)[: max_cases or None]
        for source in masks:
            segmenter = loaded.get(seg_runs[dataset]) if source == "predicted" else None
            variants = [Variant("", planners, True, None, options, reasoner)]
            if all_routes and not all(c.is_crossing_case for c in chosen):
                variants.append(Variant("all routes", planners, False, None, options, reasoner))
            gat = ["gat", "gat_transitions"]
            for label, run in (compare or {}).items():
                variants.append(Variant(label, gat, True, None, options, _load_reasoner(run)))
            if diagnostics and source == "ground_truth":
                variants.append(Variant("ground-truth labels", gat, True, oracle_scores, options, reasoner))
            if diagnostics:  # sanity rows and the graph's ceiling, through the same pipeline and metrics
                variants.append(
                    Variant(
                        "graph ceiling (uncapped)",
                        ["gat"],
                        True,
                        ceiling_scores,
                        {"gat": {"length_weight": 0.0}},
                        reasoner,
                    )
                )
                variants.append(
                    Variant(
                        "random skeleton walk", ["gat"], True, random_scores, {"gat": {"length_weight": 0.0}}, reasoner
                    )
                )
            for variant in variants:
                found, cases_rows = run_cases(
                    chosen,
                    variant,
                    segmenter,
                    source,
                    Path(path).parent,
                    arcade_root,
                    dataset,
                    max_point_distance_px=max_point_distance_px,
                    graph_cfg=graph,
                    gaps=gaps,
                )
                prov = {
                    **_provenance(segmenter, "segmentation"),
                    **_provenance(
                        variant.reasoner if any(p.startswith("gat") for p in variant.planners) else None, "reasoning"
                    ),
                }
                rows += [{**r, **prov} for r in found]
                per_case += [{**r, **prov} for r in cases_rows]
    return rows, per_case


def write_table3(
    rows: list[dict],
    name: str = "table3",
    out_dir: str | Path = "experiments/results",
    metrics: Sequence[str] = ("topological", "arrival_two_sided", "disambiguation", "arrival"),
) -> tuple[Path, Path]:
    """Table III rows as CSV and LaTeX (the caption names the commit and the runs that produced them)."""
    return write_rate_table(
        rows,
        name,
        out_dir,
        metrics=metrics,
        keys=("method", "dataset", "masks", "paper_disambiguation", "paper_arrival"),
        headers={
            "method": "Method",
            "dataset": "Data",
            "masks": "Masks",
            "topological": "Topological path success (k / n, rate, 95% CI)",
            "arrival_two_sided": "Two-sided arrival (k / n, rate, 95% CI)",
            "disambiguation": "Disambiguation success (k / n, rate, 95% CI)",
            "arrival": "Target arrival (k / n, rate, 95% CI)",
            "paper_disambiguation": "Paper disamb.",
            "paper_arrival": "Paper arrival",
        },
    )
