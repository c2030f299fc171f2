"""Junction measures of transition scorers: whole-cluster configuration accuracy and crossing precision / recall.

Table III judges routes; this table judges what a scorer says at each junction, on the graphs the planners see (the
ground-truth mask of every image of a phantom case file, built by the same ``Pipeline``). Every junction group
(``graph.groups``: a junction node, or junctions joined by short bridges) is judged once per image, with its kind
from the phantom's 3D truth (``case_scoring.cluster_kinds``: X-type crossing, side-by-side crossing, bifurcation, other)
and the truth of each pair of its arms (``graph.labels.label_phantom``: 1 when one vessel runs from one arm into the
other):

* **configuration**: every pair of the group's arms is predicted continue / switch (p >= 0.5) as the truth says
  (as ``route_metrics.configuration_accuracy`` counts it, here kept per group for the per-group CSV; a test checks
  that the two agree); **pairs**: the share of single pairs predicted right.
* **crossing call**: whether the scorer calls the group an apparent crossing; crossing precision and recall count
  the groups whose truth kind is a crossing (X-type or side-by-side: positive) or a bifurcation (negative); "other"
  groups (tubes that touch in 3D, a vessel's kink, spurious junctions) are left out of them. (A call read off the
  continuations does not work: a crossing that a long bridge splits into two groups looks, from each of them, like a
  vessel and a branch, and the truth labels themselves would score 25 % there.)

Rows: the truth (sanity: 100 %); chance (each pair's p uniform in [0, 1], each group called a crossing with
probability 1/2, seeded by the image); a trivial baseline (every pair continues, every group is called a crossing);
the geometric rules of the heuristic planner (``planning.heuristic.JunctionRules``: at a rule-3 crossing its
straight pairing, elsewhere every pair whose turn is under 90 deg continues; its crossing call is rule 3); the GAT
(its continuation scores ``GraphScores.transition_prob``; its crossing call the node-type head, the mean "apparent
crossing" probability of the group's nodes >= 0.5); and, crossing calls only, the clusters of the ``crossing_aware``
planner (``graph.crossings.crossing_clusters`` with the planner's settings, which join the halves of a crossing
across a bridge of up to 80 px: a group is called a crossing when the cluster holding its nodes is one).

    python evaluate.py table=junctions    # -> experiments/results/junctions.csv / .tex (+ _config.yaml)
"""

from __future__ import annotations

import logging

import numpy as np

KINDS = ("crossing-x", "crossing-side", "bifurcation", "other")
SCORERS = ("truth", "chance", "trivial", "heuristic", "gat", "crossing_aware")
CONFIGURED = ("truth", "chance", "trivial", "heuristic", "gat")
"""The scorers that predict every pair (the crossing-aware clusters make crossing calls only)."""
LABELS = {
    "truth": "Truth (sanity: 100 %)",
    "chance": "Chance (p uniform; crossing call a coin)",
    "trivial": "Every pair continues; every junction a crossing (trivial)",
    "heuristic": "Geometric rules (heuristic planner; crossing: rule 3)",
    "gat": "GAT (continuation scores; crossing: node-type head)",
    "crossing_aware": "Crossing-aware clusters (crossing_aware planner; crossing calls only)",
}
STRAIGHT_DEG = 90.0
"""Outside rule-3 crossings the geometric rules let a pair continue when its turn is under this."""


def heuristic_probabilities(graph, transitions: np.ndarray) -> tuple[np.ndarray, dict[int, bool]]:
    """The geometric rules' continue (1) / switch (0) per transition row, and their crossing call per group."""
    from angionav.planning.heuristic import JunctionRules

    rules = JunctionRules(graph, graph.groups)
    straight = np.deg2rad(STRAIGHT_DEG)
    prob = np.zeros(len(transitions))
    calls: dict[int, bool] = {}
    for t, (g, a, b) in enumerate(np.asarray(transitions).tolist()):
        partner = rules.crossing_partner(g)
        calls[g] = partner is not None
        prob[t] = float(partner.get(a) == b) if partner is not None else float(rules.turns(g)[(a, b)] < straight)
    return prob, calls


