"""Lightning module that trains any segmentation network of ``conf/model`` with the hybrid loss."""

from __future__ import annotations

from collections.abc import Callable

import lightning as L
import torch
from torch import nn
from torchmetrics import MetricCollection
from torchmetrics.classification import BinaryF1Score, BinaryPrecision, BinaryRecall

from angionav.optim import configure_optimizers


def main_logits(outputs: torch.Tensor | dict[str, torch.Tensor]) -> torch.Tensor:
    """The main prediction of a network that may also return an auxiliary one."""
    return outputs["main"] if isinstance(outputs, dict) else outputs


class SegmentationModule(L.LightningModule):
    """Trains ``net`` (logits or ``{"main", "aux"}``) with ``loss`` (a HybridLoss).

    Validation logs ``val/dice``, ``val/precision`` and ``val/recall``: global (micro) scores over every pixel of
    the split, of ``sigmoid(main) >= threshold`` against the mask, i.e. Dice = 2TP / (2TP + FP + FN).
    """

    def __init__(
        self,
        net: nn.Module,
        loss: nn.Module,
        optimizer: Callable,
        scheduler: Callable | None = None,
        threshold: float = 0.5,
    ) -> None:
        super().__init__()
        self.net, self.loss = net, loss
        self.optimizer_factory, self.scheduler_factory = optimizer, scheduler
        self.threshold = threshold
        metrics = MetricCollection(
            {
                "dice": BinaryF1Score(threshold=threshold),
                "precision": BinaryPrecision(threshold=threshold),
                "recall": BinaryRecall(threshold=threshold),
            }
        )
        self.val_metrics = metrics.clone(prefix="val/")
        self.test_metrics = metrics.clone(prefix="test/")

    def forward(self, images: torch.Tensor) -> torch.Tensor | dict[str, torch.Tensor]:
        return self.net(images)

    @torch.no_grad()
    def predict_probs(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 1, H, W) images in [0, 1] -> (B, 1, H, W) vessel probabilities."""
        return torch.sigmoid(main_logits(self.net(images)))

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        terms = self.loss(self.net(batch["image"]), batch["mask"])
        self.log_dict(
            {f"train/{k}": v for k, v in terms.items()},
            on_step=True,
            on_epoch=True,
            batch_size=len(batch["image"]),
            prog_bar=False,
        )
        self.log("train/loss_step", terms["loss"], prog_bar=True, on_step=True, on_epoch=False)
        return terms["loss"]

    def _evaluate(self, batch: dict, metrics: MetricCollection, prefix: str) -> None:
        outputs = self.net(batch["image"])
        terms = self.loss(outputs, batch["mask"])
        probs = torch.sigmoid(main_logits(outputs))
        metrics.update(probs.flatten(), batch["mask"].flatten().long())
        self.log(f"{prefix}/loss", terms["loss"], on_epoch=True, batch_size=len(batch["image"]), sync_dist=True)

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._evaluate(batch, self.val_metrics, "val")

    def on_validation_epoch_end(self) -> None:
        self.log_dict(self.val_metrics.compute(), prog_bar=True, sync_dist=True)
        self.val_metrics.reset()

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._evaluate(batch, self.test_metrics, "test")

    def on_test_epoch_end(self) -> None:
        self.log_dict(self.test_metrics.compute())
        self.test_metrics.reset()

    def configure_optimizers(self) -> dict:
        return configure_optimizers(self, self.optimizer_factory, self.scheduler_factory)
