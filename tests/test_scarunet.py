"""SCAR-UNet: structure, equality with the plain U-Net, return types, odd sizes, ablations."""

from __future__ import annotations

import pytest
import torch

from angionav.segmentation.blocks import ASPP
from angionav.segmentation.scarunet import SCARBlock, SCARUNet, binarize
from angionav.segmentation.unet import UNet

ALL_OFF = dict(use_coordatt=False, use_simam=False, use_se=False, use_aspp=False, aux=False)


def _n_params(model: torch.nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def test_all_off_equals_plain_unet() -> None:
    torch.manual_seed(0)
    scar = SCARUNet(base_width=4, depth=3, **ALL_OFF).eval()
    torch.manual_seed(0)
    unet = UNet(base_width=4, depth=3).eval()
    assert _n_params(scar) == _n_params(unet)
    x = torch.rand(2, 1, 32, 32)
    with torch.no_grad():
        torch.testing.assert_close(scar(x), unet(x), rtol=0, atol=0)


def test_unet_parameter_count_matches_hand_count() -> None:
    # base 2, depth 1: widths (2, 4)
    # down DoubleConv(1, 2): 1*2*9 + 4 + 2*2*9 + 4 = 62; bottom DoubleConv(2, 4): 72 + 8 + 144 + 8 = 232
    # up ConvTranspose(4, 2, 2x2): 4*2*4 + 2 = 34; up DoubleConv(4, 2): 72 + 4 + 36 + 4 = 116; head 2 + 1 = 3
    assert _n_params(UNet(base_width=2, depth=1)) == 62 + 232 + 34 + 116 + 3


def test_paper_scale_context_has_1024_channels() -> None:
    model = SCARUNet(base_width=64, depth=4)
    assert model.context_channels == 1024
    assert isinstance(model.aspp, ASPP) and model.aspp.project[0].out_channels == 1024
    assert model.head.in_channels == 64


def test_encode_returns_multiscale_features() -> None:
    model = SCARUNet(base_width=4, depth=3).eval()
    with torch.no_grad():
        feats = model.encode(torch.rand(1, 1, 32, 32))
    assert [tuple(f.shape) for f in feats] == [(1, 4, 32, 32), (1, 8, 16, 16), (1, 16, 8, 8), (1, 32, 4, 4)]


@pytest.mark.parametrize("training", [True, False])
def test_return_type_fixed_by_aux_flag(training: bool) -> None:
    x = torch.rand(2, 1, 32, 32)
    with_aux = SCARUNet(base_width=4, depth=3, aux=True).train(training)
    without = SCARUNet(base_width=4, depth=3, aux=False).train(training)
    out = with_aux(x)
    assert isinstance(out, dict) and set(out) == {"main", "aux"}
    assert out["main"].shape == out["aux"].shape == (2, 1, 32, 32)
    assert not torch.allclose(out["main"], out["aux"])
    plain = without(x)
    assert isinstance(plain, torch.Tensor) and plain.shape == (2, 1, 32, 32)


def test_aux_head_reads_quarter_resolution_stage_at_depth_4() -> None:
    model = SCARUNet(base_width=4, depth=4)
    assert model.decoder.aux_stage == 1
    assert model.aux_head.in_channels == 16  # decoder stage 1 has base * 2**2 channels at 1/4 resolution


@pytest.mark.parametrize("model_cls", [SCARUNet, UNet])
def test_odd_size_is_padded_and_cropped_back(model_cls: type) -> None:
    torch.manual_seed(0)
    model = model_cls(base_width=4, depth=3).eval()
    x = torch.rand(1, 1, 67, 61)
    with torch.no_grad():
        out = model(x)
    main = out["main"] if isinstance(out, dict) else out
    assert main.shape == (1, 1, 67, 61)
    if isinstance(out, dict):
        assert out["aux"].shape == (1, 1, 67, 61)
    # the crop keeps the top-left: equals running the explicitly reflect-padded 72x64 image
    padded = torch.nn.functional.pad(x, (0, 3, 0, 5), mode="reflect")
    with torch.no_grad():
        ref = model(padded)
    ref_main = ref["main"] if isinstance(ref, dict) else ref
    torch.testing.assert_close(main, ref_main[..., :67, :61])


def test_too_small_input_fails_clearly() -> None:
    with pytest.raises(ValueError, match="too small"):
        SCARUNet(base_width=4, depth=4)(torch.rand(1, 1, 7, 7))


ABLATIONS = {
    "full": {},
    "no_coordatt": {"use_coordatt": False},
    "no_simam": {"use_simam": False},
    "no_se": {"use_se": False},
    "no_aspp": {"use_aspp": False},
    "no_aux": {"aux": False},
    "all_off": ALL_OFF,
}


@pytest.mark.parametrize("name", list(ABLATIONS))
def test_ablation_forward_backward(name: str) -> None:
    torch.manual_seed(0)
    model = SCARUNet(base_width=4, depth=3, **ABLATIONS[name])
    x = torch.rand(2, 1, 32, 32)
    out = model(x)
    outs = list(out.values()) if isinstance(out, dict) else [out]
    assert all(o.shape == x.shape for o in outs)
    sum(o.sum() for o in outs).backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in model.parameters())


def test_ablation_flags_remove_modules() -> None:
    block = SCARBlock(8, 8, use_coordatt=True, use_simam=False, use_se=True)
    assert [type(m).__name__ for m in block.attention] == ["CoordAttention", "SqueezeExcitation"]
    full, no_se = SCARUNet(base_width=8, depth=2), SCARUNet(base_width=8, depth=2, use_se=False)
    # SE on widths 8, 16 | 32 (bottleneck) | 16, 8: hidden max(1, c // 16) -> c*h + h + h*c + c each
    se = lambda c: 2 * c * max(1, c // 16) + max(1, c // 16) + c  # noqa: E731
    assert _n_params(full) - _n_params(no_se) == 2 * se(8) + 2 * se(16) + se(32)


def test_binarize_and_predict_mask_use_threshold() -> None:
    logits = torch.tensor([-1.0, 0.0, 0.3])
    assert binarize(logits, 0.5).tolist() == [False, True, True]
    assert binarize(logits, 0.55).tolist() == [False, False, True]  # sigmoid(0.3) = 0.574
    model = SCARUNet(base_width=4, depth=2, threshold=0.9).eval()
    x = torch.rand(1, 1, 16, 16)
    mask = model.predict_mask(x)
    assert mask.dtype == torch.bool
    torch.testing.assert_close(mask, torch.sigmoid(model(x)["main"].detach()) >= 0.9)
