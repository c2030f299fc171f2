"""Lightning module that trains a graph reasoner on labelled vessel graphs.

Loss = ``edge_weight`` * BCE(edge_logit, edge_y) + ``transition_weight`` * BCE(transition_logit, transition_y)
+ ``node_type_weight`` * CE(node_type_logit, node_y). Labels below 0 are ignored (unknown).
Logged: ``{train,val}/loss`` and the three parts, ``val/edge_auroc`` (NaN while the validation edges hold a
single class), ``val/transition_acc``, ``val/node_type_acc``.
"""

from __future__ import annotations

from collections.abc import Callable

import lightning as L
import torch
import torch.nn.functional as F
from torchmetrics.classification import BinaryAccuracy, BinaryAUROC, MulticlassAccuracy

from angionav.optim import configure_optimizers


def _bce(logit: torch.Tensor, target: torch.Tensor | None) -> torch.Tensor:
    """Mean BCE over labelled entries (target >= 0); 0 when there are none."""
    if target is None or logit.numel() == 0:
        return logit.new_zeros(())
    keep = target >= 0
    if not keep.any():
        return logit.new_zeros(())
    return F.binary_cross_entropy_with_logits(logit[keep], target[keep].float())


class GraphReasoningModule(L.LightningModule):
    """Trains ``net`` (a GATReasoner) on batches of labelled graph Data.

    Args:
        net: the reasoner. optimizer: partial optimizer (``params -> Optimizer``). scheduler: partial scheduler
            (``(optimizer, total_steps) -> scheduler``, stepped per step) or None. edge_weight, transition_weight, node_type_weight: loss weights (>= 0).
        num_node_types: classes of the node-type head (for the accuracy metric).
    """

    def __init__(
        self,
        net: torch.nn.Module,
        optimizer: Callable,
        scheduler: Callable | None = None,
        edge_weight: float = 1.0,
        transition_weight: float = 1.0,
        node_type_weight: float = 0.5,
        num_node_types: int = 4,
    ) -> None:
        super().__init__()
        self.save_hyperparameters(ignore=["net", "optimizer", "scheduler"])  # checkpoints stay weights-only loadable
        self.net = net
        self.optimizer_factory, self.scheduler_factory = optimizer, scheduler
        self.weights = dict(edge=edge_weight, transition=transition_weight, node_type=node_type_weight)
        self.val_edge_auroc = BinaryAUROC()
        self._edge_classes: set[int] = set()  # AUROC is undefined until both classes were seen
        self.val_transition_acc = BinaryAccuracy()
        self.val_node_type_acc = MulticlassAccuracy(num_classes=num_node_types, average="micro", ignore_index=-1)

    def forward(self, data) -> dict[str, torch.Tensor]:
        return self.net(data)

    def losses(self, out: dict[str, torch.Tensor], data) -> dict[str, torch.Tensor]:
        """The three loss terms and their weighted sum (``loss``)."""
        parts = {
            "edge": _bce(out["edge_logit"], getattr(data, "edge_y", None)),
            "transition": _bce(out["transition_logit"], getattr(data, "transition_y", None)),
        }
        node_y = getattr(data, "node_y", None)
        if node_y is not None and (node_y >= 0).any():
            parts["node_type"] = F.cross_entropy(out["node_type_logit"], node_y.long(), ignore_index=-1)
        else:
            parts["node_type"] = out["node_type_logit"].new_zeros(())
        parts["loss"] = sum(self.weights[k] * parts[k] for k in ("edge", "transition", "node_type"))
        return parts

    def _step(self, data, stage: str) -> torch.Tensor:
        out = self.net(data)
        parts = self.losses(out, data)
        size = int(data.num_graphs) if hasattr(data, "num_graphs") else 1
        for k, v in parts.items():
            self.log(
                f"{stage}/{k}" if k == "loss" else f"{stage}/{k}_loss",
                v,
                batch_size=size,
                prog_bar=(k == "loss"),
                on_epoch=True,
                on_step=False,
            )
        if stage == "val":
            self._update_metrics(out, data, size)
        return parts["loss"]

    def _update_metrics(self, out, data, size: int) -> None:
        ey, ty, ny = (getattr(data, k, None) for k in ("edge_y", "transition_y", "node_y"))
        if ey is not None and (ey >= 0).any():
            keep = ey >= 0
            self.val_edge_auroc.update(torch.sigmoid(out["edge_logit"][keep]), ey[keep].long())
            self._edge_classes |= set(ey[keep].long().unique().tolist())
        if ty is not None and ty.numel() and (ty >= 0).any():
            keep = ty >= 0
            self.val_transition_acc.update(torch.sigmoid(out["transition_logit"][keep]), ty[keep].long())
            self.log("val/transition_acc", self.val_transition_acc, batch_size=size, on_epoch=True, on_step=False)
        if ny is not None and (ny >= 0).any():
            self.val_node_type_acc.update(out["node_type_logit"], ny.long())
            self.log("val/node_type_acc", self.val_node_type_acc, batch_size=size, on_epoch=True, on_step=False)

    def on_validation_epoch_end(self) -> None:
        # Ground-truth-mask graphs often have no invalid edge at all: then AUROC is undefined, and NaN says so.
        auroc = self.val_edge_auroc.compute() if self._edge_classes >= {0, 1} else torch.tensor(float("nan"))
        self.log("val/edge_auroc", auroc)
        self.val_edge_auroc.reset()
        self._edge_classes = set()

    def training_step(self, batch, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch, batch_idx: int) -> None:
        self._step(batch, "val")

    def configure_optimizers(self) -> dict:
        return configure_optimizers(self, self.optimizer_factory, self.scheduler_factory)
