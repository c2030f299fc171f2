"""Fit the route ranker of a reasoning model: candidates, their features and their topological outcome.

For every crossing case of a case set (``table3.read_case_set``: a JSON Lines file or ``phantom-seeds:FIRST:COUNT``)
the case's ground-truth mask goes through the same ``Pipeline`` graph as Table III; the model scores the graph,
``plan_routes(planner="gat_transitions", k=K)`` gives the K cheapest routes, and each is judged by the topological
path success of ``evaluation.route_metrics`` (the Table III metric). ``fit_ranker`` then fits the ranker to
choose a correct candidate; it is saved as ``route_ranker.json`` beside the model's weights, where ``Reasoner``
finds it. Fit on seeds no table reports (the phantom's validation range) and no GAT was trained on.

    python -m angionav.evaluation.ranking_data models/phantom_gat phantom-seeds:52000:800 phantom-seeds:51000:150 \
        --k 5 --out models/phantom_gat/route_ranker.json

Also reports success of the first candidate, of the ranker's choice (on the fitting cases) and the share of cases
whose K candidates hold a correct route (the most any ranker could reach).

With ``--verifier`` it fits a route verifier instead (``planning.verifier``: the candidates' image evidence,
sampled along each; ``route_verifier.pt``, used by the ``gat_verified`` planner), and ``--holdout`` case sets are
scored with the fitted model without being fitted on (their counts go into the saved model's meta):

    python -m angionav.evaluation.ranking_data models/phantom_gat phantom-seeds:52000:800 phantom-seeds:51000:150 \
        phantom-seeds:55000:1200 --k 10 --verifier --holdout phantom-seeds:53000:200 \
        --out models/phantom_gat/route_verifier.pt

``--masks ground_truth predicted --segmentation-run models/phantom_scarunet512`` collects every case twice: on the
graph of its ground-truth mask and on the graph of the mask the segmenter predicts from the image (as Table III's
``masks=predicted``), so that the verifier also learns from candidates along spurious or broken edges.

With ``--calibrate`` it fits nothing new to the routes: it scores the case sets' candidates with the model's
shipped verifier and fits the temperature of its route choice probability (``planning.verifier.fit_temperature``),
written as JSON (``route_verifier_calibration.json`` beside the verifier, where ``Reasoner`` reads it), with how
often the chosen routes were right at each probability, on those cases and on ``--holdout`` ones:

    python -m angionav.evaluation.ranking_data models/phantom_gat phantom-seeds:53000:100 --calibrate \
        --holdout phantom-seeds:53100:100 --masks ground_truth predicted \
        --segmentation-run models/phantom_scarunet512 --out models/phantom_gat/route_verifier_calibration.json
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Sequence

import numpy as np

from angionav.errors import AngionavError
from angionav.planning import PlanningError


def collect(
    cases: Sequence,
    reasoner,
    k: int,
    max_point_distance_px: float = 15.0,
    sequences: bool = False,
    segmenter=None,
) -> list[dict]:
    """Per crossing case: dict(case, masks, feats (K', F), ok (K',) bool, costs), with ``sequences`` also seqs (the
    K' candidates' ``planning.route_evidence.route_sequence``); cases the pipeline refuses are skipped.

    ``segmenter``: None plans on the case's ground-truth mask; a ``Segmenter`` lets it segment the image first (the
    graph of a predicted mask, as Table III's ``masks=predicted``), so that the candidates include routes along
    spurious or broken edges and the verifier learns to judge them."""
    from angionav.evaluation import table3 as t3
    from angionav.evaluation.case_scoring import topological
    from angionav.evaluation.route_metrics import join_ends
    from angionav.pipeline import Pipeline
    from angionav.planning.cases import load_inputs
    from angionav.planning.planners import plan_routes
    from angionav.planning.ranking import route_features
    from angionav.planning.route_evidence import candidate_sequences

    options = t3.planner_options("conf/planner", ["gat_transitions"]).get("gat_transitions", {})
    options.pop("snap_tolerance_px", None)
    pipe = Pipeline(segmenter, dict(reasoner.graph_cfg), reasoner, planner="gat_transitions")
    source = "ground_truth" if segmenter is None else "predicted"
    records = []
    found: dict = {}

    def keep_candidates(graph, source_rc, target_rc, tolerance):
        found["routes"] = plan_routes(
            graph, source_rc, target_rc, planner="gat_transitions", scores=found["scores"], k=k,
            snap_tolerance_px=tolerance, **options,
        )  # fmt: skip
        if sequences:
            found["seqs"] = candidate_sequences(found["routes"], graph, found["image"], source_rc, target_rc)
        return found["routes"][0]

    def scores_of(graph):
        from angionav.planning.scores import score_graph

        found["scores"] = score_graph(reasoner.net, graph, reasoner.graph_data(graph, found["image"]))
        return found["scores"]

    for i, case in enumerate(c for c in cases if c.is_crossing_case):
        if i and i % 50 == 0:
            logging.getLogger(__name__).info("ranking data: %d cases", i)
        inputs = load_inputs(case, ".", None)
        found.clear()
        found["image"] = inputs.image
        try:
            result = pipe.plan(
                inputs.image,
                case.source_rc[::-1],
                case.target_rc[::-1],
                mask=inputs.mask if segmenter is None else None,
                spacing=inputs.spacing,
                scores_fn=scores_of,
                route_fn=keep_candidates,
            )
        except (PlanningError, AngionavError):
            continue
        routes = found["routes"]
        ok = [
            bool(topological(case, inputs, join_ends(r.pixel_path, case.source_rc, case.target_rc, result.mask)))
            for r in routes
        ]
        feats = route_features(routes, result.graph, found["scores"], found["scores"].transition_geometry)
        records.append(dict(case=case.id, masks=source, feats=feats, ok=ok, costs=[r.cost for r in routes]))
        if sequences:
            records[-1]["seqs"] = found["seqs"]
    return records


def _choice(model, record: dict) -> int:
    """The candidate a RouteRanker or RouteVerifier picks from a record's first ``model.k``."""
    from angionav.planning.verifier import RouteVerifier

    if isinstance(model, RouteVerifier):
        k = model.k
        scores = model.score_sequences(record["seqs"][:k], np.asarray(record["feats"][:k]))
        return int(np.argmax(scores)) if len(scores) else 0
    return model.choose(record["feats"][: model.k])


