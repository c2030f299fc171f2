"""TransUNet (Chen et al. 2021, "TransUNet: Transformers Make Strong Encoders for Medical Image Segmentation").

R50-ViT hybrid encoder: a timm ResNetV2 (BiT style: weight-standardised convs, GroupNorm; three stages
(3, 4, 9) down to 1/16), a 1x1 patch embedding of the 1/16 map into ViT tokens with a learned position
embedding, and timm ViT blocks. Cascaded upsampler (CUP): the tokens are reshaped to a 1/16 map, a
3x3 conv to ``head_channels``, then four (bilinear x2, concat skip, two 3x3 conv-BN-ReLU) blocks with
skips from the ResNet at 1/8, 1/4 and 1/2, and a 3x3 segmentation head.

Parameter names follow timm's ``vit_*_r50_*`` hybrids (``backbone.*``, ``blocks.*``, ``norm.*``) so a
local timm hybrid checkpoint can be loaded with ``weights_path``; nothing is ever downloaded.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import torch
from timm.layers import GroupNormAct, StdConv2d, resample_abs_pos_embed, trunc_normal_
from timm.models._manipulate import adapt_input_conv
from timm.models.resnetv2 import ResNetV2
from timm.models.vision_transformer import Block
from torch import Tensor, nn

from angionav.segmentation.blocks import conv_bn_relu, read_local_state_dict

__all__ = ["TransUNet", "load_timm_hybrid_state_dict"]


class _DecoderBlock(nn.Module):
    """Bilinear x2, concat skip (if any), two 3x3 conv-BN-ReLU: (B, in_ch, h, w) -> (B, out_ch, 2h, 2w)."""

    def __init__(self, in_ch: int, skip_ch: int, out_ch: int) -> None:
        super().__init__()
        self.up = nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False)
        self.conv = nn.Sequential(conv_bn_relu(in_ch + skip_ch, out_ch), conv_bn_relu(out_ch, out_ch))

    def forward(self, x: Tensor, skip: Tensor | None) -> Tensor:
        x = self.up(x)
        return self.conv(x if skip is None else torch.cat([x, skip], dim=1))


class TransUNet(nn.Module):
    """R50-ViT TransUNet for (B, in_channels, H, W) -> logits (B, out_channels, H, W), H and W multiples of 16.

    ``img_size`` fixes the learned position-embedding grid (img_size / 16 per side; 32 x 32 tokens at 512);
    other sizes that are multiples of 16 resample it bicubically. The defaults are the paper's
    R50-ViT-B/16; a CPU variant shrinks ``resnet_layers``, ``resnet_channels``, ``stem_channels``,
    ``vit_depth``, ``vit_dim``, ``heads``, ``head_channels`` and ``decoder_channels``.
    ``weights_path``: a local ``.pth`` state dict of this model or of a timm R50-ViT hybrid
    (see :func:`load_timm_hybrid_state_dict`); ``FileNotFoundError`` when it does not exist.
    """

    def __init__(
        self,
        in_channels: int = 1,
        out_channels: int = 1,
        img_size: int = 512,
        resnet_layers: tuple[int, int, int] = (3, 4, 9),
        resnet_channels: tuple[int, int, int] = (256, 512, 1024),
        stem_channels: int = 64,
        norm_groups: int = 32,
        vit_depth: int = 12,
        vit_dim: int = 768,
        heads: int = 12,
        mlp_ratio: float = 4.0,
        head_channels: int = 512,
        decoder_channels: tuple[int, int, int, int] = (256, 128, 64, 16),
        weights_path: str | None = None,
    ) -> None:
        super().__init__()
        if img_size % 16:
            raise ValueError(f"img_size must be a multiple of 16 (ViT patches are 1/16 of the image), got {img_size}")
        self.grid = img_size // 16
        self.backbone = ResNetV2(
            layers=list(resnet_layers),
            channels=tuple(resnet_channels),
            stem_chs=stem_channels,
            in_chans=in_channels,
            num_classes=0,
            global_pool="",
            preact=False,
            stem_type="",
            conv_layer=partial(StdConv2d, eps=1e-8),
            norm_layer=partial(GroupNormAct, num_groups=norm_groups),
        )
        self.patch_embed = nn.Conv2d(resnet_channels[-1], vit_dim, 1)
        self.pos_embed = nn.Parameter(torch.zeros(1, self.grid * self.grid, vit_dim))
        trunc_normal_(self.pos_embed, std=0.02)
        norm = partial(nn.LayerNorm, eps=1e-6)
        self.blocks = nn.Sequential(
            *[Block(vit_dim, heads, mlp_ratio=mlp_ratio, qkv_bias=True, norm_layer=norm) for _ in range(vit_depth)]
        )
        self.norm = norm(vit_dim)
        self.conv_more = conv_bn_relu(vit_dim, head_channels)
        skips = (resnet_channels[1], resnet_channels[0], stem_channels, 0)  # 1/8, 1/4, 1/2, none at 1/1
        ins = (head_channels, *decoder_channels[:-1])
        self.decoder = nn.ModuleList(_DecoderBlock(i, s, o) for i, s, o in zip(ins, skips, decoder_channels))
        self.seg_head = nn.Conv2d(decoder_channels[-1], out_channels, 3, padding=1)
        if weights_path is not None:
            self.load_state_dict(load_timm_hybrid_state_dict(weights_path, self), strict=False)

    def resnet_features(self, x: Tensor) -> list[Tensor]:
        """ResNet maps [1/2 (stem_channels), 1/4, 1/8, 1/16 (resnet_channels)] of (B, in_channels, H, W)."""
        stem = self.backbone.stem
        half = stem.norm(stem.conv(x))
        feats = [half]
        x = stem.pool(half)
        for stage in self.backbone.stages:
            x = stage(x)
            feats.append(x)
        return feats

    def forward(self, x: Tensor) -> Tensor:
        h, w = x.shape[-2:]
        if h % 16 or w % 16:
            raise ValueError(f"TransUNet needs H and W divisible by 16, got {h}x{w}")
        half, quarter, eighth, sixteenth = self.resnet_features(x)
        tokens = self.patch_embed(sixteenth).flatten(2).transpose(1, 2)  # (B, h/16 * w/16, D)
        pos = self.pos_embed
        if (h // 16, w // 16) != (self.grid, self.grid):
            pos = resample_abs_pos_embed(pos, [h // 16, w // 16], [self.grid, self.grid], num_prefix_tokens=0)
        tokens = self.norm(self.blocks(tokens + pos))
        y = self.conv_more(tokens.transpose(1, 2).reshape(x.shape[0], -1, h // 16, w // 16))
        for block, skip in zip(self.decoder, (eighth, quarter, half, None)):
            y = block(y, skip)
        return self.seg_head(y)


def load_timm_hybrid_state_dict(path: str | Path, model: TransUNet) -> dict[str, Tensor]:
    """Read a local state dict and map a timm R50-ViT hybrid's keys onto :class:`TransUNet`.

    ``patch_embed.backbone.*`` -> ``backbone.*``, ``patch_embed.proj.*`` -> ``patch_embed.*``; the class token
    is dropped from ``pos_embed``, whose grid is resampled to the model's; a 3-channel stem conv is adapted
    to the model's input channels (summed, as timm does). Keys already in TransUNet form pass through.
    The decoder is not part of a timm checkpoint and keeps its initialisation (load with ``strict=False``).
    """
    state = read_local_state_dict(
        path,
        "TransUNet weights",
        "save a timm R50-ViT hybrid (or TransUNet) state "
        "dict there, or leave weights_path unset to train from scratch.",
    )
    mapped: dict[str, Tensor] = {}
    for key, value in state.items():
        if key.startswith("patch_embed.backbone."):
            key = "backbone." + key.removeprefix("patch_embed.backbone.")
        elif key.startswith("patch_embed.proj."):
            key = "patch_embed." + key.removeprefix("patch_embed.proj.")
        mapped[key] = value
    for key in ("cls_token", "head.weight", "head.bias", "fc_norm.weight", "fc_norm.bias"):
        mapped.pop(key, None)
    pos = mapped.get("pos_embed")
    if pos is not None:
        old = int((pos.shape[1]) ** 0.5)
        prefix = pos.shape[1] - old * old
        mapped["pos_embed"] = resample_abs_pos_embed(
            pos, [model.grid, model.grid], [old, old], num_prefix_tokens=prefix
        )
        if prefix:
            mapped["pos_embed"] = mapped["pos_embed"][:, prefix:]
    stem_key = "backbone.stem.conv.weight"
    in_chans = model.backbone.stem.conv.in_channels
    if stem_key in mapped and mapped[stem_key].shape[1] != in_chans:
        mapped[stem_key] = adapt_input_conv(in_chans, mapped[stem_key])
    expected = model.state_dict()
    bad = [k for k, v in mapped.items() if k in expected and expected[k].shape != v.shape]
    if bad:
        raise ValueError(f"weights at '{path}' do not fit this TransUNet configuration: {bad[:5]}")
    unknown = [k for k in mapped if k not in expected]
    if unknown:
        raise ValueError(f"weights at '{path}' have keys TransUNet does not know: {unknown[:5]}")
    return mapped
