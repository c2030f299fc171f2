"""Time per query of each planner on real 512x512 vessel graphs, side by side in one run.

Graphs: ground-truth masks of phantom evaluation images and, when ``../shared/data`` is present, ARCADE val.
Queries: the source/target pairs of the case files. For each graph: GAT inference (VesselData + forward,
once per graph) and every planner's search (``plan_route``, smoothing included), timed with
the shared helper (``_timing.py``, wall clock) over ``--repeats`` repeats; the CSV gives medians, 90th percentiles
and the ratio to Dijkstra, plus "GAT inference + search" (the paper's real-time budget: aim < 5 ms) and, for
``crossing_aware``, the crossing-aware clusters built once per graph ("crossing_clusters") and their sum with its
search.

``gat_verified`` (when the reasoning model has a ``route_verifier.pt``) is timed per query with everything it
does per query: its ``verifier.k`` candidate routes, their route features, their sequences and the verifier's
forward pass; the evidence maps are computed once per graph and image, over the mask's bounding box
("verifier_maps", with "gat_inference+verifier_maps" the per-graph total), and reused by its queries.
"gat_verified_maps_per_query" times it with the maps computed per query round its candidates
(``RouteVerifier.cache_maps = False``, as before the maps were cached), side by side.

Every planner's query is timed as the graph's first: what the planners derive from the scores and keep for the
next query on the graph (``GraphScores._memo``: continuation costs, crossing probabilities) is cleared before
each call. "gat_ranked_warm" and "gat_verified_warm" time the same queries with it kept, as for a second query
on the same graph (plan.py with several targets, or replanning in the closed loop).
"gat_ranked_search" and "gat_verified_search" time their search alone, cold: the ``k`` cheapest
``gat_transitions`` routes (Yen's loopless routes on the junction-state graph, ``plan_routes(k=...)``, unsmoothed as
the choosers read them), so that the search and the judging of its candidates can be told apart.

With ``--route-run`` (a route-map model, ``reasoning.route_map``) also the ``route_map`` planner: its map is
computed per query (it depends on the source and target: "route_map_inference", the network and its two
geodesic distance maps, with "route_map_inference+search" their sum with the search).

    python benchmarks/bench_planners.py [--graphs 10] [--repeats 5] [--reasoning-run runs/graph/...]
        [--route-run models/phantom_route_map]
"""

from __future__ import annotations

import argparse
import os
import platform
from pathlib import Path

import numpy as np
import torch
from _timing import timed, write_rows

from angionav.graph import build_vessel_graph
from angionav.planning import PLANNERS, PlanningError, plan_route, plan_routes, score_graph
from angionav.planning.cases import load_inputs, read_cases

REPO = Path(__file__).resolve().parents[1]


def reasoner(run: str | None):
    """(Reasoner, description): a trained run, or an untrained GATReasoner (timing needs no weights)."""
    from angionav.reasoning.loading import Reasoner

    if run:
        return Reasoner.from_run(run), f"trained ({Path(run).name})"
    from angionav.reasoning.gat import GATReasoner

    return Reasoner(net=GATReasoner().eval(), use_geometry=True, use_patches=False), "untrained, geometry only"


