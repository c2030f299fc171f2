"""What limits the crossing planners: oracles on phantom crossing cases (ground-truth masks), one table.

Rows (topological path success, the Table III metric, on the crossing cases of a case set):

* ``gat_transitions``: the shipped GAT's continuation scores (the planner of Table III).
* ``gat_transitions, any of k``: some of its k cheapest routes (``plan_routes(k=...)``) is correct: the most a
  ranker over those candidates could reach.
* ``labels (undirected)``: continuation scores taken from the phantom's own labels (``graph.labels``): a perfect
  first-order scorer of the kind the GAT is trained to be.
* ``labels (directed)``: as above, but a continuation a -> b is valid only when the route travels distally on
  both edges (one vessel continuing, or parent -> child at a true bifurcation): returns into a parent are
  forbidden.
* ``vessel states``: the shortest route over (piece, node, vessel) states (``search.strand_search``): each edge
  carries the vessels whose projected lumen covers a quarter of it, the route keeps its vessel and may change
  only to a child within 60 px of that child's true branch point, starting on the true route's first vessel and
  ending on its last. Cases where no such route exists are counted as failures and reported.

    PYTHONPATH=src python tools/oracle_study.py phantom-seeds:51000:150 --k 5
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy.spatial import cKDTree


def _vessel_sets(graph, sample, tol_px: float = 3.0, share: float = 0.25) -> list[set[int]]:
    trees = [cKDTree(v.points_rc) for v in sample.vessels]
    out = []
    for path in graph.edge_paths:
        pts = path.astype(float)
        core = pts[3:-3] if len(pts) > 12 else pts
        cover = set()
        for v, tree in zip(sample.vessels, trees):
            d, i = tree.query(core)
            if np.mean(d <= v.radius_px[i] + tol_px) >= share:
                cover.add(v.id)
        out.append(cover)
    return out


def _arc_ends(graph, sample, sets, tol_px: float = 3.0) -> dict:
    """(edge, vessel) -> (index on the vessel near the edge's first end, near its last end)."""
    trees = {v.id: cKDTree(v.points_rc) for v in sample.vessels}
    out = {}
    for e, path in enumerate(graph.edge_paths):
        a, b = path[min(3, len(path) - 1)], path[max(len(path) - 4, 0)]
        for v in sets[e]:
            out[(e, v)] = (int(trees[v].query(a)[1]), int(trees[v].query(b)[1]))
    return out


def directed_label_scores(case, inputs, graph, reach_px: float = 15.0, slack: int = 2):
    """GraphScores whose continuation a -> b is 0.95 when a route may travel distally from a into b, else 0.05."""
    from angionav.evaluation.case_scoring import phantom_sample
    from angionav.graph.build import transition_pairs
    from angionav.graph.labels import label_phantom
    from angionav.planning.scores import label_scores

    sample = phantom_sample(case)
    sets = _vessel_sets(graph, sample, share=0.5)
    ends = _arc_ends(graph, sample, sets)
    bifs = [(b.parent, b.child, np.asarray(b.rc, float)) for b in sample.bifurcations]

    def at(e, v, node):  # (index at the group's end, index at the far end)
        i0, i1 = ends[(e, v)]
        return (i0, i1) if node == int(graph.edges[e][0]) else (i1, i0)

    prob = {}
    for g, a, b in transition_pairs(graph).tolist():
        nodes = set(graph.groups[g].nodes)
        centre = graph.node_rc[graph.groups[g].nodes].astype(float)
        node = {
            e: int(graph.edges[e][0]) if int(graph.edges[e][0]) in nodes else int(graph.edges[e][1]) for e in (a, b)
        }
        for x, y in ((a, b), (b, a)):
            ok = False
            for v in sets[x] & sets[y]:
                xh, xf = at(x, v, node[x])
                yh, yf = at(y, v, node[y])
                ok |= xh >= xf - slack and yf >= yh - slack and yf > xf
            for p, c, rc in bifs:
                if (x, p) in ends and (y, c) in ends and np.min(np.linalg.norm(centre - rc, axis=1)) <= reach_px:
                    xh, xf = at(x, p, node[x])
                    yh, yf = at(y, c, node[y])
                    ok |= xh >= xf - slack and yf >= yh - slack
            prob[(g, x, y)] = 0.95 if ok else 0.05
    scores = label_scores(label_phantom(graph, sample))
    scores.transition_prob = prob
    return scores


def vessel_state_route(case, inputs, reach_px: float = 60.0):
    """A Pipeline ``route_fn``: the shortest route over (piece, node, vessel) states (module docstring)."""
    from angionav.evaluation.case_scoring import case_truth, phantom_sample
    from angionav.planning.errors import PlanningError
    from angionav.planning.heuristic import JunctionRules
    from angionav.planning.planners import _finish
    from angionav.planning.routing_graph import SearchGraph, prepare
    from angionav.planning.search import strand_search

    sample = phantom_sample(case)
    chain = [v.label for v in case_truth(case, inputs).chain]

    def route(graph, source_rc, target_rc, tolerance):
        sets = _vessel_sets(graph, sample)
        routing = prepare(graph)
        src, tgt = routing.snap(source_rc, tolerance, "source"), routing.snap(target_rc, tolerance, "target")
        sg = SearchGraph(routing, [src, tgt])
        s, t = sg.point_nodes
        children: dict[int, list] = {}
        for bif in sample.bifurcations:
            children.setdefault(bif.parent, []).append((bif.child, np.asarray(bif.rc, float)))
        centres = {g: graph.node_rc[grp.nodes].astype(float) for g, grp in enumerate(routing.groups)}

        def start(e):
            return [(chain[0], 0.0)] if chain[0] in sets[e] else []

        def move(g, a, b, v):
            out = [(v, 0.0)] if v in sets[b] or not sets[b] else []
            for c, rc in children.get(v, []) if g >= 0 else []:
                if c in sets[b] and np.min(np.linalg.norm(centres[g] - rc, axis=1)) <= reach_px:
                    out.append((c, 0.0))
            return out

        found = strand_search(
            sg, s, t, lambda p: routing.piece_length(sg.pieces[p]), start, move, lambda v: v == chain[-1]
        )
        if found is None:
            raise PlanningError("no route over vessel states")
        return _finish(sg, src, tgt, graph, *found, JunctionRules(graph, routing.groups), None, None, "dijkstra", 2.0)

    return route


def main(argv=None) -> int:
    from angionav.evaluation import case_scoring
    from angionav.evaluation import table3 as t3
    from angionav.evaluation.ranking_data import collect
    from angionav.evaluation.route_metrics import join_ends
    from angionav.pipeline import Pipeline
    from angionav.planning import PlanningError
    from angionav.planning.cases import load_inputs

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("cases", help="case file or phantom-seeds:FIRST:COUNT (not the held-out test cases)")
    parser.add_argument("--k", type=int, default=5)
    parser.add_argument("--reasoning-run", default="models/phantom_gat")
    args = parser.parse_args(argv)
    cases = [c for c in t3.read_case_set(args.cases) if c.is_crossing_case]
    reasoner = t3.load_reasoner(args.reasoning_run)
    records = collect(cases, reasoner, args.k)
    rows = [  # cases the pipeline refuses (a point outside the image) count as failures, as in Table III
        ("gat_transitions", sum(r["ok"][0] for r in records), len(cases)),
        (f"gat_transitions, any of {args.k}", sum(any(r["ok"]) for r in records), len(cases)),
    ]
    for name, fn in (("labels (undirected)", case_scoring.oracle_scores), ("labels (directed)", directed_label_scores)):
        _, per = t3.run_cases(cases, t3.Variant(name, ["gat_transitions"], True, fn, None, reasoner))
        rows.append((name, sum(p["topological"] for p in per), len(per)))
    pipe = Pipeline(None, dict(reasoner.graph_cfg), None, planner="dijkstra")
    ok = none = n = 0
    for case in cases:
        inputs = load_inputs(case, ".", None)
        n += 1
        try:
            res = pipe.plan(
                inputs.image, case.source_rc[::-1], case.target_rc[::-1], mask=inputs.mask,
                spacing=inputs.spacing, route_fn=vessel_state_route(case, inputs),
            )  # fmt: skip
        except PlanningError as err:
            none += "vessel states" in str(err)
            continue
        except Exception:  # the pipeline refuses the case (a point outside the image): a failure, as in Table III
            continue
        ok += bool(
            case_scoring.topological(
                case, inputs, join_ends(res.route_pixels_rc, case.source_rc, case.target_rc, res.mask)
            )
        )
    rows.append((f"vessel states ({none} cases without such a route)", ok, n))
    print(f"{args.cases}: {len(cases)} crossing cases")
    for name, k, total in rows:
        print(f"  {name:50s} {k:4d} / {total} ({100 * k / max(total, 1):.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
