"""Topological Table III over phantom crossing cases: every planner, the sanity rows and the graph ceilings.

For each case (``planning.cases``; phantom cases regenerate their image, mask and 3D truth from the seed) the
vessel graph of the ground-truth mask is built once, and each *method* gives a route that
``evaluation.route_metrics.score_route`` judges (topological path success, two-sided arrival, per-junction
transitions). Methods:

* sanity rows: ``true_route`` (the phantom's own centreline: 100 % by construction), ``straight_line`` (source to
  target), ``random_walk`` (Dijkstra on random edge weights, seeded by the case);
* the planners of ``planning.PLANNERS`` (``gat`` / ``gat_transitions`` need a reasoner or a scores function);
* graph routes have their ends joined to the case's source and target through the lumen (``join_ends``);
* ceilings: the route of least off-route length (uncapped pixel costs, ``route_metrics.off_route_pixel_costs``)
  over node states (``ceiling_node``), over (node, incoming edge) states (``ceiling_state``) and over those
  states on the crossing-aware clusters (``ceiling_crossing``, ``graph.crossings``).

Rows give successes / cases with 95 % Wilson intervals (``scipy.stats.binomtest(...).proportion_ci``), overall and
per crossing type (cases whose route passes a genuine X-type / side-by-side crossing), and per-junction transition
accuracy per cluster kind. Run: ``python -m angionav.evaluation.crossing_eval --cases FILE.jsonl``.
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from angionav.evaluation.route_metrics import (
    Cluster,
    RouteTruth,
    graph_clusters,
    join_ends,
    off_route_pixel_costs,
    phantom_truth,
    random_pixel_costs,
    score_route,
    straight_line,
)

SANITY = ("true_route", "straight_line", "random_walk")
CEILINGS = ("ceiling_node", "ceiling_state", "ceiling_crossing")
KINDS = ("crossing-x", "crossing-side", "bifurcation", "other")


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson interval of k / n (fractions)."""
    from scipy.stats import binomtest

    if n == 0:
        return float("nan"), float("nan")
    ci = binomtest(int(k), int(n)).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def cell(k: int, n: int) -> str:
    """``k / n (rate %) [lo, hi]``."""
    if n == 0:
        return "– / 0"
    lo, hi = wilson(k, n)
    return f"{k} / {n} ({100 * k / n:.1f}%) [{100 * lo:.1f}, {100 * hi:.1f}]"


def cluster_kinds(graph, sample, tags: list[dict] | None = None) -> dict[int, str]:
    """group index -> "bifurcation", "crossing-x", "crossing-side" or "other" from the phantom's truth
    (``graph.labels.label_phantom`` node types; a crossing group takes the type of the nearest crossing tag)."""
    from angionav.graph.labels import BIFURCATION_TYPE, CROSSING_TYPE, label_phantom

    lab = label_phantom(graph, sample)
    out = {}
    centres = np.array([c.rc for c in sample.crossings]).reshape(-1, 2)
    for g, grp in enumerate(graph.groups):
        t = int(lab.node_type[grp.nodes[0]])
        if t == CROSSING_TYPE and len(centres):
            rc = graph.node_rc[grp.nodes].mean(0)
            near = int(np.argmin(np.linalg.norm(centres - rc, axis=1)))
            kind = tags[near]["type"] if tags else "x"
            out[g] = "crossing-x" if kind == "x" else "crossing-side"
        elif t == BIFURCATION_TYPE:
            out[g] = "bifurcation"
        else:
            out[g] = "other"
    return out


def _seed_of(case_id: str) -> int:
    return int(hashlib.sha1(case_id.encode()).hexdigest()[:8], 16)