def summary(records: list[dict], ranker=None) -> dict:
    """Counts: cases, first candidate correct, the ranker's (or verifier's) choice correct, any candidate correct."""
    out = dict(
        cases=len(records),
        first=sum(r["ok"][0] for r in records),
        any=sum(any(r["ok"][: ranker.k if ranker is not None else None]) for r in records),
    )
    if ranker is not None:
        out["ranked"] = sum(r["ok"][_choice(ranker, r)] for r in records)
    return out


CALIBRATION_BINS = (0.0, 0.5, 0.7, 0.9, 0.99, 1.0)
"""Choice-probability bins of the calibration report (the last one closed)."""


def reliability(probabilities: Sequence[float], correct: Sequence[bool]) -> list[dict]:
    """Per ``CALIBRATION_BINS`` bin: its range, the chosen routes in it, how many were right, their mean probability."""
    p, y = np.asarray(probabilities, dtype=np.float64), np.asarray(correct, dtype=bool)
    rows = []
    for i, (lo, hi) in enumerate(zip(CALIBRATION_BINS[:-1], CALIBRATION_BINS[1:])):
        inside = (p >= lo) & ((p < hi) if i < len(CALIBRATION_BINS) - 2 else (p <= hi))
        rows.append(
            dict(
                range=[lo, hi],
                routes=int(inside.sum()),
                correct=int(y[inside].sum()),
                mean_probability=round(float(p[inside].mean()), 4) if inside.any() else None,
            )
        )
    return rows


