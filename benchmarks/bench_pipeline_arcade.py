"""The whole pipeline on real 512 x 512 angiograms, per stage, side by side with segmentation alone.

    python benchmarks/bench_pipeline_arcade.py [--model models/arcade_scarunet] [--cases 5] [--repeats 3] [--threads 2]
        [--runtimes torch onnxruntime]

Cases are the first ``--cases`` routes of distinct images of ``experiments/cases/arcade_val.jsonl`` (ARCADE val,
512 x 512). Each repeat times, interleaved on the same image: the segmentation network alone
(``Segmenter.predict_probs`` on the whole native image) and ``Pipeline.plan`` (load, segmentation, gaps, graph,
planning with ``dijkstra``) with the plan.yaml gap settings, once per segmentation runtime (``torch``, and
``onnxruntime`` when installed: the same weights). A case that fails to plan still times its stages up to the
failure and is marked ``planned=False``. Writes ``experiments/benchmarks/pipeline_arcade512.csv``: one row per case
and runtime (medians over repeats) and a median row per runtime; ``pipeline_over_segmentation`` is the ratio of the
whole call to segmentation alone and ``total_over_torch`` the ratio of the whole call to the torch runtime's on the
same image, both measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import torch
from _timing import write_rows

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
    parser.add_argument("--runtimes", nargs="+", default=["torch", "onnxruntime"])
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    from omegaconf import OmegaConf

    from angionav.errors import AngionavError
    from angionav.pipeline import Pipeline
    from angionav.planning.cases import load_inputs, read_cases
    from angionav.segmentation.inference import Segmenter

    cases_file = ROOT / "experiments" / "cases" / "arcade_val.jsonl"
    gaps = OmegaConf.to_container(OmegaConf.load(ROOT / "conf" / "plan.yaml").gaps)
    segs = {rt: Segmenter.from_run(args.model, "cpu", runtime=rt) for rt in args.runtimes}
    pipes = {rt: Pipeline(seg, planner="dijkstra", gaps=gaps) for rt, seg in segs.items()}
    chosen, seen = [], set()
    for case in read_cases(cases_file):
        if case.image not in seen and len(chosen) < args.cases:
            seen.add(case.image)
            chosen.append(case)
    rows = []
    for case in chosen:
        inputs = load_inputs(case, cases_file.parent, args.arcade_root)
        image = inputs.image
        alone = {rt: [] for rt in segs}
        stages = {rt: [] for rt in segs}
        planned = {rt: True for rt in segs}
        for seg in segs.values():
            seg.predict_probs(image)  # warm-up
        for _ in range(args.repeats):
            for rt, seg in segs.items():  # interleaved: every runtime sees the same load
                t0 = time.perf_counter()
                seg.predict_probs(image)
                alone[rt].append(time.perf_counter() - t0)
                t0 = time.perf_counter()
                try:
                    result = pipes[rt].plan(image, case.source_rc[::-1], case.target_rc[::-1])
                    timing = dict(result.timings)
                except AngionavError:
                    planned[rt], timing = False, {}
                timing["total"] = time.perf_counter() - t0
                stages[rt].append(timing)
        for rt in segs:
            row = {
                "image": case.image,
                "runtime": rt,
                "size": "x".join(map(str, image.shape)),
                "threads": args.threads,
                "load_avg_1min": round(os.getloadavg()[0], 2),
                "planned": planned[rt],
                "segmentation_alone_ms": round(1000 * float(np.median(alone[rt])), 1),
            }
            for s in STAGES:
                vals = [t[s] for t in stages[rt] if s in t]
                row[f"{s}_ms"] = round(1000 * float(np.median(vals)), 1) if vals else float("nan")
            row["pipeline_over_segmentation"] = round(row["total_ms"] / row["segmentation_alone_ms"], 3)
            rows.append(row)
        first = rows[-len(segs)]
        for row in rows[-len(segs) :]:
            row["total_over_torch"] = round(row["total_ms"] / first["total_ms"], 3)
            print(row)
    for rt in segs:
        mine = [r for r in rows if r["runtime"] == rt and r["image"] != "median"]
        med = {
            "image": "median",
            "runtime": rt,
            "size": mine[0]["size"],
            "threads": args.threads,
            "load_avg_1min": round(os.getloadavg()[0], 2),
            "planned": sum(r["planned"] for r in mine),
        }
        for key in mine[0]:
            if key.endswith("_ms") or key in ("pipeline_over_segmentation", "total_over_torch"):
                med[key] = round(float(np.nanmedian([r[key] for r in mine])), 3)
        rows.append(med)
    write_rows(rows, OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
