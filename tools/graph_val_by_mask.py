"""Reasoning runs' validation accuracy on each kind of graph: ground-truth-mask and predicted-mask phantom graphs.

A graph run's ``val/transition_acc`` pools every validation graph; with ``data.predicted_masks`` that mixes the two
kinds of graph. This scores each run on the validation graphs of one data config (its cache is built on first use,
as ``train.py`` builds it) and reports, per kind of graph, the share of labelled continuations (transitions) and of
labelled edges whose probability falls on the right side of 0.5.

    python tools/graph_val_by_mask.py --data-from RUN models/phantom_gat RUN
"""

from __future__ import annotations

import argparse
import sys

import torch
from torch_geometric.loader import DataLoader


def accuracy_by_mask(module: torch.nn.Module, graphs: list, batch_size: int = 8) -> dict[str, dict[str, float]]:
    """{kind: {transition_acc, transitions, edge_acc, edges}} over ``graphs``; kind is ``predicted`` for graphs
    named ``*_predicted`` (``graph.dataset``), else ``ground_truth``."""
    counts: dict[str, list[int]] = {}
    with torch.no_grad():
        for kind in ("ground_truth", "predicted"):
            subset = [g for g in graphs if str(g.name).endswith("_predicted") == (kind == "predicted")]
            if not subset:
                continue
            c = counts.setdefault(kind, [0, 0, 0, 0])
            for batch in DataLoader(subset, batch_size=batch_size):
                out = module(batch)
                for i, (logit, y) in enumerate(
                    ((out["transition_logit"], batch.transition_y), (out["edge_logit"], batch.edge_y))
                ):
                    keep = y >= 0
                    c[2 * i] += int(((logit[keep] > 0).long() == y[keep].long()).sum())
                    c[2 * i + 1] += int(keep.sum())
    return {
        k: dict(transition_acc=c[0] / max(c[1], 1), transitions=c[1], edge_acc=c[2] / max(c[3], 1), edges=c[3])
        for k, c in counts.items()
    }


def main(argv: list[str] | None = None) -> int:
    from hydra.utils import instantiate

    from angionav.runs import RunError, open_run

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="reasoning run folders or shipped model folders to score")
    parser.add_argument("--data-from", required=True, help="run whose saved data config gives the validation graphs")
    args = parser.parse_args(argv)
    try:
        data = instantiate(open_run(args.data_from, kind="reasoning").config.data)
        data.setup()
        graphs = data.datasets["val"]
        print(f"{len(graphs)} validation graphs of {args.data_from}")
        for path in args.runs:
            for kind, r in accuracy_by_mask(open_run(path, kind="reasoning").module(), graphs).items():
                print(
                    f"{path}  {kind:12s}  transitions {r['transition_acc']:.3f} of {r['transitions']}"
                    f"  edges {r['edge_acc']:.3f} of {r['edges']}"
                )
    except (RunError, OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
