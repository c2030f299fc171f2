"""The whole pipeline on ARCADE SYNTAX routes with one segmentation model, gap edges on and off.

``python -m angionav.evaluation.gap_eval <model> [--cases experiments/cases/arcade_val.jsonl] [--planner dijkstra]
[--out experiments/results/arcade_val_gaps.json] [--native-out experiments/results/native_val_<model>.json]``

Each image is segmented once (``Segmenter.probs_at_image_size``, as ``plan.py``); first the native-resolution
segmentation scores of every image of the split (:func:`angionav.evaluation.native_eval.evaluate_native`), then
every case through :class:`~angionav.pipeline.Pipeline` twice: with ``gaps`` off (the mask as segmented,
``max_point_distance_px`` 15) and on (``conf/plan.yaml``'s gap settings). Each route is judged by Table III's
scorers: topological path success and two-sided arrival (the primary metrics, ``evaluation.route_metrics``: a
walk along the true route's chain of SYNTAX segments, within each segment's lumen radius + 4 px, ending at the
target; two-sided: 90 % of the route within max(2 px, local radius) of the true route and 90 % of the true route
covered), and the older pixel arrival (``angionav.planning.metrics.target_arrival``: ends at the target with 90 %
of its length within 2 px of the labelled centreline). Reported per setting: those counts, mean coverage of the
true route, how many routes used a gap edge or a point extension, and the failures by kind; and the sanity rows
(``summary["sanity"]``): the same scorers on the true route and on the straight line from source to target.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
from collections import Counter
from pathlib import Path

import numpy as np

SANITY_ROUTES = ("true_route", "straight_line")
"""Routes scored beside the pipeline's, with no segmentation: the true route (every scorer should pass it) and
the straight line from source to target (it passes only where the labelled vessel is nearly straight)."""
FAILURE_KINDS = (
    ("source_far", r"^source .* from the nearest vessel"),
    ("target_far", r"^target .* from the nearest vessel"),
    ("components", r"different vessel components"),
    ("no_vessels", r"no vessels|no centreline"),
)


def failure_kind(message: str) -> str:
    """Short name of a pipeline error for the failure breakdown ("other" when none matches)."""
    for name, pattern in FAILURE_KINDS:
        if re.search(pattern, message):
            return name
    return "other"


def cached(segmenter):
    """A copy of ``segmenter`` that does not segment an image twice (same pixels): the cases of one image and the
    native scores share one segmentation."""
    from dataclasses import dataclass, field, fields

    from angionav.segmentation.inference import Segmenter

    @dataclass
    class CachedSegmenter(Segmenter):
        cache: dict = field(default_factory=dict)

        def predict_probs(self, image: np.ndarray) -> np.ndarray:
            k = hashlib.sha1(np.ascontiguousarray(image, dtype=np.float32).tobytes()).hexdigest()
            if k not in self.cache:
                self.cache[k] = super().predict_probs(image)
            return self.cache[k]

    return CachedSegmenter(**{f.name: getattr(segmenter, f.name) for f in fields(segmenter)})


def run(
    model,
    cases_file: str,
    arcade_root: str,
    planner: str = "dijkstra",
    gaps: dict | None = None,
    max_cases: int | None = None,
    progress: bool = True,
    reasoning_run: str | Path | None = None,
) -> dict:
    """Arrival and failure counts of ``cases_file`` with gaps off and on (see the module docstring);
    ``reasoning_run``: the GAT of the gat planners (a shipped model folder or run)."""
    from omegaconf import OmegaConf
    from tqdm import tqdm

    from angionav.errors import AngionavError
    from angionav.evaluation.case_scoring import arrival, arrival_two_sided, topological
    from angionav.evaluation.route_metrics import straight_line
    from angionav.pipeline import Pipeline
    from angionav.planning import PlanningError
    from angionav.planning.cases import load_inputs, read_cases
    from angionav.planning.metrics import route_coverage
    from angionav.segmentation.inference import Segmenter

    if gaps is None:
        plan_cfg = OmegaConf.load(Path(__file__).resolve().parents[3] / "conf" / "plan.yaml")
        gaps = OmegaConf.to_container(plan_cfg.gaps)
    seg = model if isinstance(model, Segmenter) else cached(Segmenter.from_run(model, "cpu"))
    cases = read_cases(cases_file)[: max_cases or None]
    settings = {"gaps_off": None, "gaps_on": dict(gaps, enabled=True)}
    reasoner = None
    if reasoning_run is not None:
        from angionav.reasoning.loading import Reasoner

        reasoner = Reasoner.from_run(reasoning_run)
    graph_cfg = dict(reasoner.graph_cfg) if reasoner is not None else None
    pipes = {name: Pipeline(seg, graph_cfg, reasoner, planner=planner, gaps=g) for name, g in settings.items()}
    per_case, inputs_key, inputs = [], None, None
    sanity = {name: Counter() for name in SANITY_ROUTES}
    for case in tqdm(cases, disable=not progress, file=sys.stderr):
        if (case.image, case.mask) != inputs_key:
            inputs, inputs_key = load_inputs(case, Path(cases_file).parent, arcade_root), (case.image, case.mask)
        for name, route in (
            ("true_route", case.true_route_rc),
            ("straight_line", straight_line(case.source_rc, case.target_rc)),
        ):
            for key, scorer in (("topological", topological), ("arrived_two_sided", arrival_two_sided)):
                sanity[name][key] += bool(scorer(case, inputs, route))
            sanity[name]["arrived"] += bool(arrival(case, inputs, route))
        for name, pipe in pipes.items():
            row = dict(
                case=case.id,
                setting=name,
                arrived=False,
                topological=False,
                arrived_two_sided=False,
                coverage=0.0,
                error="",
                kind="",
                off_mask=[],
            )
            try:
                result = pipe.plan(inputs.image, case.source_rc[::-1], case.target_rc[::-1], spacing=inputs.spacing)
                path = result.route_pixels_rc
                row.update(
                    arrived=bool(arrival(case, inputs, path)),
                    topological=bool(topological(case, inputs, path)),
                    arrived_two_sided=bool(arrival_two_sided(case, inputs, path)),
                    coverage=float(route_coverage(path, case.true_route_rc)),
                    off_mask=[
                        {
                            "kind": p["kind"],
                            "mean_prob": round(p["mean_prob"], 4),
                            "length_px": round(p["length_px"], 1),
                        }
                        for p in result.off_mask
                    ],
                    gap_edges=result.gap_edges,
                    ms=1000 * result.timings["total"],
                )
            except (PlanningError, AngionavError) as err:
                row.update(error=str(err), kind=failure_kind(str(err)))
            per_case.append(row)
    summary = {}
    for name in settings:
        rows = [r for r in per_case if r["setting"] == name]
        kinds = Counter(p["kind"] for r in rows for p in r["off_mask"])
        summary[name] = {
            "cases": len(rows),
            "planned": sum(not r["error"] for r in rows),
            "arrived": sum(r["arrived"] for r in rows),
            "arrival_rate": sum(r["arrived"] for r in rows) / max(1, len(rows)),
            "topological": sum(r["topological"] for r in rows),
            "topological_rate": sum(r["topological"] for r in rows) / max(1, len(rows)),
            "arrived_two_sided": sum(r["arrived_two_sided"] for r in rows),
            "topological_with_gap_or_extension": sum(r["topological"] and bool(r["off_mask"]) for r in rows),
            "mean_coverage": float(np.mean([r["coverage"] for r in rows])) if rows else 0.0,
            "routes_with_gap_edge": sum(any(p["kind"] == "gap" for p in r["off_mask"]) for r in rows),
            "routes_with_extension": sum(any(p["kind"].endswith("extension") for p in r["off_mask"]) for r in rows),
            "arrived_with_gap_or_extension": sum(r["arrived"] and bool(r["off_mask"]) for r in rows),
            "off_mask_parts": dict(kinds),
            "failures": dict(Counter(r["kind"] for r in rows if r["error"])),
        }
    summary["sanity"] = {name: {"cases": len(cases), **dict(c)} for name, c in sanity.items()}
    return {
        "model": str(getattr(model, "run_id", model)),
        "cases_file": str(cases_file),
        "planner": planner,
        "reasoning_run": None if reasoner is None else str(reasoning_run),
        "gaps": gaps,
        "summary": summary,
        "per_case": per_case,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m angionav.evaluation.gap_eval", description=__doc__.splitlines()[0])
    parser.add_argument("model")
    parser.add_argument("--cases", default="experiments/cases/arcade_val.jsonl")
    parser.add_argument("--arcade-root", default="../shared/data/arcade")
    parser.add_argument("--planner", default="dijkstra")
    parser.add_argument("--reasoning-run", default=None, help="the GAT of the gat planners (model folder or run)")
    parser.add_argument("--max-cases", type=int, default=None)
    parser.add_argument("--out", default="experiments/results/arcade_val_gaps.json")
    parser.add_argument(
        "--native-out",
        default=None,
        help="also score every val image at native resolution first "
        "(JSON here); its probabilities are reused for the cases",
    )
    args = parser.parse_args(argv)
    from angionav.errors import AngionavError
    from angionav.segmentation.inference import Segmenter

    try:
        seg = cached(Segmenter.from_run(args.model, "cpu"))
        if args.native_out:
            from angionav.evaluation.native_eval import evaluate_native

            native = evaluate_native(seg, args.arcade_root, "val")
            native["model"] = args.model
            Path(args.native_out).parent.mkdir(parents=True, exist_ok=True)
            Path(args.native_out).write_text(json.dumps(native, indent=1))
            print(json.dumps({k: v for k, v in native.items() if k != "per_image"}))
        report = run(
            seg, args.cases, args.arcade_root, args.planner, max_cases=args.max_cases, reasoning_run=args.reasoning_run
        )
    except AngionavError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=1))
    print(json.dumps(report["summary"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