def _crossing_aware_calls(graph) -> list[bool]:
    """Per group of ``graph``: whether the crossing-aware cluster that holds its nodes is a crossing."""
    from angionav.planning.planners import CROSSING_CLUSTERS, crossing_routing

    _, cc = crossing_routing(graph, **CROSSING_CLUSTERS)
    cluster_of = {n: c for c, grp in enumerate(cc.groups) for n in grp.nodes}
    return [cc.is_crossing(cluster_of.get(grp.nodes[0], -1)) for grp in graph.groups]


def graph_junctions(graph, sample, scores, tags=None, seed: int = 0) -> list[dict]:
    """Per junction group of ``graph`` (of a phantom ``sample``): its kind and, per scorer, whether its
    configuration is right (``<scorer>_config``), its pairs right / in all (``<scorer>_pairs_ok`` / ``pairs``) and
    whether it calls the group a crossing (``<scorer>_crossing``)."""
    from angionav.evaluation.case_scoring import cluster_kinds
    from angionav.graph.labels import CROSSING_TYPE, label_phantom

    lab = label_phantom(graph, sample)
    trans = np.asarray(lab.transitions, np.int64).reshape(-1, 3)
    truth = np.asarray(lab.transition_label) > 0
    kinds = cluster_kinds(graph, sample, tags)
    rng = np.random.default_rng(seed)
    heur, heur_calls = heuristic_probabilities(graph, trans)
    aware = _crossing_aware_calls(graph)
    prob = {
        "truth": truth.astype(float),
        "chance": rng.uniform(size=len(trans)),
        "trivial": np.ones(len(trans)),
        "heuristic": heur,
        "gat": np.array([scores.transition_prob.get((g, a, b), 0.5) for g, a, b in trans.tolist()]),
    }
    out = []
    for g, grp in enumerate(graph.groups):
        rows = np.flatnonzero(trans[:, 0] == g)
        if not len(rows):
            continue
        arms = {int(a) for a in trans[rows, 1:].ravel()}
        rec = dict(group=g, kind=kinds.get(g, "other"), arms=len(arms), pairs=len(rows))
        for name, p in prob.items():  # the CONFIGURED scorers
            right = (p[rows] >= 0.5) == truth[rows]
            rec[f"{name}_config"] = bool(right.all())
            rec[f"{name}_pairs_ok"] = int(right.sum())
        node_p = scores.crossing_probability(list(grp.nodes))
        rec.update(
            truth_crossing=bool(lab.node_type[grp.nodes[0]] == CROSSING_TYPE),
            chance_crossing=bool(rng.uniform() < 0.5),
            trivial_crossing=True,
            heuristic_crossing=heur_calls[g],
            gat_crossing=bool(node_p is not None and node_p >= 0.5),
            crossing_aware_crossing=aware[g],
        )
        out.append(rec)
    return out


def summarise(records: list[dict]) -> list[dict]:
    """One row per scorer: configuration accuracy per kind and over all groups, pair accuracy, crossing precision
    and recall (each k / n with its Wilson interval, as Table III's cells)."""
    from angionav.evaluation.tables import put_rate

    rows = []
    for name in SCORERS:
        row = dict(method=LABELS[name], scorer=name)
        configured = name in CONFIGURED
        for kind in (*KINDS, "all"):
            mine = [r for r in records if kind in ("all", r["kind"])] if configured else []
            put_rate(row, f"config_{kind}", sum(r[f"{name}_config"] for r in mine), len(mine))
        mine = records if configured else []
        put_rate(row, "pairs", sum(r[f"{name}_pairs_ok"] for r in mine), sum(r["pairs"] for r in mine))
        judged = [r for r in records if r["kind"] != "other"]
        called = [r for r in judged if r[f"{name}_crossing"]]
        actual = [r for r in judged if r["kind"].startswith("crossing")]
        put_rate(row, "crossing_precision", sum(r["kind"].startswith("crossing") for r in called), len(called))
        put_rate(row, "crossing_recall", sum(r[f"{name}_crossing"] for r in actual), len(actual))
        rows.append(row)
    return rows


