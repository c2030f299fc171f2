"""Every baseline and every SCAR-UNet ablation: build, forward, backward; transformer sizes; local weights."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import pytest
import segmentation_models_pytorch as smp
import torch
from timm.layers import GroupNormAct, HybridEmbed, StdConv2d
from timm.models.resnetv2 import ResNetV2
from timm.models.vision_transformer import VisionTransformer

from angionav.segmentation.baselines import attention_unet, deeplabv3plus
from angionav.segmentation.scarunet import SCARUNet
from angionav.segmentation.swinunet import SwinUNet
from angionav.segmentation.transunet import TransUNet
from angionav.segmentation.unet import UNet

TINY_TRANSUNET = dict(
    resnet_layers=(1, 1, 1), resnet_channels=(32, 64, 128), stem_channels=16, norm_groups=8,
    vit_depth=1, vit_dim=32, heads=2, head_channels=32, decoder_channels=(32, 16, 8, 8),
)  # fmt: skip
TINY_SWIN = dict(embed_dim=12, depths=(1, 1, 1, 1), num_heads=(1, 2, 2, 4))

MODELS = {
    "scarunet": lambda s: SCARUNet(base_width=4, depth=4),
    "scarunet_no_coordatt": lambda s: SCARUNet(base_width=4, depth=4, use_coordatt=False),
    "scarunet_no_simam": lambda s: SCARUNet(base_width=4, depth=4, use_simam=False),
    "scarunet_no_se": lambda s: SCARUNet(base_width=4, depth=4, use_se=False),
    "scarunet_no_aspp": lambda s: SCARUNet(base_width=4, depth=4, use_aspp=False),
    "scarunet_no_aux": lambda s: SCARUNet(base_width=4, depth=4, aux=False),
    "unet": lambda s: UNet(base_width=4, depth=4),
    "attention_unet": lambda s: attention_unet(base_width=4, depth=4),
    "deeplabv3plus": lambda s: deeplabv3plus(encoder_name="resnet18"),
    "transunet": lambda s: TransUNet(img_size=s, **TINY_TRANSUNET),
    "swinunet": lambda s: SwinUNet(img_size=s, window_size=4, **TINY_SWIN),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_forward_backward_shape(name: str) -> None:
    torch.manual_seed(0)
    model = MODELS[name](64).train()
    x = torch.rand(2, 1, 64, 64)
    out = model(x)
    outs = list(out.values()) if isinstance(out, dict) else [out]
    assert all(o.shape == (2, 1, 64, 64) for o in outs)
    sum(o.square().mean() for o in outs).backward()
    grads = [p.grad for p in model.parameters() if p.requires_grad]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert sum(g.abs().sum().item() for g in grads) > 0


@pytest.mark.parametrize("img_size", [512, 256])
def test_swinunet_windows_fit_paper_and_cpu_sizes(img_size: int) -> None:
    model = SwinUNet(img_size=img_size)  # paper widths, window 8
    grids = [img_size // 4 // 2**k for k in range(4)]
    for stages, levels in ((model.encoder, range(4)), (model.decoder, range(2, -1, -1))):
        for stage, k in zip(stages, levels):
            for i, block in enumerate(stage.blocks):
                assert block.input_resolution == (grids[k], grids[k])
                assert grids[k] % block.window_size[0] == 0
                # shifted windows on odd blocks wherever the grid holds more than one window
                assert block.shift_size == ((4, 4) if i % 2 and grids[k] > 8 else (0, 0))


@pytest.mark.parametrize("img_size", [512, 256])
def test_transformers_run_at_paper_and_cpu_sizes(img_size: int) -> None:
    torch.manual_seed(0)
    x = torch.rand(1, 1, img_size, img_size)
    swin = SwinUNet(img_size=img_size, window_size=8, **TINY_SWIN).eval()
    trans = TransUNet(img_size=img_size, **TINY_TRANSUNET).eval()
    assert trans.pos_embed.shape == (1, (img_size // 16) ** 2, 32)
    with torch.no_grad():
        assert swin(x).shape == x.shape
        assert trans(x).shape == x.shape


def test_bad_sizes_fail_clearly() -> None:
    with pytest.raises(ValueError, match="window_size 6 must divide"):
        SwinUNet(img_size=256, window_size=6)
    with pytest.raises(ValueError, match="built for 64x64"):
        SwinUNet(img_size=64, window_size=4, **TINY_SWIN)(torch.rand(1, 1, 32, 32))
    with pytest.raises(ValueError, match="divisible by 16"):
        TransUNet(img_size=64, **TINY_TRANSUNET)(torch.rand(1, 1, 40, 40))


def test_paper_scale_sizes() -> None:
    # TransUNet R50-ViT-B/16 (about 105M in the TransUNet paper), Swin-UNet (about 27M in the Swin-Unet paper)
    n = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    assert 100e6 < n(TransUNet()) < 110e6
    assert 26e6 < n(SwinUNet()) < 28e6
    assert attention_unet().model[0].conv[0].conv.out_channels == 32  # MONAI's first conv: base width


def _tiny_timm_hybrid() -> VisionTransformer:
    backbone = ResNetV2(
        layers=[1, 1, 1], channels=(32, 64, 128), stem_chs=16, in_chans=3, num_classes=0, global_pool="",
        preact=False, stem_type="", conv_layer=partial(StdConv2d, eps=1e-8),
        norm_layer=partial(GroupNormAct, num_groups=8),
    )  # fmt: skip
    return VisionTransformer(
        img_size=64, patch_size=1, embed_dim=32, depth=1, num_heads=2, num_classes=0,
        embed_layer=partial(HybridEmbed, backbone=backbone),
    )  # fmt: skip


def test_transunet_loads_local_timm_hybrid_weights(tmp_path: Path) -> None:
    torch.manual_seed(0)
    vit = _tiny_timm_hybrid()
    path = tmp_path / "r50_vit.pth"
    torch.save(vit.state_dict(), path)
    model = TransUNet(img_size=128, weights_path=str(path), **TINY_TRANSUNET)
    src = vit.state_dict()
    torch.testing.assert_close(
        model.backbone.stem.conv.weight, src["patch_embed.backbone.stem.conv.weight"].sum(1, keepdim=True)
    )
    torch.testing.assert_close(
        model.backbone.stages[2].blocks[0].conv2.weight, src["patch_embed.backbone.stages.2.blocks.0.conv2.weight"]
    )
    torch.testing.assert_close(model.patch_embed.weight, src["patch_embed.proj.weight"])
    torch.testing.assert_close(model.blocks[0].attn.qkv.weight, src["blocks.0.attn.qkv.weight"])
    assert model.pos_embed.shape == (1, 8 * 8, 32)  # 4x4 grid + class token resampled to 8x8, token dropped


def test_missing_weights_say_so() -> None:
    with pytest.raises(FileNotFoundError, match="never downloaded"):
        TransUNet(img_size=64, weights_path="no/such/file.pth", **TINY_TRANSUNET)
    with pytest.raises(FileNotFoundError, match="never downloaded"):
        deeplabv3plus(encoder_name="resnet18", encoder_weights_path="no/such/file.pth")


def test_deeplab_loads_local_rgb_encoder_weights(tmp_path: Path) -> None:
    torch.manual_seed(0)
    rgb = smp.encoders.get_encoder("resnet18", in_channels=3, weights=None)
    state = rgb.state_dict()
    state["fc.weight"], state["fc.bias"] = torch.zeros(1000, 512), torch.zeros(1000)  # torchvision layout
    path = tmp_path / "resnet18.pth"
    torch.save(state, path)
    model = deeplabv3plus(encoder_name="resnet18", encoder_weights_path=str(path))
    torch.testing.assert_close(model.encoder.conv1.weight, rgb.conv1.weight.sum(1, keepdim=True))
    torch.testing.assert_close(model.encoder.layer3[0].conv1.weight, rgb.layer3[0].conv1.weight)


# The CPU-scale variants recommended for conf/ (256x256; SCAR-UNet base 16 is about 6.3 GFLOP per image)
CPU_SCALE = {
    "scarunet": lambda: SCARUNet(base_width=16, depth=4),
    "unet": lambda: UNet(base_width=16, depth=4),
    "attention_unet": lambda: attention_unet(base_width=16, depth=4),
    "deeplabv3plus": lambda: deeplabv3plus(encoder_name="resnet18"),
    "transunet": lambda: TransUNet(
        img_size=256,
        resnet_layers=(2, 2, 2),
        resnet_channels=(128, 256, 512),
        stem_channels=32,
        norm_groups=16,
        vit_depth=4,
        vit_dim=256,
        heads=4,
        head_channels=128,
        decoder_channels=(128, 64, 32, 16),
    ),  # fmt: skip
    "swinunet": lambda: SwinUNet(img_size=256, embed_dim=64, depths=(2, 2, 2, 2), num_heads=(2, 4, 8, 16)),
}


@pytest.mark.parametrize("name", list(CPU_SCALE))
def test_cpu_scale_variant_trains_at_256(name: str) -> None:
    torch.manual_seed(0)
    model = CPU_SCALE[name]().train()
    x = torch.rand(2, 1, 256, 256)  # batch 2: DeepLabv3+'s ASPP pooling BatchNorm needs > 1 sample
    out = model(x)
    outs = list(out.values()) if isinstance(out, dict) else [out]
    assert all(o.shape == x.shape for o in outs)
    sum(o.square().mean() for o in outs).backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in model.parameters() if p.requires_grad)
