"""Command line for Table III: ``python -m angionav.planning.table3 --cases phantom=FILE.jsonl ...``.

Runs ``run_table3`` for every case file and mask source, optionally with extra reasoners (``--compare``), every
route (``--all-routes``) and the diagnostic rows (``--diagnostics``), and writes the CSV / LaTeX table and the
per-case CSV under ``--out-dir``.
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from angionav.planning import PLANNERS
from angionav.planning.table3 import ceiling_scores, oracle_scores, run_table3, write_table3


def mask_predictor(segmentation_run: str | Path) -> Callable[[np.ndarray], np.ndarray]:
    """image (H, W) -> predicted (H, W) bool mask of a trained segmentation run, on its own input grid."""
    import cv2

    from angionav.checkpoints import Segmenter

    seg = Segmenter.from_run(segmentation_run)

    def segment(image: np.ndarray) -> np.ndarray:
        h, w = image.shape
        size = seg.input_size or max(h, w)
        small = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA) if (h, w) != (size, size) else image
        probs = seg.predict_probs(small)
        probs = cv2.resize(probs, (w, h), interpolation=cv2.INTER_LINEAR) if (h, w) != (size, size) else probs
        return probs >= seg.threshold

    return segment


def planner_options(folder: str, planners) -> dict[str, dict]:
    """planner -> the ``options`` mapping of ``<folder>/<planner>.yaml`` (the Hydra ``planner`` group)."""
    from omegaconf import OmegaConf

    out = {}
    for name in planners:
        path = Path(folder) / f"{name}.yaml" if folder else None
        if path is not None and path.is_file():
            out[name] = dict(OmegaConf.to_container(OmegaConf.load(path).get("options") or {}, resolve=True))
    return out


def main(argv: list[str] | None = None) -> None:
    """Run Table III over the given case files and write it (see the module docstring)."""
    import argparse
    import csv

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--cases", nargs="+", required=True, help="dataset=cases.jsonl pairs")
    parser.add_argument("--planners", nargs="+", default=list(PLANNERS))
    parser.add_argument("--masks", nargs="+", default=["ground_truth"], choices=("ground_truth", "predicted"))
    parser.add_argument("--reasoning-run", default=None)
    parser.add_argument("--segmentation-run", nargs="+", default=None,
                        help="run for masks=predicted: one for every dataset, or dataset=run pairs")
    parser.add_argument("--arcade-root", default="../shared/data/arcade")
    parser.add_argument("--compare", nargs="*", default=[],
                        help="name=run: extra reasoners (e.g. gcn=runs/...) scored with the gat planners")
    parser.add_argument("--all-routes", action="store_true",
                        help="add rows over every case, apparent crossing or not (variant 'all routes')")
    parser.add_argument("--diagnostics", action="store_true",
                        help="add rows: GAT planners on ground-truth labels (oracle) and the graph's ceiling")
    parser.add_argument("--name", default="table3")
    parser.add_argument("--out-dir", default="experiments/results")
    parser.add_argument("--planner-config", default="conf/planner",
                        help="folder of <planner>.yaml files whose 'options' go to plan_route ('' for none)")
    args = parser.parse_args(argv)
    from angionav.planning.cases import read_cases

    from angionav.reasoning.loading import TrainedReasoner

    reasoner = None
    if any(p.startswith("gat") for p in args.planners):
        reasoner = TrainedReasoner.from_run(args.reasoning_run)
    from angionav.evaluation.planning_eval import load_segmenters, segmentation_runs

    datasets = [spec.split("=", 1)[0] for spec in args.cases]
    given = args.segmentation_run or []
    pairs = dict(item.split("=", 1) for item in given if "=" in item)
    if (pairs and len(pairs) != len(given)) or (not pairs and len(given) > 1):
        parser.error("--segmentation-run: give one run, or dataset=run pairs")
    try:
        seg_runs = segmentation_runs(pairs or (given[0] if given else None), datasets)
    except ValueError as err:
        parser.error(str(err))
    if "predicted" in args.masks and not all(seg_runs.values()):
        parser.error("--masks predicted needs --segmentation-run for "
                     + ", ".join(d for d, run in seg_runs.items() if not run))
    segmenters = load_segmenters(seg_runs, datasets)[1] if "predicted" in args.masks else {}
    options = planner_options(args.planner_config, args.planners)
    rows, per_case = [], []
    for spec in args.cases:
        dataset, path = spec.split("=", 1)
        cases = read_cases(path)
        segment = segmenters.get(dataset)
        for masks in args.masks:
            res = run_table3(cases, args.planners, masks=masks, segment=segment, planner_kwargs=options,
                             reasoner=None if reasoner is None else reasoner.net,
                             featurize=None if reasoner is None else reasoner.featurize,
                             build_graph=None if reasoner is None else reasoner.build_graph,
                             arcade_root=args.arcade_root, base_dir=Path(path).parent, dataset=dataset)
            found = [res]
            if args.all_routes and not all(c.is_crossing_case for c in cases):
                found.append(run_table3(cases, args.planners, masks=masks, segment=segment, planner_kwargs=options,
                                        reasoner=None if reasoner is None else reasoner.net,
                                        featurize=None if reasoner is None else reasoner.featurize,
                                        build_graph=None if reasoner is None else reasoner.build_graph,
                                        arcade_root=args.arcade_root, base_dir=Path(path).parent, dataset=dataset,
                                        only_crossing=False, variant="all routes"))
            for extra in args.compare:
                label, run = extra.split("=", 1)
                other = TrainedReasoner.from_run(run)
                found.append(run_table3(cases, ["gat", "gat_transitions"], masks=masks, segment=segment,
                                        planner_kwargs=options, reasoner=other.net, featurize=other.featurize, build_graph=other.build_graph,
                                        arcade_root=args.arcade_root, base_dir=Path(path).parent, dataset=dataset,
                                        variant=label))
            if args.diagnostics:
                build = None if reasoner is None else reasoner.build_graph
                found.append(run_table3(cases, ["gat", "gat_transitions"], masks=masks, segment=segment,
                                        planner_kwargs=options, scores_fn=oracle_scores, build_graph=build, arcade_root=args.arcade_root,
                                        base_dir=Path(path).parent, dataset=dataset, variant="ground-truth labels"))
                found.append(run_table3(cases, ["gat"], masks=masks, segment=segment, scores_fn=ceiling_scores,
                                        build_graph=build, planner_kwargs={"gat": {"length_weight": 0.01}},
                                        arcade_root=args.arcade_root, base_dir=Path(path).parent, dataset=dataset,
                                        variant="graph ceiling"))
            for res in found:
                for row in res.rows:  # which segmenter made the predicted masks
                    row["segmentation_run"] = str(seg_runs[dataset]) if masks == "predicted" else ""
                rows += res.rows
                per_case += [dict(r, variant=res.rows[0]["variant"] if res.rows else "") for r in res.per_case]
            for r in (row for res in found for row in res.rows):
                print(f"{dataset:8s} {masks:12s} {r['method']:60s} disamb {r['disambiguation']}  arrival {r['arrival']}")
    csv_path, tex_path = write_table3(rows, args.name, args.out_dir)
    cases_path = Path(args.out_dir) / f"{args.name}_cases.csv"
    with open(cases_path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(per_case[0]))
        writer.writeheader()
        writer.writerows(per_case)
    print(f"-> {csv_path}, {tex_path}, {cases_path}")


if __name__ == "__main__":
    main()