def method_routes(
    case, graph, truth: RouteTruth, methods: Sequence[str], scores=None, planner_kwargs: dict | None = None
) -> dict[str, tuple[np.ndarray | None, float, str]]:
    """method -> (route pixels or None, planning ms, error) for one case on one graph."""
    from angionav.planning import PLANNERS, PlanningError, plan_route
    from angionav.planning.planners import plan_with_pixel_costs

    out = {}
    for m in methods:
        t0 = time.perf_counter()
        path, err = None, ""
        try:
            if m == "true_route":
                path = truth.path_rc
            elif m == "straight_line":
                path = straight_line(case.source_rc, case.target_rc)
            elif m == "random_walk":
                path = plan_with_pixel_costs(
                    graph, case.source_rc, case.target_rc, random_pixel_costs(graph.edge_paths, _seed_of(case.id))
                ).pixel_path
            elif m in CEILINGS:
                costs = off_route_pixel_costs(graph.edge_paths, truth)
                path = plan_with_pixel_costs(
                    graph,
                    case.source_rc,
                    case.target_rc,
                    costs,
                    search="node" if m == "ceiling_node" else "transition",
                    clusters="crossing" if m == "ceiling_crossing" else "graph",
                ).pixel_path
            elif m.split(":")[0] in PLANNERS:  # "planner" or "planner:variant" (options under either name)
                base = m.split(":")[0]
                opts = (planner_kwargs or {}).get(m, (planner_kwargs or {}).get(base, {}))
                path = plan_route(graph, case.source_rc, case.target_rc, planner=base, scores=scores, **opts).pixel_path
            else:
                raise ValueError(f"unknown method '{m}'")
        except PlanningError as e:
            err = str(e)
        ms = 1000 * (time.perf_counter() - t0)
        if m not in ("true_route", "straight_line") and graph.mask is not None:
            path = join_ends(path, case.source_rc, case.target_rc, graph.mask)
        out[m] = (path, ms, err)
    return out


def evaluate_cases(
    cases,
    methods: Sequence[str],
    graph_kwargs: dict | None = None,
    scores_fn: Callable | None = None,
    planner_kwargs: dict | None = None,
    build_graph: Callable | None = None,
    progress: bool = False,
) -> list[dict]:
    """One record per case x method (ground-truth masks of phantom cases): case, method, types, topological,
    arrival, reached, precision, recall, j_<kind>_n / j_<kind>_ok (junction transitions), plan_ms, error.

    ``scores_fn(case, sample, graph)`` -> GraphScores for the gat planners; ``build_graph(mask, spacing, image)``
    replaces ``build_vessel_graph``."""
    from angionav.data.phantom.generate import generate_phantom
    from angionav.graph import build_vessel_graph

    records = []
    cached = (None, None, None)
    for n, case in enumerate(cases):
        if not case.image.startswith("phantom:"):
            raise ValueError(f"case {case.id}: evaluate_cases needs phantom cases (the 3D truth)")
        if cached[0] != case.image:
            sample = generate_phantom(int(case.image.split(":", 1)[1]), case.meta.get("phantom_config"))
            graph = (
                build_graph(sample.mask, tuple(sample.spacing), sample.image)
                if build_graph is not None
                else build_vessel_graph(sample.mask, tuple(sample.spacing), image=sample.image, **(graph_kwargs or {}))
            )
            kinds = cluster_kinds(graph, sample, case.meta.get("crossing_tags"))
            scores = scores_fn(case, sample, graph) if scores_fn is not None else None
            cached = (case.image, (sample, graph, kinds, scores), None)
        sample, graph, kinds, scores = cached[1]
        truth = phantom_truth(case, sample)
        clusters: list[Cluster] = graph_clusters(graph, truth, kinds)
        types = list(case.meta.get("genuine_types", []))
        for m, (path, ms, err) in method_routes(case, graph, truth, methods, scores, planner_kwargs).items():
            res = score_route(path, truth, clusters)
            rec = dict(
                case=case.id,
                method=m,
                types="+".join(types),
                topological=bool(res["topological"]),
                arrival=bool(res["arrival"]),
                reached=bool(res["reached"]),
                precision=round(res["precision"], 4),
                recall=round(res["recall"], 4),
                plan_ms=round(ms, 3),
                error=err,
            )
            for kind in KINDS:
                mine = [j for j in res["junctions"] if j["kind"] == kind]
                rec[f"j_{kind}_n"], rec[f"j_{kind}_ok"] = len(mine), sum(j["correct"] for j in mine)
            records.append(rec)
        if progress and (n + 1) % 25 == 0:
            print(f"  {n + 1} / {len(cases)} cases", flush=True)
    return records


