"""Learning-rate schedules shared by the segmentation and graph modules."""

from __future__ import annotations

import math

import torch


def warmup_cosine(
    optimizer: torch.optim.Optimizer, total_steps: int, warmup_fraction: float = 0.05, min_lr_ratio: float = 0.01
) -> torch.optim.lr_scheduler.LambdaLR:
    """Linear warm-up over ``warmup_fraction`` of ``total_steps``, then cosine annealing to
    ``min_lr_ratio`` x the base learning rate. Stepped once per optimiser step."""
    warmup = max(1, int(round(warmup_fraction * total_steps)))

    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        progress = min(1.0, (step - warmup) / max(1, total_steps - warmup))
        return min_lr_ratio + (1.0 - min_lr_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))

    return torch.optim.lr_scheduler.LambdaLR(optimizer, factor)


def configure_optimizers(module, optimizer_factory, scheduler_factory) -> dict:
    """Lightning ``configure_optimizers`` body: an optimiser from its partial and, if given, a per-step
    scheduler from a partial taking ``(optimizer, total_steps)``."""
    optimizer = optimizer_factory(params=module.parameters())
    if scheduler_factory is None:
        return {"optimizer": optimizer}
    total = int(module.trainer.estimated_stepping_batches)
    scheduler = scheduler_factory(optimizer, total_steps=max(1, total))
    return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