def evaluate_junctions(
    cases: str = "experiments/cases/phantom_crossings_test.jsonl",
    reasoning_run: str = "models/phantom_gat",
    max_images: int | None = None,
    graph: dict | None = None,
    skipped: list[str] | None = None,
) -> tuple[list[dict], list[dict]]:
    """(summary rows, per-group records) over the images of the phantom case file ``cases`` (or
    ``phantom-seeds:FIRST:COUNT``), each graph built from the image's ground-truth mask by the same ``Pipeline`` as
    Table III and scored by the reasoning model once.

    ``skipped``: as ``table3.evaluate_table3``'s: None refuses a bad case line or an image that cannot be loaded;
    a list leaves them out with one line each and runs the rest."""
    from angionav.errors import AngionavError
    from angionav.evaluation.case_scoring import phantom_sample
    from angionav.evaluation.table3 import PlanningRequestError, load_reasoner, read_case_set
    from angionav.pipeline import Pipeline
    from angionav.planning import PlanningError
    from angionav.planning.cases import load_inputs
    from angionav.planning.scores import score_graph

    reasoner = load_reasoner(reasoning_run, choosers=False)
    graph_cfg = {**dict(reasoner.graph_cfg), **{k: v for k, v in dict(graph or {}).items() if v is not None}}
    pipe = Pipeline(None, graph_cfg, reasoner, planner="gat_transitions")  # as Table III's (null: the run's value)
    by_image: dict[str, list] = {}
    for case in read_case_set(cases, skipped):
        if not case.image.startswith("phantom:"):
            raise PlanningRequestError(f"junction measures need phantom cases (3D truth); {case.id} is not one")
        by_image.setdefault(case.image, []).append(case)
    images = list(by_image)[: max_images if max_images is not None else None]
    records: list[dict] = []
    for i, image in enumerate(images):
        if i and i % 20 == 0:
            logging.getLogger(__name__).info("junctions: %d / %d images", i, len(images))
        case = by_image[image][0]
        try:
            inputs = load_inputs(case, ".", None)
        except (AngionavError, OSError, ValueError) as err:
            from angionav.errors import one_line

            if skipped is None:
                raise PlanningRequestError(f"case {case.id}: {one_line(err)}") from None
            skipped.append(f"image {image} (case {case.id}): {one_line(err)}")
            continue
        found: dict = {}

        def scores_of(g, image_=inputs.image, found=found):
            found["graph"] = g
            found["scores"] = score_graph(reasoner.net, g, reasoner.graph_data(g, image_))
            return found["scores"]

        try:  # the graph the planners see: the pipeline's, captured when it scores it
            pipe.plan(inputs.image, case.source_rc[::-1], case.target_rc[::-1], mask=inputs.mask,
                      spacing=inputs.spacing, scores_fn=scores_of)  # fmt: skip
        except (PlanningError, AngionavError):
            pass  # the graph was built and scored all the same (a refused query does not change it)
        if "graph" not in found:
            continue
        seed = int(image.split(":", 1)[1])
        for rec in graph_junctions(
            found["graph"], phantom_sample(case), found["scores"], case.meta.get("crossing_tags"), seed
        ):
            records.append(dict(image=image, **rec))
    return summarise(records), records


def write_junctions(rows: list[dict], name: str = "junctions", out_dir="experiments/results"):
    """The summary rows as CSV and LaTeX (``tables.write_rate_table``)."""
    from angionav.evaluation.tables import write_rate_table

    metrics = (*(f"config_{k}" for k in (*KINDS, "all")), "pairs", "crossing_precision", "crossing_recall")
    headers = {
        "method": "Scorer",
        "config_crossing-x": "Configuration, X-type crossings",
        "config_crossing-side": "Configuration, side-by-side crossings",
        "config_bifurcation": "Configuration, bifurcations",
        "config_other": "Configuration, other junctions",
        "config_all": "Configuration, all junctions",
        "pairs": "Arm pairs right",
        "crossing_precision": "Crossing precision",
        "crossing_recall": "Crossing recall",
    }
    return write_rate_table(rows, name, out_dir, metrics=metrics, keys=("method",), headers=headers)


__all__ = ["evaluate_junctions", "graph_junctions", "summarise", "write_junctions"]
