"""The whole pipeline on real 512 x 512 angiograms, per stage, side by side with segmentation alone.

    python benchmarks/bench_pipeline_arcade.py [--model models/arcade_scarunet] [--cases 5] [--repeats 3] [--threads 2]

Cases are the first ``--cases`` routes of distinct images of ``experiments/cases/arcade_val.jsonl`` (ARCADE val,
512 x 512). Each repeat times, interleaved on the same image: the segmentation network alone
(``Segmenter.predict_probs`` on the whole native image) and ``Pipeline.plan`` (load, segmentation, gaps, graph,
planning with ``dijkstra``) with the plan.yaml gap settings. A case that fails to plan still times its stages up
to the failure and is marked ``planned=False``. Writes ``experiments/benchmarks/pipeline_arcade512.csv``: one row
per case (medians over repeats) and a median row; ``pipeline_over_segmentation`` is the ratio of the whole call
to segmentation alone, measured in the same run.
"""

from __future__ import annotations

import argparse
import csv
import os
import time
from pathlib import Path

import numpy as np
import torch

os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "benchmarks" / "pipeline_arcade512.csv"
STAGES = ("load", "segmentation", "gaps", "graph", "planning", "total")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=str(ROOT / "models" / "arcade_scarunet"))
    parser.add_argument("--cases", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--arcade-root", default=str(ROOT.parent / "shared" / "data" / "arcade"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from omegaconf import OmegaConf

    from angionav.errors import AngionavError
    from angionav.pipeline import Pipeline
    from angionav.planning.cases import load_inputs, read_cases
    from angionav.segmentation.inference import Segmenter

    cases_file = ROOT / "experiments" / "cases" / "arcade_val.jsonl"
    seg = Segmenter.from_run(args.model, "cpu")
    gaps = OmegaConf.to_container(OmegaConf.load(ROOT / "conf" / "plan.yaml").gaps)
    pipe = Pipeline(seg, planner="dijkstra", gaps=gaps)
    chosen, seen = [], set()
    for case in read_cases(cases_file):
        if case.image not in seen and len(chosen) < args.cases:
            seen.add(case.image)
            chosen.append(case)
    rows = []
    for case in chosen:
        inputs = load_inputs(case, cases_file.parent, args.arcade_root)
        image = inputs.image
        seg.predict_probs(image)  # warm-up
        alone, stages, planned = [], [], True
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            seg.predict_probs(image)
            alone.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            try:
                result = pipe.plan(image, case.source_rc[::-1], case.target_rc[::-1])
                timing = dict(result.timings)
            except AngionavError:
                planned, timing = False, {}
            timing["total"] = time.perf_counter() - t0
            stages.append(timing)
        row = {
            "image": case.image,
            "size": "x".join(map(str, image.shape)),
            "threads": args.threads,
            "load_avg_1min": round(os.getloadavg()[0], 2),
            "planned": planned,
            "segmentation_alone_ms": round(1000 * float(np.median(alone)), 1),
        }
        for s in STAGES:
            vals = [t[s] for t in stages if s in t]
            row[f"{s}_ms"] = round(1000 * float(np.median(vals)), 1) if vals else float("nan")
        row["pipeline_over_segmentation"] = round(row["total_ms"] / row["segmentation_alone_ms"], 3)
        rows.append(row)
        print(row)
    med = {
        "image": "median",
        "size": rows[0]["size"],
        "threads": args.threads,
        "load_avg_1min": round(os.getloadavg()[0], 2),
        "planned": sum(r["planned"] for r in rows),
    }
    for key in rows[0]:
        if key.endswith("_ms") or key == "pipeline_over_segmentation":
            med[key] = round(float(np.nanmedian([r[key] for r in rows])), 3)
    rows.append(med)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with open(OUT, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
