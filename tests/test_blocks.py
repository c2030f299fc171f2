"""Attention / context blocks: shapes, 'only rescales', and SimAM against its closed-form energy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from angionav.segmentation.blocks import ASPP, CoordAttention, SimAM, SqueezeExcitation, crop_to, pad_to_multiple


def test_simam_hand_example() -> None:
    # one channel [[0, 0], [0, 4]]: mean 1, squared deviations (1, 1, 1, 9), variance 12 / (4 - 1) = 4
    x = torch.tensor([[[[0.0, 0.0], [0.0, 4.0]]]])
    lam = 1e-4
    out = SimAM(e_lambda=lam)(x)
    inv_e_peak = 9 / (4 * (4 + lam)) + 0.5
    expected = torch.tensor([[[[0.0, 0.0], [0.0, 4 / (1 + math.exp(-inv_e_peak))]]]])
    torch.testing.assert_close(out, expected)
    assert out[0, 0, 1, 1].item() == pytest.approx(2.97266, abs=1e-5)  # 4 * sigmoid(1.062498)


def test_simam_matches_minimal_energy_equation() -> None:
    """out = x * sigmoid(1 / e*), e* = 4 (s^2 + l) / ((t - mu)^2 + 2 s^2 + 2 l) (SimAM eq. 5), per channel."""
    torch.manual_seed(0)
    x = torch.randn(2, 3, 3, 4)
    lam = 0.05
    out = SimAM(e_lambda=lam)(x).numpy()
    xs = x.numpy().astype(np.float64)
    expected = np.empty_like(xs)
    for b in range(2):
        for c in range(3):
            chan = xs[b, c]
            mu = chan.mean()
            var = ((chan - mu) ** 2).sum() / (chan.size - 1)
            for i in range(3):
                for j in range(4):
                    t = chan[i, j]
                    e_min = 4 * (var + lam) / ((t - mu) ** 2 + 2 * var + 2 * lam)
                    expected[b, c, i, j] = t / (1 + np.exp(-1 / e_min))
    np.testing.assert_allclose(out, expected, rtol=1e-5, atol=1e-6)


def test_simam_and_coordatt_gradients() -> None:
    """The blocks compute in place on temporaries; their gradients must still be exact."""
    torch.manual_seed(0)
    x = torch.rand(1, 2, 3, 4, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(SimAM(e_lambda=0.1), (x,))
    coord = CoordAttention(2, reduction=1).double().eval()
    assert torch.autograd.gradcheck(coord, (x,))


def test_simam_rejects_single_pixel() -> None:
    with pytest.raises(ValueError, match="at least 2 pixels"):
        SimAM()(torch.ones(1, 2, 1, 1))


def _ratio(block: torch.nn.Module, x: torch.Tensor) -> torch.Tensor:
    block.eval()
    with torch.no_grad():
        out = block(x)
    assert out.shape == x.shape
    return out / x


def test_se_only_rescales_each_channel() -> None:
    torch.manual_seed(0)
    x = torch.rand(2, 16, 5, 7) + 0.5  # nonzero so out / x is the gate
    ratio = _ratio(SqueezeExcitation(16, reduction=4), x)
    assert (ratio > 0).all() and (ratio < 1).all()
    # one gate per (sample, channel): constant over H, W
    torch.testing.assert_close(ratio, ratio[..., :1, :1].expand_as(ratio))
    assert not torch.allclose(ratio[0, :, 0, 0], ratio[0, :1, 0, 0].expand(16))


def test_coordatt_gates_factor_into_row_times_column() -> None:
    torch.manual_seed(0)
    x = torch.rand(2, 8, 6, 5) + 0.5
    ratio = _ratio(CoordAttention(8, reduction=32), x)
    assert (ratio > 0).all() and (ratio < 1).all()
    # out / x = a_h[i] * a_w[j]: a rank-one map per channel, so r[i,j] r[k,l] = r[i,l] r[k,j]
    r = ratio.double()
    lhs = r[..., :, None, :, None] * r[..., None, :, None, :]
    rhs = r[..., :, None, None, :] * r[..., None, :, :, None]
    torch.testing.assert_close(lhs, rhs)
    assert not torch.allclose(r[0, 0], r[0, 0, :1, :1].expand(6, 5))  # not a constant gate


def test_coordatt_hidden_width_follows_authors_code() -> None:
    assert CoordAttention(64, reduction=32).squeeze[0].out_channels == 8  # max(8, 64 // 32)
    assert CoordAttention(1024, reduction=32).squeeze[0].out_channels == 32


def test_aspp_shapes_branches_and_batch_one_training() -> None:
    aspp = ASPP(8, 8, rates=(1, 2), branch_channels=2)
    # 1x1: 8*2 + BN 4; two 3x3: 2 * (8*2*9 + 4); pool: 8*2 + 2; project (4 branches * 2) -> 8: 8*8 + BN 16
    assert sum(p.numel() for p in aspp.parameters()) == 20 + 2 * 148 + 18 + 80
    assert [b[0].dilation for b in aspp.branches] == [(1, 1), (1, 1), (2, 2)]
    aspp.train()
    out = aspp(torch.randn(1, 8, 4, 4))  # batch 1 in train mode: the pooling branch has no BatchNorm
    assert out.shape == (1, 8, 4, 4)
    default = ASPP(1024, 1024)
    assert [b[0].dilation[0] for b in default.branches[1:]] == [6, 12, 18]
    assert default.project[0].in_channels == 5 * 256


def test_aspp_image_pooling_branch_sees_the_whole_image() -> None:
    torch.manual_seed(0)
    aspp = ASPP(2, 4, rates=(1,), branch_channels=4).eval()
    x = torch.rand(1, 2, 12, 12)
    y = x.clone()
    y[..., 11, 11] = 5.0  # a change far outside the 3x3 / 1x1 receptive field of pixel (0, 0)
    with torch.no_grad():
        assert not torch.allclose(aspp(x)[..., 0, 0], aspp(y)[..., 0, 0])


def test_pad_to_multiple_reflects_and_crops_back() -> None:
    x = torch.arange(5 * 3, dtype=torch.float32).reshape(1, 1, 5, 3)
    padded, size = pad_to_multiple(x, 4)
    assert padded.shape == (1, 1, 8, 4) and size == (5, 3)
    torch.testing.assert_close(padded[..., 5, :3], x[..., 3, :])  # reflect: row 5 mirrors row 3
    torch.testing.assert_close(crop_to(padded, size), x)
    with pytest.raises(ValueError, match="too small"):
        pad_to_multiple(torch.zeros(1, 1, 3, 3), 16)
