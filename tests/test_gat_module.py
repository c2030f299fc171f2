"""Graph reasoning Lightning module: loss terms against hand-computed values, metrics, a fit step."""

from __future__ import annotations

import functools
import math

import lightning as L
import pytest
import torch
from test_gat import tiny_data
from torch_geometric.loader import DataLoader

from angionav.reasoning.gat import GATReasoner
from angionav.reasoning.module import GraphReasoningModule


def module(**kw):
    return GraphReasoningModule(
        GATReasoner(in_dim=7, hidden=8, heads=2), functools.partial(torch.optim.AdamW, lr=1e-2), **kw
    )


def test_losses_match_hand_computed_bce_and_ce():
    m = module(edge_weight=1.0, transition_weight=2.0, node_type_weight=0.5)
    data = tiny_data()
    out = {
        "edge_logit": torch.tensor([0.0, 2.0, -1.0, 1.0, 5.0]),  # last edge is unlabelled (-1)
        "transition_logit": torch.zeros(6),
        "node_type_logit": torch.zeros(6, 4),
    }
    parts = m.losses(out, data)
    # edge_y = [1, 1, 0, 1]: -log(sigmoid(0)), -log(sigmoid(2)), -log(1 - sigmoid(-1)), -log(sigmoid(1))
    sig = lambda z: 1 / (1 + math.exp(-z))  # noqa: E731
    edge = -(math.log(sig(0)) + math.log(sig(2)) + math.log(1 - sig(-1)) + math.log(sig(1))) / 4
    assert parts["edge"].item() == pytest.approx(edge, rel=1e-6)
    assert parts["transition"].item() == pytest.approx(math.log(2), rel=1e-6)
    assert parts["node_type"].item() == pytest.approx(math.log(4), rel=1e-6)
    assert parts["loss"].item() == pytest.approx(edge + 2 * math.log(2) + 0.5 * math.log(4), rel=1e-6)


def test_fit_logs_the_validation_metrics(tmp_path):
    loader = DataLoader([tiny_data(s) for s in range(4)], batch_size=2)
    trainer = L.Trainer(
        max_epochs=2,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        default_root_dir=tmp_path,
        accelerator="cpu",
    )
    m = module()
    trainer.fit(m, loader, loader)
    metrics = trainer.callback_metrics
    for key in ("val/edge_auroc", "val/transition_acc", "val/node_type_acc", "val/loss", "train/loss"):
        assert key in metrics and torch.isfinite(metrics[key])  # tiny_data has valid and invalid edges


def test_accuracy_of_a_perfect_reasoner_is_one():
    m = module()
    data = tiny_data()
    out = {
        "edge_logit": torch.tensor([9.0, 9.0, -9.0, 9.0, 0.0]),
        "transition_logit": (data.transition_y * 18 - 9),
        "node_type_logit": torch.nn.functional.one_hot(data.node_y, 4).float() * 9,
    }
    m.val_edge_auroc.update(torch.sigmoid(out["edge_logit"][:4]), data.edge_y[:4].long())
    m.val_transition_acc.update(torch.sigmoid(out["transition_logit"]), data.transition_y.long())
    m.val_node_type_acc.update(out["node_type_logit"], data.node_y)
    assert m.val_edge_auroc.compute() == 1.0
    assert m.val_transition_acc.compute() == 1.0 and m.val_node_type_acc.compute() == 1.0


def test_edge_auroc_is_nan_when_every_validation_edge_is_valid(tmp_path):
    data = [tiny_data(s) for s in range(2)]
    for d in data:
        d.edge_y = torch.tensor([1, 1, 1, 1, -1])
    loader = DataLoader(data, batch_size=2)
    trainer = L.Trainer(
        max_epochs=1,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        default_root_dir=tmp_path,
        accelerator="cpu",
    )
    trainer.fit(module(), loader, loader)
    assert torch.isnan(trainer.callback_metrics["val/edge_auroc"])
