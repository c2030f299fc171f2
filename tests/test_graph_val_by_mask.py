"""tools/graph_val_by_mask.py: accuracy split by the kind of mask a graph was built on."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch
from torch_geometric.data import Data

_spec = importlib.util.spec_from_file_location(
    "graph_val_by_mask", Path(__file__).resolve().parents[1] / "tools" / "graph_val_by_mask.py"
)
tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tool)


class Echo(torch.nn.Module):
    """Returns the logits each graph carries, so that the expected accuracy is known."""

    def forward(self, batch):
        return {"transition_logit": batch.t_logit, "edge_logit": batch.e_logit}


def graph(name, t_logit, t_y, e_logit, e_y):
    f = lambda v: torch.tensor(v, dtype=torch.float)  # noqa: E731
    return Data(name=name, t_logit=f(t_logit), transition_y=f(t_y), e_logit=f(e_logit), edge_y=f(e_y), num_nodes=1)


def test_accuracy_is_split_by_mask_kind_and_ignores_unlabelled_items() -> None:
    graphs = [
        graph("phantom_1", [2.0, -1.0, 3.0], [1, 0, -1], [1.0], [1]),  # 2 / 2 transitions, 1 / 1 edges
        graph("phantom_2_predicted", [2.0, 1.0], [0, 1], [-1.0, 1.0], [1, 0]),  # 1 / 2, 0 / 2
        graph("phantom_3_predicted", [-2.0], [0], [-3.0], [0]),  # 1 / 1, 1 / 1
    ]
    r = tool.accuracy_by_mask(Echo(), graphs, batch_size=2)
    assert r["ground_truth"] == dict(transition_acc=1.0, transitions=2, edge_acc=1.0, edges=1)
    assert r["predicted"]["transitions"] == 3 and r["predicted"]["transition_acc"] == pytest.approx(2 / 3)
    assert r["predicted"]["edges"] == 3 and r["predicted"]["edge_acc"] == pytest.approx(1 / 3)


def test_a_bad_run_is_one_line(tmp_path: Path, capsys) -> None:
    assert tool.main(["--data-from", str(tmp_path / "missing"), "models/phantom_gat"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err
