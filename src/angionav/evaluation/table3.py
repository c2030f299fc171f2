"""Table III: every planner over case sets, on ground-truth or predicted masks, each case through ``Pipeline``.

Driven by ``python evaluate.py table=table3`` only (``conf/evaluate.yaml``, ``table3:``). Every case, given mask
or predicted, is planned by the same :class:`~angionav.pipeline.Pipeline` that ``plan.py`` runs: the image is put
on the segmenter's grid, the graph is built there with the reasoning run's graph settings, scored, planned and
mapped back to the image's pixels, where the metrics compare it with the case's true route.

A row is one *method* (:data:`METHODS`): a planner of ``planning.PLANNERS`` (options from ``conf/planner``), a
sanity row (:data:`SANITY`: ``true_route``, the case's own true route, 100 % by construction; ``straight_line``
from source to target; ``random_walk``, the cheapest route on random edge weights seeded by the case) or an
uncapped ceiling of the graph (``case_scoring.CEILINGS``: the route of least off-route length,
``route_metrics.off_route_pixel_costs``, over node states, over (node, incoming edge) states, and over those
states on the crossing-aware clusters of ``graph.crossings``). Planned rows, the random walk and the ceilings
come out of the pipeline (the last two replace its search by ``plan_with_pixel_costs`` on the same graph);
graph routes are judged with their ends joined to the case's points through the lumen (``join_ends``).

A row counts successes over the cases for every scorer of ``case_scoring.SCORERS`` (name -> function of
``(case, inputs, route_rc) -> bool``), with 95 % Wilson intervals, and adds the topological success over the cases
that pass a genuine X-type / side-by-side crossing (``meta.genuine_types``), over the cases whose source and target
each lie on one vessel only and over those with an end on two vessels in 2D (``meta.ambiguous_end``: such a point does
not say which vessel is meant), and the per-junction transition
accuracy per cluster kind (phantom truth: crossing-x, crossing-side, bifurcation, other). A new metric is one more
entry in ``case_scoring.SCORERS`` (and, to show it in the LaTeX, in ``write_table3``'s ``metrics``). A row kind is a
:class:`Variant` of ``evaluate_table3``: which methods, which cases, which scores. Every row carries its
provenance: the evaluating commit and the id and config hash of the segmentation and reasoning runs.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from angionav.errors import AngionavError
from angionav.evaluation.case_scoring import (
    CEILINGS,
    KINDS,
    MEASURED,
    SCORERS,
    Scorer,
    case_truth,
    cluster_kinds,
    oracle_scores,
    phantom_sample,
    pixel_cost_route,
    route_measures,
)
from angionav.evaluation.route_metrics import join_ends, straight_line
from angionav.evaluation.tables import put_rate, rate_row, write_rate_table
from angionav.pipeline import Pipeline
from angionav.planning import PLANNERS, PlanningError
from angionav.planning.cases import Case, load_inputs
from angionav.planning.metrics import route_coverage

SANITY = ("true_route", "straight_line", "random_walk")
"""Sanity rows: the perfect route, the trivial baseline and chance (a random skeleton walk)."""
METHODS = (*PLANNERS, *SANITY, *CEILINGS)
GIVEN_ROUTES = ("true_route", "straight_line")
"""Methods whose route is given, not planned (the pipeline's graph only places the junction clusters)."""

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
    "gat_ranked": "GAT continuations, best of k routes by the route ranker",
    "gat_verified": "GAT continuations, best of k routes by the route verifier (image evidence along each)",
    "crossing_aware": "Crossing-aware clusters (arm pairing, junction-state search)",
    "route_map": "Route map (U-Net on image, mask, geodesic distances; least expected off-route length)",
    "true_route": "True route (sanity: 100 %)",
    "straight_line": "Straight line source -> target (sanity)",
    "random_walk": "Random skeleton walk (Dijkstra on random edge weights)",
    "ceiling_node": "Ceiling: node states (least off-route length, uncapped)",
    "ceiling_state": "Ceiling: (node, incoming edge) states",
    "ceiling_crossing": "Ceiling: states on crossing-aware clusters",
}
MASK_SOURCES = ("ground_truth", "predicted")


class PlanningRequestError(ValueError):
    """A Table III request that cannot run as given (unknown planner, a missing run or case file)."""


