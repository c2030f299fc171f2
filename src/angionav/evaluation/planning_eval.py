"""Table III from evaluate.py: every planner on every case set, on ground-truth and on predicted masks.

The planning itself (and each row's successes / cases, rates and Wilson intervals) is
``angionav.planning.table3.run_table3``; this module loads what it needs from run directories and
case files named in ``conf/evaluate.yaml`` (``table3:``), and loops over case sets and mask sources.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from angionav.runs import RunError

MASK_SOURCES = ("ground_truth", "predicted")


class PlanningRequestError(ValueError):
    """A Table III request that cannot run as given (unknown planner, a missing run or case file)."""


def segmentation_runs(segmentation_run: str | Path | Mapping[str, str | Path] | None,
                      datasets: Sequence[str]) -> dict[str, str | Path | None]:
    """dataset -> segmentation run directory: one run for every dataset, or a ``{dataset: run}`` mapping (a
    segmenter trained on phantoms for the phantom cases, one trained on ARCADE for the ARCADE cases)."""
    if isinstance(segmentation_run, Mapping):
        unknown = sorted(set(segmentation_run) - set(datasets))
        if unknown:
            raise PlanningRequestError(f"segmentation_run names datasets without cases: {', '.join(unknown)} "
                                       f"(cases: {', '.join(datasets)})")
        return {d: segmentation_run.get(d) for d in datasets}
    return {d: segmentation_run for d in datasets}


def load_segmenters(segmentation_run: str | Path | Mapping[str, str | Path] | None,
                    datasets: Sequence[str]) -> tuple[dict[str, str | Path | None], dict[str, Any]]:
    """(dataset -> run, dataset -> mask predictor) for ``segmentation_runs``; each run is loaded once however
    many datasets share it."""
    from angionav.planning.table3_cli import mask_predictor

    runs = segmentation_runs(segmentation_run, datasets)
    loaded = {run: mask_predictor(run) for run in dict.fromkeys(runs.values())}
    return runs, {d: loaded[run] for d, run in runs.items()}


def _check(cases: Mapping[str, str | Path], planners: Sequence[str], masks: Sequence[str],
           reasoning_run: str | Path | None, segmentation_run: str | Path | Mapping[str, str | Path] | None) -> None:
    from angionav.planning import PLANNERS

    if not cases:
        raise PlanningRequestError("table3.cases is empty: give dataset=case-file pairs, "
                                   "e.g. +table3.cases.phantom=experiments/cases/phantom_test.jsonl")
    missing = [str(p) for p in cases.values() if not Path(p).is_file()]
    if missing:
        raise PlanningRequestError(f"case file not found: {', '.join(missing)}")
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown:
        raise PlanningRequestError(f"unknown planners {unknown}: choose from {', '.join(PLANNERS)}")
    bad_masks = [m for m in masks if m not in MASK_SOURCES]
    if bad_masks:
        raise PlanningRequestError(f"unknown mask sources {bad_masks}: choose from {', '.join(MASK_SOURCES)}")
    if any(p.startswith("gat") for p in planners) and not reasoning_run:
        raise PlanningRequestError("the gat planners need table3.reasoning_run (a trained reasoning run directory)")
    if "predicted" in masks:
        lacking = [d for d, run in segmentation_runs(segmentation_run, list(cases)).items() if not run]
        if lacking:
            raise PlanningRequestError("masks=predicted needs table3.segmentation_run (a trained segmentation run, "
                                       f"or one per dataset: {{dataset: run}}); none for {', '.join(lacking)}")


def evaluate_planning(cases: Mapping[str, str | Path], planners: Sequence[str], masks: Sequence[str] = MASK_SOURCES,
                      reasoning_run: str | Path | None = None,
                      segmentation_run: str | Path | Mapping[str, str | Path] | None = None,
                      arcade_root: str | Path | None = None, max_cases: int | None = None
                      ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run Table III for each ``dataset -> case file`` of ``cases`` and each mask source of ``masks``.

    Args:
        cases: dataset name -> JSON Lines case file (``angionav.planning.cases``); relative image paths
            in a file resolve against the file's folder.
        planners: names from ``angionav.planning.PLANNERS``.
        masks: "ground_truth" (planning alone) and/or "predicted" (``segmentation_run``'s masks: the whole
            pipeline).
        reasoning_run: trained GAT run directory, needed by the ``gat*`` planners.
        segmentation_run: trained segmentation run directory, needed by ``predicted``: one for every dataset or
            a ``{dataset: run}`` mapping.
        arcade_root: where ``arcade:`` cases find their images.
        max_cases: only the first N cases of each file (quick checks).
    Returns:
        (rows, per_case): one row per dataset x masks x planner (see ``run_table3``), one dict per case x planner.
    """
    _check(cases, planners, masks, reasoning_run, segmentation_run)
    from angionav.planning.cases import read_cases
    from angionav.planning.table3 import run_table3
    reasoner = None
    if any(p.startswith("gat") for p in planners):
        from angionav.reasoning.loading import Reasoner

        try:
            reasoner = Reasoner.from_run(reasoning_run)
        except FileNotFoundError as err:
            raise RunError(str(err)) from err
    seg_runs, segmenters = (load_segmenters(segmentation_run, list(cases)) if "predicted" in masks
                            else (segmentation_runs(segmentation_run, list(cases)), {}))
    rows: list[dict[str, Any]] = []
    per_case: list[dict[str, Any]] = []
    for dataset, path in cases.items():
        chosen = read_cases(path)[: max_cases or None]
        segment = segmenters.get(dataset)
        for source in masks:
            result = run_table3(chosen, list(planners), masks=source, segment=segment,
                                reasoner=None if reasoner is None else reasoner.net,
                                featurize=None if reasoner is None else reasoner.featurize,
                                build_graph=None if reasoner is None else reasoner.build_graph,
                                arcade_root=arcade_root, base_dir=Path(path).parent, dataset=dataset)
            for row in result.rows:  # which segmenter made the predicted masks
                row["segmentation_run"] = str(seg_runs[dataset]) if source == "predicted" else ""
            rows += result.rows
            per_case += result.per_case
    return rows, per_case