def summarise(records: list[dict], methods: Sequence[str] | None = None, titles: dict | None = None) -> list[dict]:
    """One row per method: topological / arrival over all cases and per crossing type (X-type, side-by-side
    cases), per-junction transition accuracy per cluster kind, median planning ms; each k, n, rate, lo, hi and a
    formatted cell."""
    methods = methods or list(dict.fromkeys(r["method"] for r in records))
    rows = []
    for m in methods:
        mine = [r for r in records if r["method"] == m]
        if not mine:
            continue
        row: dict = dict(method=(titles or {}).get(m, m), key=m, cases=len(mine))

        def put(name, k, n, row=row):
            lo, hi = wilson(k, n)
            row.update(
                {
                    f"{name}_k": k,
                    f"{name}_n": n,
                    f"{name}_rate": k / n if n else float("nan"),
                    f"{name}_lo": lo,
                    f"{name}_hi": hi,
                    name: cell(k, n),
                }
            )

        put("topological", sum(r["topological"] for r in mine), len(mine))
        put("arrival", sum(r["arrival"] for r in mine), len(mine))
        for t, label in (("x", "x_cases"), ("side", "side_cases")):
            sub = [r for r in mine if t in r["types"].split("+")]
            put(f"topological_{label}", sum(r["topological"] for r in sub), len(sub))
        for kind in KINDS:
            put(f"transition_{kind}", sum(r[f"j_{kind}_ok"] for r in mine), sum(r[f"j_{kind}_n"] for r in mine))
        put(
            "transition_all",
            sum(r[f"j_{k}_ok"] for r in mine for k in KINDS),
            sum(r[f"j_{k}_n"] for r in mine for k in KINDS),
        )
        row["plan_ms_median"] = float(np.median([r["plan_ms"] for r in mine]))
        row["failures"] = sum(bool(r["error"]) for r in mine)
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> None:
    """Evaluate the methods over a case file and write <out>.csv (rows) and <out>_cases.csv (per case)."""
    import argparse

    import pandas as pd

    from angionav.planning import PLANNERS
    from angionav.planning.cases import read_cases

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--cases", default="experiments/cases/phantom_crossings_test.jsonl")
    parser.add_argument(
        "--methods", nargs="+", default=list(SANITY) + [p for p in PLANNERS if not p.startswith("gat")] + list(CEILINGS)
    )
    parser.add_argument("--max-cases", type=int, default=None)
    parser.add_argument(
        "--seeds",
        nargs=2,
        type=int,
        default=None,
        metavar=("FIRST", "COUNT"),
        help="instead of --cases: the crossing cases of these phantom seeds (e.g. training seeds "
        "0.. to choose planner options without touching the held-out ones)",
    )
    parser.add_argument(
        "--planner-conf",
        default="conf/planner",
        help="folder of <planner>.yaml whose options go to plan_route (as Table III); '' for none",
    )
    parser.add_argument(
        "--planner-options",
        default="{}",
        help='JSON: planner -> plan_route keyword arguments, e.g. \'{"crossing_aware": {"turn_weight": 0.1}}\'',
    )
    parser.add_argument("--out", default="experiments/results/table3_topology")
    args = parser.parse_args(argv)
    import json

    if args.seeds:
        from angionav.planning.case_generation import phantom_cases

        cases = phantom_cases(range(args.seeds[0], args.seeds[0] + args.seeds[1]), genuine_only=True)
    else:
        cases = read_cases(args.cases)
    cases = cases[: args.max_cases or None]
    from angionav.evaluation.table3 import planner_options

    options = planner_options(args.planner_conf or None, PLANNERS)
    options = {k: {o: v for o, v in opts.items() if o != "smoothing_sigma_px"} for k, opts in options.items()}
    options.update(json.loads(args.planner_options))
    records = evaluate_cases(cases, args.methods, planner_kwargs=options, progress=True)
    rows = summarise(records, args.methods)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(out.with_suffix(".csv"), index=False)
    pd.DataFrame(records).to_csv(out.parent / f"{out.name}_cases.csv", index=False)
    for r in rows:
        print(
            f"{r['method']:16s} topo {r['topological']:34s} arrival {r['arrival']:34s} "
            f"X {r['topological_x_cases']:30s} side {r['topological_side_cases']:30s} "
            f"trans-x {r['transition_crossing-x']}"
        )
    print(f"-> {out.with_suffix('.csv')}")


if __name__ == "__main__":
    main()
