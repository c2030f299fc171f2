"""Soft Dice, Focal Tversky and the hybrid loss against hand-computed values (paper eqs.)."""

from __future__ import annotations

import pytest
import torch

from angionav.segmentation.losses import HybridLoss, focal_tversky_loss, soft_dice_loss

# 2x2 example: p = [[0.9, 0.2], [0.6, 0.1]], y = [[1, 0], [1, 0]]
P = torch.tensor([[[[0.9, 0.2], [0.6, 0.1]]]])
Y = torch.tensor([[[[1.0, 0.0], [1.0, 0.0]]]])
# sum p y = 1.5, sum p^2 = 0.81 + 0.04 + 0.36 + 0.01 = 1.22, sum y^2 = 2
DICE_P = 1 - (2 * 1.5 + 1) / (1.22 + 2 + 1)  # = 0.22 / 4.22 = 0.052133
# TP = 1.5, FP = 0.2 + 0.1 = 0.3, FN = 0.1 + 0.4 = 0.5; TI = 2.5 / (1.5 + 0.21 + 0.15 + 1) = 2.5 / 2.86
FT_P = (0.36 / 2.86) ** 0.75  # = 0.211326

# 3x3 example: a vertical line, prediction shifted by one column
Q = torch.tensor([[[[0.0, 0.5, 1.0], [0.0, 0.5, 1.0], [0.0, 0.5, 1.0]]]])
Z = torch.tensor([[[[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]]])
# sum q z = 1.5, sum q^2 = 3 * (0.25 + 1) = 3.75, sum z^2 = 3
DICE_Q = 1 - (3 + 1) / (3.75 + 3 + 1)  # = 3.75 / 7.75 = 0.483871
# TP = 1.5, FP = 3, FN = 1.5; TI = 2.5 / (1.5 + 2.1 + 0.45 + 1) = 2.5 / 5.05
FT_Q = (2.55 / 5.05) ** 0.75  # = 0.599013


def test_soft_dice_hand_values() -> None:
    assert soft_dice_loss(P, Y).item() == pytest.approx(DICE_P, abs=1e-6)
    assert soft_dice_loss(P, Y).item() == pytest.approx(0.052133, abs=1e-6)
    assert soft_dice_loss(Q, Z).item() == pytest.approx(0.483871, abs=1e-6)
    # eps = 0 on a perfect binary prediction gives exactly 0; an all-wrong one gives 1
    assert soft_dice_loss(Z, Z, eps=0.0).item() == pytest.approx(0.0, abs=1e-7)
    assert soft_dice_loss(1 - Z, Z, eps=0.0).item() == pytest.approx(1.0, abs=1e-7)


def test_soft_dice_uses_squared_denominator() -> None:
    # p = 0.5 everywhere on a 1-pixel target: squared denominator 4 * 0.25 + 1 + eps, not 4 * 0.5 + 1 + eps
    p, y = torch.full((1, 1, 2, 2), 0.5), torch.tensor([[[[1.0, 0.0], [0.0, 0.0]]]])
    assert soft_dice_loss(p, y, eps=0.0).item() == pytest.approx(1 - 1.0 / 2.0)


def test_dice_is_per_sample_then_batch_mean() -> None:
    # sample A perfect -> 0; sample B predicts nothing for a 2-pixel target -> 1 - 1 / (0 + 2 + 1) = 2/3
    target = torch.tensor([[1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]]).reshape(2, 1, 2, 2)
    pred = torch.tensor([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]).reshape(2, 1, 2, 2)
    assert soft_dice_loss(pred, target).item() == pytest.approx((0 + 2 / 3) / 2)  # pooled would be 0.4


def test_focal_tversky_hand_values() -> None:
    assert focal_tversky_loss(P, Y).item() == pytest.approx(FT_P, abs=1e-6)
    assert focal_tversky_loss(P, Y).item() == pytest.approx(0.211326, abs=1e-6)
    assert focal_tversky_loss(Q, Z).item() == pytest.approx(0.599013, abs=1e-6)


def test_focal_tversky_puts_alpha_on_false_positives() -> None:
    # p = [1, 1], y = [1, 0], eps = 0, gamma = 1: TP = 1, FP = 1, FN = 0 -> 1 - 1 / (1 + alpha)
    p, y = torch.tensor([[1.0, 1.0]]), torch.tensor([[1.0, 0.0]])
    assert focal_tversky_loss(p, y, gamma=1.0, eps=0.0).item() == pytest.approx(0.7 / 1.7)
    # a pure false negative is weighted by beta: TP = 1, FN = 1 -> 1 - 1 / 1.3
    p2, y2 = torch.tensor([[1.0, 0.0]]), torch.tensor([[1.0, 1.0]])
    assert focal_tversky_loss(p2, y2, gamma=1.0, eps=0.0).item() == pytest.approx(0.3 / 1.3)


def test_focal_tversky_gradient_finite_at_perfect_prediction() -> None:
    p = Z.clone().requires_grad_(True)
    loss = focal_tversky_loss(p, Z)
    loss.backward()
    assert loss.item() == pytest.approx(0.0, abs=1e-8)
    assert torch.isfinite(p.grad).all()


def test_shape_mismatch_message() -> None:
    with pytest.raises(ValueError, match="shapes differ"):
        soft_dice_loss(torch.zeros(1, 1, 2, 2), torch.zeros(1, 1, 2, 3))


def test_hybrid_loss_weights_main_and_aux() -> None:
    # main: 0.8 on the line, 0.2 elsewhere. sum p y = 2.4, sum p^2 = 3 * (0.04 + 0.64 + 0.04) = 2.16
    main = torch.tensor([[[[0.2, 0.8, 0.2]] * 3]], dtype=torch.float64)
    dice_main = 1 - (4.8 + 1) / (2.16 + 3 + 1)  # 0.36 / 6.16
    ft_main = (1.02 / 4.42) ** 0.75  # TP = 2.4, FP = 1.2, FN = 0.6: 1 - 3.4 / (2.4 + 0.84 + 0.18 + 1)
    outputs = {"main": torch.logit(main), "aux": torch.logit(Q.double().clamp(1e-12, 1 - 1e-12))}
    out = HybridLoss()(outputs, Z)
    assert set(out) == {"loss", "dice_main", "ft_main", "dice_aux", "ft_aux"}
    assert out["dice_main"].item() == pytest.approx(dice_main, abs=1e-9)
    assert out["ft_main"].item() == pytest.approx(ft_main, abs=1e-9)
    assert out["dice_aux"].item() == pytest.approx(DICE_Q, abs=1e-9)
    assert out["ft_aux"].item() == pytest.approx(FT_Q, abs=1e-9)
    expected = 1.0 * dice_main + 0.5 * ft_main + 1.0 * DICE_Q + 0.5 * FT_Q
    assert out["loss"].item() == pytest.approx(expected, abs=1e-9)
    weighted = HybridLoss(w1=0.0, w2=0.0, w3=2.0, w4=0.0)(outputs, Z)
    assert weighted["loss"].item() == pytest.approx(2 * DICE_Q, abs=1e-9)


def test_hybrid_loss_on_tensor_has_no_aux_terms() -> None:
    out = HybridLoss(w1=2.0, w2=0.25)(torch.logit(P.double()), Y)
    assert set(out) == {"loss", "dice_main", "ft_main"}
    assert out["loss"].item() == pytest.approx(2.0 * DICE_P + 0.25 * FT_P, abs=1e-6)


def test_hybrid_loss_parameters_reach_focal_tversky() -> None:
    out = HybridLoss(w1=0.0, w2=1.0, alpha=0.3, beta=0.7, gamma=1.0, eps=0.0)(torch.logit(P.double()), Y)
    # TP = 1.5, FP = 0.3, FN = 0.5: 1 - 1.5 / (1.5 + 0.09 + 0.35)
    assert out["loss"].item() == pytest.approx(1 - 1.5 / 1.94, abs=1e-6)


def test_hybrid_loss_rejects_negative_weights() -> None:
    with pytest.raises(ValueError, match="nonnegative"):
        HybridLoss(w2=-0.5)