def time_ms(fn, repeats: int) -> list[float]:
    """Wall milliseconds of ``repeats`` calls of ``fn()``."""
    return [timed(fn).wall_ms for _ in range(repeats)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--graphs", type=int, default=10, help="graphs per dataset")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--reasoning-run", default=None)
    parser.add_argument("--route-run", default=None, help="route-map model: also time the route_map planner")
    parser.add_argument("--phantom-cases", default=str(REPO / "experiments" / "cases" / "phantom_test.jsonl"))
    parser.add_argument("--no-arcade", action="store_true", help="phantom graphs only")
    parser.add_argument("--out", default=str(REPO / "experiments" / "benchmarks" / "planners.csv"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    rsn, weights = reasoner(args.reasoning_run)
    mapper = None
    if args.route_run:
        from angionav.reasoning.route_map import RouteMapper

        mapper = RouteMapper.from_run(args.route_run)
    sources = [("phantom", Path(args.phantom_cases), None)]
    arcade_root = REPO.parent / "shared" / "data" / "arcade"
    if not args.no_arcade and arcade_root.is_dir() and (REPO / "experiments" / "cases" / "arcade_val.jsonl").exists():
        sources.append(("arcade", REPO / "experiments" / "cases" / "arcade_val.jsonl", arcade_root))
    rows = []
    for dataset, path, root in sources:
        cases = read_cases(path)
        images = list(dict.fromkeys(c.image for c in cases))[: args.graphs]
        times: dict[str, list[float]] = {
            k: []
            for k in (
                *PLANNERS,
                "gat_inference",
                "gat_inference+search",
                "crossing_clusters",
                "crossing_clusters+search",
                "route_map_inference",
                "route_map_inference+search",
                "verifier_maps",
                "gat_inference+verifier_maps",
                "gat_verified_maps_per_query",
                "gat_ranked_warm",
                "gat_verified_warm",
                "gat_ranked_search",
                "gat_verified_search",
            )
        }
        sizes = []
        for image in images:
            mine = [c for c in cases if c.image == image]
            inputs = load_inputs(mine[0], path.parent, root)
            graph = build_vessel_graph(inputs.mask, inputs.spacing, image=inputs.image)
            sizes.append((graph.num_nodes, graph.num_edges))
            infer = time_ms(lambda: score_graph(rsn.net, graph, rsn.featurize(graph, inputs.image)), args.repeats)
            times["gat_inference"] += infer
            scores = score_graph(rsn.net, graph, rsn.featurize(graph, inputs.image))
            from angionav.graph.crossings import crossing_clusters

            clusters = time_ms(lambda: crossing_clusters(graph), args.repeats)
            times["crossing_clusters"] += clusters
            if getattr(rsn, "verifier", None) is not None:
                from angionav.planning import route_evidence as V

                def graph_maps():
                    V._MAPS.clear()
                    return V.image_evidence(graph, inputs.image)

                maps = time_ms(graph_maps, args.repeats)
                times["verifier_maps"] += maps
                times["gat_inference+verifier_maps"] += [x + float(np.median(maps)) for x in infer]
            for case in mine:
                mapped = None
                if mapper is not None:
                    from angionav.planning import GraphScores
                    from angionav.reasoning.route_map import route_pixel_costs

                    def route_scores(case=case):
                        prob = mapper.prob(inputs.image, inputs.mask, case.source_rc, case.target_rc)
                        return GraphScores(
                            np.ones(graph.num_edges), pixel_cost=route_pixel_costs(graph.edge_paths, prob)
                        )

                    mapped_ms = time_ms(route_scores, args.repeats)
                    times["route_map_inference"] += mapped_ms
                    mapped = route_scores()
                for planner in PLANNERS:
                    if planner == "route_map" and mapped is None:
                        continue
                    extra = {"ranker": rsn.ranker} if planner == "gat_ranked" else {}  # none: gat_ranked is skipped
                    if planner == "gat_verified":  # its evidence maps: once per graph (warmed by the call below)
                        extra = {"verifier": getattr(rsn, "verifier", None), "image": inputs.image}
                    given = mapped if planner == "route_map" else scores
                    try:
                        plan_route(graph, case.source_rc, case.target_rc, planner=planner, scores=given, **extra)
                    except PlanningError:
                        continue

                    def query(cold=True):
                        if cold and given is not None:
                            given._memo.clear()  # as the graph's first query: nothing derived from the scores kept
                        return plan_route(graph, case.source_rc, case.target_rc, planner=planner, scores=given, **extra)

                    t = time_ms(query, args.repeats)
                    if planner in ("gat_ranked", "gat_verified"):
                        times[f"{planner}_warm"] += time_ms(lambda: query(cold=False), args.repeats)
                        chooser = extra["ranker" if planner == "gat_ranked" else "verifier"]

                        def candidates(k=max(chooser.k, 1)):  # the chooser's search alone, as _chosen_first calls it
                            given._memo.clear()
                            return plan_routes(
                                graph,
                                case.source_rc,
                                case.target_rc,
                                planner="gat_transitions",
                                scores=given,
                                k=k,
                                smoothing_sigma_px=0.0,
                            )

                        times[f"{planner}_search"] += time_ms(candidates, args.repeats)
                    if planner == "gat_verified":
                        extra["verifier"].cache_maps = False
                        times["gat_verified_maps_per_query"] += time_ms(query, args.repeats)
                        extra["verifier"].cache_maps = True
                    if planner == "route_map":
                        times["route_map_inference+search"] += [x + float(np.median(mapped_ms)) for x in t]
                    times[planner] += t
                    if planner == "gat_transitions":
                        times["gat_inference+search"] += [x + float(np.median(infer)) for x in t]
                    if planner == "crossing_aware":
                        times["crossing_clusters+search"] += [x + float(np.median(clusters)) for x in t]
        base = float(np.median(times["dijkstra"]))
        for name, values in times.items():
            if not values:
                continue
            med = float(np.median(values))
            rows.append(
                dict(
                    dataset=dataset,
                    what=name,
                    samples=len(values),
                    graphs=len(images),
                    mean_nodes=float(np.mean([s[0] for s in sizes])),
                    mean_edges=float(np.mean([s[1] for s in sizes])),
                    median_ms=round(med, 3),
                    p90_ms=round(float(np.percentile(values, 90)), 3),
                    ratio_to_dijkstra=round(med / base, 2),
                    gat_weights=weights,
                    cpu=platform.processor() or platform.machine(),
                    torch_threads=torch.get_num_threads(),
                    omp_threads=os.environ.get("OMP_NUM_THREADS", ""),
                )
            )
    out = write_rows(rows, args.out)
    for r in rows:
        print(
            f"{r['dataset']:8s} {r['what']:22s} median {r['median_ms']:7.2f} ms  p90 {r['p90_ms']:7.2f} ms  "
            f"x{r['ratio_to_dijkstra']:.2f} of dijkstra  (n={r['samples']})"
        )
    print(f"-> {out}")


if __name__ == "__main__":
    main()