def calibrate(verifier, records: list[dict], held_records: list[dict]) -> dict:
    """The calibration document of ``--calibrate``: the temperature fitted on ``records`` (their chosen candidates'
    correctness) and the reliability of the probabilities on them and on ``held_records``, by mask source."""
    from angionav.planning.verifier import choice_probabilities, fit_temperature

    def chosen(recs):
        scores = [verifier.score_sequences(r["seqs"][: verifier.k], np.asarray(r["feats"][: verifier.k])) for r in recs]
        right = [bool(r["ok"][int(np.argmax(s))]) if len(s) else False for r, s in zip(recs, scores)]
        return scores, right

    scores, right = chosen(records)
    temperature = fit_temperature(scores, right)
    doc = dict(temperature=round(temperature, 4))
    for name, recs in (("fit", records), ("holdout", held_records)):
        if not recs:
            continue
        s, y = chosen(recs) if recs is not records else (scores, right)
        masks = [r["masks"] for r in recs]
        report = {}
        for source in ["all", *dict.fromkeys(masks)]:
            keep = [i for i, m in enumerate(masks) if source in ("all", m)]
            for label, t in (("uncalibrated", 1.0), ("calibrated", temperature)):
                p = [float(choice_probabilities(s[i], t).max()) for i in keep]
                report[f"{source}_{label}"] = dict(
                    routes=len(keep),
                    correct=int(sum(y[i] for i in keep)),
                    mean_probability=round(float(np.mean(p)), 4),
                    bins=reliability(p, [y[i] for i in keep]),
                )
        doc[name] = report
    return doc


