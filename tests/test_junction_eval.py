"""The junction table (``evaluate.py table=junctions``): configuration accuracy and crossing precision / recall of
the transition scorers, with sanity rows that separate (truth 100 %, trivial calls at the base rate)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from planning_graphs import crossing_graph

from angionav.evaluation.junction_eval import (
    CONFIGURED,
    SCORERS,
    graph_junctions,
    heuristic_probabilities,
    summarise,
)
from angionav.graph.build import transition_pairs

REPO = Path(__file__).resolve().parents[1]
CASES = REPO / "experiments" / "cases" / "phantom_crossings_test.jsonl"


def test_geometric_rules_pair_the_straight_arms_of_a_crossing():
    from angionav.planning.routing_graph import effective_groups

    graph = crossing_graph()
    graph.groups = effective_groups(graph)
    trans = transition_pairs(graph)
    prob, calls = heuristic_probabilities(graph, trans)
    cross = next(g for g, grp in enumerate(graph.groups) if len(grp.external_edges) == 4)
    assert calls[cross] and not all(calls.values())  # the degree-4 node is a crossing, the bifurcation is not
    rows = np.flatnonzero(trans[:, 0] == cross)
    assert prob[rows].sum() == 2  # two straight-on pairs continue, the four turns do not
    continuing = {tuple(trans[t, 1:]) for t in rows if prob[t] == 1}
    edges = graph.edges
    for a, b in continuing:  # each continuing pair joins one edge from the bifurcation with one beyond X
        assert len({*edges[a].tolist(), *edges[b].tolist()}) == 3


def _record(kind, truth_ok, cross_call, pairs=3, pairs_ok=3):
    rec = dict(kind=kind, pairs=pairs)
    for name in SCORERS:
        if name in CONFIGURED:
            rec[f"{name}_config"] = truth_ok if name != "truth" else True
            rec[f"{name}_pairs_ok"] = pairs_ok if name != "truth" else pairs
        rec[f"{name}_crossing"] = cross_call
    rec["truth_crossing"] = kind.startswith("crossing")
    return rec


def test_summary_counts_configurations_per_kind_and_leaves_other_groups_out_of_the_crossing_calls():
    records = [
        _record("crossing-x", True, True),
        _record("crossing-side", False, False, pairs_ok=1),
        _record("bifurcation", True, True),
        _record("other", False, True),
    ]
    rows = {r["scorer"]: r for r in summarise(records)}
    truth, gat = rows["truth"], rows["gat"]
    assert truth["config_all_successes"] == 4 and truth["crossing_precision_rate"] == 1.0
    assert truth["crossing_recall_rate"] == 1.0
    assert (gat["config_crossing-x_successes"], gat["config_crossing-x_n"]) == (1, 1)
    assert (gat["config_all_successes"], gat["config_all_n"]) == (2, 4)
    assert (gat["pairs_successes"], gat["pairs_n"]) == (3 + 1 + 3 + 0 * 0 + 3, 12)
    # called: crossing-x (right) and bifurcation (wrong); "other" is not judged
    assert (gat["crossing_precision_successes"], gat["crossing_precision_n"]) == (1, 2)
    assert (gat["crossing_recall_successes"], gat["crossing_recall_n"]) == (1, 2)
    aware = rows["crossing_aware"]  # crossing calls only: no configuration cells
    assert aware["config_all_n"] == 0 and aware["pairs_n"] == 0 and aware["crossing_recall_n"] == 2


@pytest.mark.skipif(not CASES.exists(), reason="the held-out phantom case file is not in this checkout")
def test_junction_table_on_two_held_out_images_separates_its_sanity_rows(tmp_path):
    import pandas as pd
    from hydra import compose, initialize_config_dir

    from angionav.evaluation import entry

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "evaluate", overrides=["table=junctions", "junctions.max_images=2", f"out_dir={tmp_path / 'results'}"]
        )
    entry.run(cfg)
    table = pd.read_csv(tmp_path / "results" / "junctions.csv").set_index("scorer")
    groups = pd.read_csv(tmp_path / "results" / "junctions_groups.csv")
    assert list(table.index) == list(SCORERS) and groups["image"].nunique() == 2
    n = len(groups)
    assert table.loc["truth", "config_all_successes"] == n == table.loc["gat", "config_all_n"]
    assert table.loc["truth", "pairs_rate"] == 1.0
    crossings = groups["kind"].str.startswith("crossing").sum()
    judged = (groups["kind"] != "other").sum()
    assert table.loc["trivial", "crossing_recall_successes"] == crossings  # every group called a crossing
    assert table.loc["trivial", "crossing_precision_n"] == judged
    assert table.loc["truth", "crossing_precision_rate"] == table.loc["truth", "crossing_recall_rate"] == 1.0
    assert (tmp_path / "results" / "junctions.tex").exists()
    assert "command: python evaluate.py table=junctions" in (tmp_path / "results" / "junctions_config.yaml").read_text()


def test_junction_table_refuses_cases_without_a_phantom_truth(tmp_path, capsys):
    from hydra import compose, initialize_config_dir

    from angionav.evaluation import entry

    path = tmp_path / "cases.jsonl"
    path.write_text('{"id": "a", "image": "img.png", "source": [1, 1], "target": [5, 5]}\n')
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("evaluate", overrides=["table=junctions", f"junctions.cases={path}", f"out_dir={tmp_path}"])
    with pytest.raises(SystemExit):
        entry.main(cfg)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "phantom" in err[0]
    path.write_text('{"id": "a", "image": "img.png"}\n')  # a malformed case file is one line too
    with pytest.raises(SystemExit):
        entry.main(cfg)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing required key 'source'" in err[0]


@pytest.mark.skipif(not CASES.exists(), reason="the held-out phantom case file is not in this checkout")
def test_per_group_configurations_agree_with_configuration_accuracy():
    """On a held-out phantom graph with noisy continuation scores (the truth with a fifth of the pairs flipped), the
    per-group records give, kind by kind, the counts of ``route_metrics.configuration_accuracy`` (an independent
    count over the transition rows)."""
    from angionav.evaluation.case_scoring import cluster_kinds, phantom_sample
    from angionav.evaluation.route_metrics import configuration_accuracy
    from angionav.graph import build_vessel_graph
    from angionav.graph.labels import label_phantom
    from angionav.planning.cases import load_inputs, read_cases
    from angionav.planning.scores import GraphScores

    case = read_cases(CASES)[0]
    inputs = load_inputs(case, CASES.parent, None)
    graph = build_vessel_graph(inputs.mask, inputs.spacing, image=inputs.image)
    sample, tags = phantom_sample(case), case.meta.get("crossing_tags")
    lab = label_phantom(graph, sample)
    rng = np.random.default_rng(0)
    truth = np.asarray(lab.transition_label, float)
    p = np.where(rng.uniform(size=len(truth)) < 0.2, 1.0 - truth, truth)
    trans = {(int(g), int(a), int(b)): float(q) for (g, a, b), q in zip(lab.transitions, p)}
    scores = GraphScores(np.ones(graph.num_edges), transition_prob=trans)
    records = graph_junctions(graph, sample, scores, tags)
    want = configuration_accuracy(lab.transitions, p, lab.transition_label, cluster_kinds(graph, sample, tags))
    assert sum(r["pairs"] for r in records) == len(lab.transitions) and len(records) > 3
    for kind, (ok, n) in want.items():
        mine = [r for r in records if kind in ("all", r["kind"])]
        assert (sum(r["gat_config"] for r in mine), len(mine)) == (ok, n), kind
    assert 0 < want["all"][0] < want["all"][1]  # noisy scores get some groups right, not all


@pytest.mark.skipif(not CASES.exists(), reason="the held-out phantom case file is not in this checkout")
def test_junctions_leave_out_a_bad_case_line_and_measure_the_rest(tmp_path):
    from angionav.evaluation.junction_eval import evaluate_junctions

    path = tmp_path / "cases.jsonl"
    path.write_text(CASES.read_text().splitlines()[0] + "\nnot json\n")
    skipped: list[str] = []
    rows, records = evaluate_junctions(str(path), str(REPO / "models" / "phantom_gat"), skipped=skipped)
    assert skipped == ["cases.jsonl line 2: not valid JSON (Expecting value)"]
    assert records and {r["image"] for r in records} == {"phantom:200002"}
    with pytest.raises(ValueError, match="cases.jsonl:2: not valid JSON"):  # without a list: refused, one line
        evaluate_junctions(str(path), str(REPO / "models" / "phantom_gat"))