@dataclass
class Variant:
    """One kind of row: the methods ``planners`` (planners, sanity rows, ceilings: :data:`METHODS`) on the
    crossing cases (or all, ``only_crossing=False``), scored by the reasoner of the pipeline or by
    ``scores_fn(case, inputs, graph)``; ``name`` is appended to the method."""

    name: str = ""
    planners: Sequence[str] = PLANNERS
    only_crossing: bool = True
    scores_fn: Callable | None = None
    planner_options: Mapping[str, dict] | None = None
    reasoner: Any = None
    reasoning_run: str | Path | None = None
    route_mapper: Any = None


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
    skipped: list[str] | None = None,
) -> tuple[list[dict], list[dict]]:
    """(rows, per_case) of one variant: every case with every method through ``Pipeline``.

    ``masks="ground_truth"`` gives the case's mask to a pipeline without a segmenter (planning alone, on the
    image's own grid); ``"predicted"`` lets ``segmenter`` segment the image, on its grid (the whole pipeline).
    ``graph_cfg`` overrides the reasoning run's graph settings (as plan.py's ``graph``); ``gaps``: the pipeline's
    gap edges and point extensions (``angionav.graph.gaps.GapSettings`` keys, as plan.py's ``gaps``), None: off.
    The pipelines of one variant share one graph per case (``Pipeline(graph_cache=...)``): every method is
    judged on the same graph, as ``plan.py`` would build it.
    ``skipped``: a case whose image, mask or labels cannot be loaded is left out, with one line in this list (or
    refused, with None); the other cases still run.
    """
    scorers = dict(SCORERS if scorers is None else scorers)
    methods = list(variant.planners)
    unknown = [p for p in methods if p not in METHODS]
    if unknown:
        raise PlanningRequestError(f"unknown planners {unknown}: choose from {', '.join(METHODS)}")
    if masks not in MASK_SOURCES:
        raise PlanningRequestError(f"masks must be one of {', '.join(MASK_SOURCES)}, got '{masks}'")
    if masks == "predicted" and segmenter is None:
        raise PlanningRequestError("masks=predicted needs a segmentation run")
    reasoner = variant.reasoner
    graph_cfg = {
        **(dict(reasoner.graph_cfg) if reasoner is not None else {}),
        **{k: v for k, v in dict(graph_cfg or {}).items() if v is not None},
    }  # null: the run's value
    cache: dict = {}
    from angionav.graph.dataset import build_kwargs, graph_settings

    built_as = " ".join(f"{k}={v}" for k, v in build_kwargs(graph_settings(graph_cfg)).items())  # every row's graphs

    def pipeline(planner: str, options: dict | None) -> Pipeline:
        return Pipeline(
            segmenter if masks == "predicted" else None,
            graph_cfg,
            reasoner if planner.startswith("gat") else None,
            planner=planner,
            max_point_distance_px=max_point_distance_px,
            planner_options=options,
            gaps=None if gaps is None else dict(gaps),
            graph_cache=cache,
            route_mapper=variant.route_mapper if planner == "route_map" else None,
        )

    pipes = {}
    for method in methods:
        if method.startswith("gat") and reasoner is None:
            raise PlanningRequestError("the gat planners need table3.reasoning_run (a trained reasoning run)")
        if method == "route_map" and variant.route_mapper is None:
            raise PlanningRequestError("planner route_map needs table3.route_run (a trained route-map model)")
        if method == "gat_ranked" and getattr(reasoner, "ranker", None) is None:
            raise PlanningRequestError(
                "planner gat_ranked needs a reasoning run with a route_ranker.json "
                "(python -m angionav.evaluation.ranking_data); drop it from table3.planners otherwise"
            )
        if method == "gat_verified" and getattr(reasoner, "verifier", None) is None:
            raise PlanningRequestError(
                "planner gat_verified needs a reasoning run with a route_verifier.pt "
                "(python -m angionav.evaluation.ranking_data --verifier); drop it from table3.planners otherwise"
            )
        if method in PLANNERS:
            pipes[method] = pipeline(method, (variant.planner_options or {}).get(method))
        elif method not in GIVEN_ROUTES:  # random walk, ceilings: their own search on the pipeline's graph
            pipes[method] = pipeline("dijkstra", None)
    graph_pipe = pipes[next(iter(pipes))] if pipes else pipeline("dijkstra", None)
    order = [m for m in methods if m not in GIVEN_ROUTES] + [m for m in methods if m in GIVEN_ROUTES]
    chosen = [c for c in cases if c.is_crossing_case or not variant.only_crossing]
    per_case: list[dict] = []
    inputs_key, inputs, load_error = None, None, None
    for n_done, case in enumerate(chosen):
        if n_done and n_done % 10 == 0:
            logging.getLogger(__name__).info("table3: %d / %d cases (%s masks)", n_done, len(chosen), masks)
        if (case.image, case.mask) != inputs_key:  # cases on one image share its loading
            inputs_key = (case.image, case.mask)
            try:
                inputs, load_error = load_inputs(case, base_dir, arcade_root), None
            except (AngionavError, PlanningError, OSError, ValueError) as err:
                from angionav.errors import one_line

                inputs, load_error = None, one_line(err)
        if load_error is not None:
            if skipped is None:
                raise PlanningRequestError(f"case {case.id}: {load_error}")
            logging.getLogger(__name__).warning("table3: skipped case %s: %s", case.id, load_error)
            skipped.append(f"case {case.id}: {load_error}")
            continue
        plan_args = dict(
            mask=inputs.mask if masks == "ground_truth" else None,
            spacing=inputs.spacing,
            via_xy=[[p[1], p[0]] for p in case.via_rc] or None,  # a case's own via points, as plan.py plans it
        )
        src_xy, tgt_xy = case.source_rc[::-1], case.target_rc[::-1]
        graph, lumen, kinds = None, None, None
        for method in order:
            fn = None if variant.scores_fn is None else (lambda g, c=case, i=inputs: variant.scores_fn(c, i, g))
            t0 = time.perf_counter()
            path, joined, error = None, None, ""
            try:
                if method in GIVEN_ROUTES:
                    if graph is None:  # the graph the planners would see (for the junction clusters)
                        try:
                            result = graph_pipe.plan(inputs.image, src_xy, tgt_xy, **plan_args)
                            graph, lumen = result.graph, result.mask
                        except (PlanningError, AngionavError):  # a given route is scored all the same, without
                            pass  # junction clusters (the planners' rows record why the pipeline refused the case)
                    path = (
                        case_truth(case, inputs).path_rc
                        if method == "true_route"
                        else straight_line(case.source_rc, case.target_rc)
                    )
                    joined = path
                else:
                    route_fn = None if method in PLANNERS else pixel_cost_route(method, case, inputs)
                    result = pipes[method].plan(
                        inputs.image,
                        src_xy,
                        tgt_xy,
                        **plan_args,
                        scores_fn=fn if method in PLANNERS else None,
                        route_fn=route_fn,
                    )
                    path, graph, lumen = result.route_pixels_rc, result.graph, result.mask
                    joined = join_ends(path, case.source_rc, case.target_rc, lumen)
            except (PlanningError, AngionavError) as err:
                path, joined, error = None, None, str(err)
            ms = 1000 * (time.perf_counter() - t0)
            if kinds is None and graph is not None:
                kinds = (
                    cluster_kinds(graph, phantom_sample(case), case.meta.get("crossing_tags"))
                    if case.image.startswith("phantom:") and tuple(graph.shape) == tuple(inputs.image.shape)
                    else {}
                )  # on a segmenter's grid the phantom's labels do not apply: every cluster is "other"
            measures = route_measures(case, inputs, joined, graph, kinds)
            ok = {}
            for name, fn_ in scorers.items():
                if MEASURED.get(name) is fn_:
                    ok[name] = bool(measures[name])
                else:
                    ok[name] = path is not None and case.true_route_rc is not None and bool(fn_(case, inputs, path))
            coverage = route_coverage(path, case.true_route_rc) if path is not None else 0.0
            per_case.append(
                dict(
                    case=case.id,
                    dataset=dataset or case.dataset,
                    masks=masks,
                    planner=method,
                    variant=variant.name,
                    types="+".join(case.meta.get("genuine_types", [])),
                    ambiguous_end=bool(case.meta.get("ambiguous_end", False)),
                    **ok,
                    **{k: v for k, v in measures.items() if k not in ok},
                    coverage=coverage,
                    ms=ms,
                    error=error,
                    **({"path": path} if keep_paths else {}),
                )
            )
    rows = []
    for method in methods:
        mine = [r for r in per_case if r["planner"] == method]
        if not mine:
            continue
        title = PLANNER_TITLES[method] + (f" [{variant.name}]" if variant.name else "")
        row = rate_row(title, {name: sum(r[name] for r in mine) for name in scorers}, len(mine))
        for t, label in (("x", "x_cases"), ("side", "side_cases")):
            sub = [r for r in mine if t in r["types"].split("+")]
            put_rate(row, f"topological_{label}", sum(r.get("topological", False) for r in sub), len(sub))
        for flag, label in ((False, "clear_ends"), (True, "ambiguous_ends")):  # case_generation.AMBIGUOUS_END_PX
            sub = [r for r in mine if r["ambiguous_end"] is flag]
            put_rate(row, f"topological_{label}", sum(r.get("topological", False) for r in sub), len(sub))
        walks = [r["vessel_walk"] for r in mine if r.get("vessel_walk") is not None]
        put_rate(row, "vessel_walk", sum(walks), len(walks))
        for kind in (*KINDS, "all"):
            keys = KINDS if kind == "all" else (kind,)
            k = sum(r[f"j_{x}_ok"] for r in mine for x in keys)
            put_rate(row, f"transition_{kind}", k, sum(r[f"j_{x}_n"] for r in mine for x in keys))
        paper = {} if variant.name else PAPER_TABLE3.get(method, {})
        row.update(
            dataset=dataset or mine[0]["dataset"],
            masks=masks,
            planner=method,
            variant=variant.name,
            paper_disambiguation="{} / {}".format(*paper["disambiguation"]) if paper else "",
            paper_arrival="{} / {}".format(*paper["arrival"]) if paper else "",
            failures=sum(bool(r["error"]) for r in mine),
            plan_ms_median=float(np.median([r["ms"] for r in mine])),
            graph_build=built_as,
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


def load_segmenter(path, tta: str = "none"):
    from angionav.runs import open_run
    from angionav.segmentation.inference import Segmenter

    seg = Segmenter.from_run(path, tta=tta)
    seg.config_hash = open_run(path, kind="segmentation").config_hash
    return seg


def load_route_mapper(path):
    from angionav.reasoning.route_map import RouteMapper

    try:
        return RouteMapper.from_run(path)
    except AngionavError as err:
        raise PlanningRequestError(f"table3.route_run: {err}") from None


def load_reasoner(path, choosers: bool = True):
    from angionav.reasoning.loading import Reasoner
    from angionav.runs import open_run

    rsn = Reasoner.from_run(path, choosers=choosers)
    rsn.config_hash = open_run(path, kind="reasoning").config_hash
    return rsn


SEED_CASES = "phantom-seeds:"


def read_case_set(spec: str | Path, skipped: list[str] | None = None) -> list[Case]:
    """The cases of a JSON Lines file, or of ``phantom-seeds:FIRST:COUNT`` (crossing cases of those seeds).

    ``skipped``: None refuses a file with any bad line (one line naming the file and line); a list takes the good
    lines and appends one message per bad line to it (not JSON, a missing key, a bad point: the rest still run).
    A file without any good line, or one that cannot be read, is refused either way.
    """
    from angionav.planning.cases import parse_case_lines, read_cases

    text = str(spec)
    if not text.startswith(SEED_CASES):
        try:
            if skipped is None:
                return read_cases(text)
            parsed = parse_case_lines(text)
        except (ValueError, OSError) as exc:  # a missing or malformed case file: the user's request, in one line
            from angionav.errors import one_line

            raise PlanningRequestError(one_line(exc)) from None
        good = [c for _, c in parsed if not isinstance(c, str)]
        bad = [c for _, c in parsed if isinstance(c, str)]
        if not good:
            more = f" (and {len(bad) - 1} more bad lines)" if len(bad) > 1 else ""
            raise PlanningRequestError(f"no valid case in {text}: {bad[0]}{more}" if bad else f"{text} has no cases")
        for message in bad:
            logging.getLogger(__name__).warning("table3: skipped %s", message)
        skipped.extend(bad)
        return good
    try:
        first, count = (int(x) for x in text[len(SEED_CASES) :].split(":"))
    except ValueError:
        raise PlanningRequestError(f"a seed case set is phantom-seeds:FIRST:COUNT, got '{text}'") from None
    from angionav.data.phantom.config import PHANTOM_SEED_START
    from angionav.planning.case_generation import phantom_cases

    if count < 1 or first < 0:
        raise PlanningRequestError(f"phantom-seeds needs FIRST >= 0 and COUNT >= 1, got '{text}'")
    split = max((s for s, start in PHANTOM_SEED_START.items() if first >= start), key=PHANTOM_SEED_START.get)
    logging.getLogger(__name__).info(
        f"table3: crossing cases of phantom seeds {first}..{first + count - 1} ({split} seed range)"
    )
    return phantom_cases(range(first, first + count), genuine_only=True)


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
    sanity: bool = True,
    ceilings: bool = True,
    route_run: str | Path | None = None,
    tta: str = "none",
    skipped: list[str] | None = None,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Table III for each ``dataset -> case file`` of ``cases`` and each mask source of ``masks``.

    Row kinds: the sanity rows (``sanity``: true route, straight line, random skeleton walk), the planners and the
    uncapped ceilings (``ceilings``) on apparent-crossing cases, all in one pass over the cases (one graph per
    case); ``all_routes``: every row again over every case, apparent crossing or not; ``compare`` (``{label: reasoning run}``): the gat planners
    with other reasoners; ``diagnostics`` (ground-truth masks): the gat planners on ground-truth labels.
    A dataset whose case set is None is not run (``table3.cases.phantom=null +table3.cases.arcade=FILE``).
    A case set is a JSON Lines file or ``phantom-seeds:FIRST:COUNT``: the crossing cases of those phantom seeds
    (``planning.case_generation.phantom_cases(..., genuine_only=True)``; e.g. training seeds ``0:60`` to choose
    planner options without touching the held-out cases).
    ``gaps``: gap edges and point extensions for every pipeline (as plan.py's ``gaps``), None: off.
    ``route_run``: the route-map model of the ``route_map`` planner (its row's ``reasoning_run``).
    ``tta``: the segmenters' test-time augmentation on predicted masks (as plan.py's ``tta``).
    ``skipped``: None refuses a case file with a bad line or a case whose image cannot be loaded (one line); a list
    leaves them out, appends one line per bad case line and per case that could not be loaded (once per pass
    over the cases), and runs the rest (``evaluate.py`` passes one and reports them).
    Returns (rows, per_case); every row has ``segmentation_run``, ``reasoning_run``, their config hashes and
    ``segmentation_tta``.
    """
    cases = {d: p for d, p in (cases or {}).items() if p is not None}  # null: that dataset is not run
    if not cases:
        raise PlanningRequestError(
            "table3.cases is empty: give dataset=case-file pairs, "
            "e.g. +table3.cases.phantom=experiments/cases/phantom_test.jsonl"
        )
    missing = [str(p) for p in cases.values() if not str(p).startswith(SEED_CASES) and not Path(p).is_file()]
    if missing:
        raise PlanningRequestError(f"case file not found: {', '.join(missing)}")
    unknown = [p for p in planners if p not in METHODS]
    if unknown:
        raise PlanningRequestError(f"unknown planners {unknown}: choose from {', '.join(PLANNERS)}")
    bad = [m for m in masks if m not in MASK_SOURCES]
    if bad:
        raise PlanningRequestError(f"unknown mask sources {bad}: choose from {', '.join(MASK_SOURCES)}")
    if any(p.startswith("gat") for p in planners) and not reasoning_run:
        raise PlanningRequestError("the gat planners need table3.reasoning_run (a trained reasoning run directory)")
    if "route_map" in planners and not route_run:
        raise PlanningRequestError("planner route_map needs table3.route_run (a trained route-map model)")
    seg_runs = segmentation_runs(segmentation_run, list(cases))
    if "predicted" in masks:
        lacking = [d for d, run in seg_runs.items() if not run]
        if lacking:
            raise PlanningRequestError(
                "masks=predicted needs table3.segmentation_run (a trained segmentation run, "
                f"or one per dataset: {{dataset: run}}); none for {', '.join(lacking)}"
            )
    chosen_sets = {dataset: read_case_set(path, skipped)[: max_cases or None] for dataset, path in cases.items()}
    reasoner = load_reasoner(reasoning_run) if any(p.startswith("gat") for p in planners) else None
    mapper = load_route_mapper(route_run) if "route_map" in planners else None
    loaded = {run: load_segmenter(run, tta) for run in dict.fromkeys(seg_runs.values())} if "predicted" in masks else {}
    options = planner_options(planner_conf, PLANNERS)
    rows: list[dict[str, Any]] = []
    per_case: list[dict[str, Any]] = []
    methods = [
        *(SANITY if sanity else ()),
        *dict.fromkeys(planners),
        *(CEILINGS if ceilings else ()),
    ]
    for dataset, path in cases.items():
        chosen = chosen_sets[dataset]
        base_dir = "." if str(path).startswith(SEED_CASES) else Path(path).parent
        for source in masks:
            segmenter = loaded.get(seg_runs[dataset]) if source == "predicted" else None
            variants = [Variant("", list(dict.fromkeys(methods)), True, None, options, reasoner, route_mapper=mapper)]
            if all_routes and not all(c.is_crossing_case for c in chosen):
                variants.append(  # every case, with the same sanity rows and ceilings as the crossing cases
                    Variant(
                        "all routes", list(dict.fromkeys(methods)), False, None, options, reasoner, route_mapper=mapper
                    )
                )
            gat = ["gat", "gat_transitions"]  # the comparisons' runs need no ranker
            for label, run in (compare or {}).items():
                variants.append(Variant(label, gat, True, None, options, load_reasoner(run)))
            if diagnostics and source == "ground_truth":
                variants.append(Variant("ground-truth labels", gat, True, oracle_scores, options, reasoner))
            for variant in variants:
                found, cases_rows = run_cases(
                    chosen,
                    variant,
                    segmenter,
                    source,
                    base_dir,
                    arcade_root,
                    dataset,
                    max_point_distance_px=max_point_distance_px,
                    graph_cfg=graph,
                    gaps=gaps,
                    skipped=skipped,
                )
                seg = {
                    **_provenance(segmenter, "segmentation"),
                    "segmentation_tta": segmenter.tta if segmenter is not None else "",  # how it was run
                }
                rsn = _provenance(variant.reasoner, "reasoning")
                rmap = _provenance(variant.route_mapper, "reasoning")
                none = _provenance(None, "reasoning")

                def prov(r, seg=seg, rsn=rsn, rmap=rmap, none=none):  # the model that scored the graph, if any
                    own = rsn if r["planner"].startswith("gat") else rmap if r["planner"] == "route_map" else none
                    return {**seg, **own}

                rows += [{**r, **prov(r)} for r in found]
                per_case += [{**r, **prov(r)} for r in cases_rows]
    return rows, per_case


def write_table3(
    rows: list[dict],
    name: str = "table3",
    out_dir: str | Path = "experiments/results",
    metrics: Sequence[str] = (
        "topological",
        "topological_x_cases",
        "topological_side_cases",
        "topological_clear_ends",
        "vessel_walk",
        "arrival_two_sided",
        "transition_crossing-x",
        "transition_crossing-side",
        "transition_bifurcation",
        "disambiguation",
        "arrival",
    ),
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
            "topological_x_cases": "Topological, X-type crossing cases",
            "topological_side_cases": "Topological, side-by-side crossing cases",
            "topological_clear_ends": "Topological, cases whose ends lie on one vessel only",
            "topological_ambiguous_ends": "Topological, cases with an end on two vessels in 2D",
            "vessel_walk": "Vessel walk to the target pixel, any vessel (phantom cases)",
            "arrival_two_sided": "Two-sided arrival (k / n, rate, 95% CI)",
            "transition_crossing-x": "Transitions at X-type crossings",
            "transition_crossing-side": "Transitions at side-by-side crossings",
            "transition_bifurcation": "Transitions at bifurcations",
            "disambiguation": "Disambiguation success (k / n, rate, 95% CI)",
            "arrival": "Target arrival (k / n, rate, 95% CI)",
            "paper_disambiguation": "Paper disamb.",
            "paper_arrival": "Paper arrival",
        },
    )