def main(argv: Sequence[str] | None = None) -> int:
    from angionav.evaluation.table3 import load_reasoner, load_segmenter, read_case_set
    from angionav.planning.ranking import fit_ranker
    from angionav.planning.verifier import fit_verifier

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("reasoning_run", help="reasoning run or shipped model folder (models/phantom_gat)")
    parser.add_argument("case_sets", nargs="+", help="JSON Lines case files or phantom-seeds:FIRST:COUNT")
    parser.add_argument("--k", type=int, default=5, help="candidates per case (default 5)")
    parser.add_argument("--l2", type=float, default=1e-2, help="L2 weight of the ranker's fit (default 0.01)")
    parser.add_argument(
        "--verifier", action="store_true", help="fit a route verifier (planning.verifier; route_verifier.pt)"
    )
    parser.add_argument("--epochs", type=int, default=30, help="verifier: passes over the cases (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="verifier: seed of its initialisation and order")
    parser.add_argument(
        "--ensemble", type=int, default=1, help="verifier: networks fitted (seeds seed, seed + 1, ...), averaged"
    )
    parser.add_argument(
        "--holdout", nargs="*", default=[], help="case sets to score the fitted model on (not fitted on)"
    )
    parser.add_argument(
        "--masks",
        nargs="+",
        choices=("ground_truth", "predicted"),
        default=["ground_truth"],
        help="graphs of the cases' ground-truth masks, of masks --segmentation-run predicts, or both (each case "
        "once per source; default ground_truth)",
    )
    parser.add_argument("--segmentation-run", help="segmentation run or shipped model for --masks predicted")
    parser.add_argument(
        "--ground-truth-case-sets",
        nargs="*",
        default=[],
        help="more case sets to fit on, on the graphs of their ground-truth masks only (whatever --masks says; "
        "no segmentation, so several times cheaper to collect)",
    )
    parser.add_argument(
        "--calibrate",
        action="store_true",
        help="fit the temperature of the model's verifier's route choice probability instead (JSON: "
        "route_verifier_calibration.json)",
    )
    parser.add_argument("--out", required=True, help="where to write the ranker (route_ranker.json or .pt)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.calibrate:
        return _calibrate_main(args)
    try:
        masks = list(dict.fromkeys(args.masks))
        if "predicted" in masks and not args.segmentation_run:
            raise ValueError("--masks predicted needs --segmentation-run (e.g. models/phantom_scarunet512)")
        reasoner = load_reasoner(args.reasoning_run, choosers=False)  # it fits them: older files are not read
        segmenters = {
            source: load_segmenter(args.segmentation_run) if source == "predicted" else None for source in masks
        }
        cases = [c for spec in args.case_sets for c in read_case_set(spec)]
        gt_cases = [c for spec in args.ground_truth_case_sets for c in read_case_set(spec)]
        held = [c for spec in args.holdout for c in read_case_set(spec)]
        records, held_records = [], []
        for segmenter in segmenters.values():
            records += collect(cases, reasoner, args.k, sequences=args.verifier, segmenter=segmenter)
            if held:
                held_records += collect(held, reasoner, args.k, sequences=args.verifier, segmenter=segmenter)
        records += collect(gt_cases, reasoner, args.k, sequences=args.verifier) if gt_cases else []
        if args.verifier:
            model = fit_verifier(
                [r["seqs"] for r in records],
                [r["feats"] for r in records],
                [r["ok"] for r in records],
                k=args.k,
                epochs=args.epochs,
                seed=args.seed,
                ensemble=args.ensemble,
            )
        else:
            model = fit_ranker([r["feats"] for r in records], [r["ok"] for r in records], k=args.k, l2=args.l2)
    except (AngionavError, ValueError, OSError) as exc:
        from angionav.errors import one_line

        print(f"error: {one_line(exc)}")
        return 1
    stats = summary(records, model)
    held_stats = summary(held_records, model) if held_records else {}
    by_source = {
        source: summary([r for r in held_records if r["masks"] == source], model)
        for source in masks
        if len(masks) > 1 and any(r["masks"] == source for r in held_records)
    }
    model.meta = dict(
        model.meta or {},
        case_sets=list(args.case_sets),
        **({"ground_truth_case_sets": list(args.ground_truth_case_sets)} if args.ground_truth_case_sets else {}),
        reasoning_run=str(args.reasoning_run),
        reasoning_config_hash=getattr(reasoner, "config_hash", ""),
        masks=masks,
        **({"segmentation_run": str(args.segmentation_run)} if "predicted" in masks else {}),
        **({"epochs": args.epochs, "seed": args.seed, "ensemble": args.ensemble} if args.verifier else {"l2": args.l2}),
        **{f"fit_{key}": int(value) for key, value in stats.items()},
        **({"holdout_sets": list(args.holdout)} if held_records else {}),
        **{f"holdout_{key}": int(value) for key, value in held_stats.items()},
        **{f"holdout_{src}_{key}": int(value) for src, st in by_source.items() for key, value in st.items()},
    )
    model.save(args.out)
    for name, st in (
        ("fitted", stats),
        ("held out", held_stats),
        *((f"held out, {k}", v) for k, v in by_source.items()),
    ):
        if st:
            print(
                f"{name}: {st['cases']} cases: first candidate {st['first']}, "
                f"{'verifier' if args.verifier else 'ranker'} {st['ranked']}, any of {args.k} {st['any']}"
            )
    print(f"wrote {args.out}")
    return 0


def _calibrate_main(args) -> int:
    """``--calibrate``: score the case sets with the model's verifier and write its temperature (see the module)."""
    import json
    from pathlib import Path

    from angionav.errors import one_line
    from angionav.evaluation.table3 import load_reasoner, load_segmenter, read_case_set

    try:
        masks = list(dict.fromkeys(args.masks))
        if "predicted" in masks and not args.segmentation_run:
            raise ValueError("--masks predicted needs --segmentation-run (e.g. models/phantom_scarunet512)")
        reasoner = load_reasoner(args.reasoning_run)
        verifier = getattr(reasoner, "verifier", None)
        if verifier is None:
            raise ValueError(f"{args.reasoning_run} has no route verifier (route_verifier.pt) to calibrate")
        cases = [c for spec in args.case_sets for c in read_case_set(spec)]
        held = [c for spec in args.holdout for c in read_case_set(spec)]
        records, held_records = [], []
        for source in masks:
            segmenter = load_segmenter(args.segmentation_run) if source == "predicted" else None
            records += collect(cases, reasoner, verifier.k, sequences=True, segmenter=segmenter)
            held_records += collect(held, reasoner, verifier.k, sequences=True, segmenter=segmenter) if held else []
        if not records:
            raise ValueError("no crossing case of the case sets could be planned: nothing to calibrate on")
        doc = calibrate(verifier, records, held_records)
    except (AngionavError, ValueError, OSError) as exc:
        print(f"error: {one_line(exc)}")
        return 1
    doc.update(
        reasoning_run=str(args.reasoning_run),
        case_sets=list(args.case_sets),
        holdout_sets=list(args.holdout),
        masks=masks,
        **({"segmentation_run": str(args.segmentation_run)} if "predicted" in masks else {}),
    )
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    for name in ("fit", "holdout"):
        for key in ("all_uncalibrated", "all_calibrated"):
            if key in doc.get(name, {}):
                r = doc[name][key]
                print(
                    f"{name}, {key.split('_')[1]}: {r['correct']} / {r['routes']} chosen routes right, mean probability "
                    f"{r['mean_probability']:.3f}"
                )
    print(f"temperature {doc['temperature']}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
