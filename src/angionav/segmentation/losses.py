"""Hybrid soft-Dice + Focal-Tversky loss of the paper (eqs. dice_loss and focal_tversky).

The two pure functions take probabilities in [0, 1]; :class:`HybridLoss` takes network logits
(a tensor or a ``{"main", "aux"}`` dict) and applies the sigmoid itself.
All sums run over every pixel (and channel) of one sample; the per-sample losses are then
averaged over the batch.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = ["HybridLoss", "focal_tversky_loss", "soft_dice_loss"]


def _flatten(pred: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
    if pred.shape != target.shape:
        raise ValueError(f"pred and target shapes differ: {tuple(pred.shape)} vs {tuple(target.shape)}")
    return pred.reshape(pred.shape[0], -1), target.reshape(target.shape[0], -1).to(pred.dtype)


def soft_dice_loss(pred: Tensor, target: Tensor, eps: float = 1.0) -> Tensor:
    """Soft Dice loss with squared terms in the denominator.

    ``L = 1 - (2 sum_i p_i y_i + eps) / (sum_i p_i^2 + sum_i y_i^2 + eps)``, computed per sample over all
    pixels, then averaged over the batch.

    Args:
        pred: probabilities (B, ...) in [0, 1].
        target: ground truth (B, ...) in {0, 1} (same shape; any dtype).
        eps: smoothing added to numerator and denominator.

    Returns:
        Scalar tensor in [0, 1].
    """
    p, y = _flatten(pred, target)
    dice = (2 * (p * y).sum(1) + eps) / (p.pow(2).sum(1) + y.pow(2).sum(1) + eps)
    return (1 - dice).mean()


def focal_tversky_loss(
    pred: Tensor,
    target: Tensor,
    alpha: float = 0.7,
    beta: float = 0.3,
    gamma: float = 0.75,
    eps: float = 1.0,
) -> Tensor:
    """Focal Tversky loss as in the paper: ``(1 - (TP + eps) / (TP + alpha FP + beta FN + eps)) ** gamma``.

    ``TP = sum p y``, ``FP = sum p (1 - y)``, ``FN = sum (1 - p) y`` per sample over all pixels; note that
    the paper puts ``alpha`` on the false positives. The per-sample losses are averaged over the batch.
    The base is clamped at 1e-12 before the power so that a perfect prediction (base 0, where
    ``x ** 0.75`` has an infinite slope) gives a zero, not a NaN, gradient.

    Args:
        pred: probabilities (B, ...) in [0, 1].
        target: ground truth (B, ...) in {0, 1}.
        alpha, beta: weights of FP and FN.
        gamma: focal exponent.
        eps: smoothing.

    Returns:
        Scalar tensor in [0, 1].
    """
    p, y = _flatten(pred, target)
    tp = (p * y).sum(1)
    fp = (p * (1 - y)).sum(1)
    fn = ((1 - p) * y).sum(1)
    tversky = (tp + eps) / (tp + alpha * fp + beta * fn + eps)
    return (1 - tversky).clamp_min(1e-12).pow(gamma).mean()


class HybridLoss(nn.Module):
    """``w1 Dice(main) + w2 FT(main) + w3 Dice(aux) + w4 FT(aux)`` on sigmoid probabilities.

    ``forward(outputs, target)``: ``outputs`` is logits (B, 1, H, W) or ``{"main": ..., "aux": ...}``
    (same shape each), ``target`` a {0, 1} mask of that shape. Returns a dict with ``"loss"`` (the
    weighted total) and the unweighted terms ``"dice_main"``, ``"ft_main"`` and, when there is an
    auxiliary output, ``"dice_aux"``, ``"ft_aux"``. Without an aux output the total is
    ``w1 Dice + w2 FT``. Dice-only training (the paper's ablation) is ``w2 = w4 = 0``.
    """

    def __init__(
        self,
        w1: float = 1.0,
        w2: float = 0.5,
        w3: float = 1.0,
        w4: float = 0.5,
        alpha: float = 0.7,
        beta: float = 0.3,
        gamma: float = 0.75,
        eps: float = 1.0,
    ) -> None:
        super().__init__()
        if min(w1, w2, w3, w4) < 0:
            raise ValueError(f"loss weights must be nonnegative, got {(w1, w2, w3, w4)}")
        self.w1, self.w2, self.w3, self.w4 = w1, w2, w3, w4
        self.alpha, self.beta, self.gamma, self.eps = alpha, beta, gamma, eps

    def _terms(self, logits: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
        prob = torch.sigmoid(logits)
        dice = soft_dice_loss(prob, target, eps=self.eps)
        ft = focal_tversky_loss(prob, target, self.alpha, self.beta, self.gamma, self.eps)
        return dice, ft

    def forward(self, outputs: Tensor | dict[str, Tensor], target: Tensor) -> dict[str, Tensor]:
        main = outputs["main"] if isinstance(outputs, dict) else outputs
        dice_main, ft_main = self._terms(main, target)
        terms = {"dice_main": dice_main, "ft_main": ft_main}
        total = self.w1 * dice_main + self.w2 * ft_main
        if isinstance(outputs, dict) and outputs.get("aux") is not None:
            dice_aux, ft_aux = self._terms(outputs["aux"], target)
            terms.update(dice_aux=dice_aux, ft_aux=ft_aux)
            total = total + self.w3 * dice_aux + self.w4 * ft_aux
        return {"loss": total, **terms}
