"""Swin-UNet (Cao et al. 2021, "Swin-Unet: Unet-like Pure Transformer for Medical Image Segmentation").

A pure Swin U-shape built from timm parts: 4x4 patch embedding, four timm ``SwinTransformerStage``\\ s
(patch merging between them) as the encoder, a symmetric decoder of patch-expanding layers, skip
concatenation + linear fusion and Swin stages, and a final x4 patch expansion with a 1x1 projection.

Skips are the encoder stage outputs at 1/4, 1/8 and 1/16 of the image (after their Swin blocks).
Window sizes: at stage k the token grid is ``img_size / (patch_size * 2**k)``; timm shrinks a window
that is larger than its grid to the whole grid (and drops the shift), so a window must divide every
grid that is larger than it. With patch 4 and window 8, 512 gives grids 128/64/32/16 and 256 gives
64/32/16/8, all divisible.
"""

from __future__ import annotations

import torch
from timm.layers import PatchEmbed
from timm.models.swin_transformer import SwinTransformerStage
from torch import Tensor, nn

__all__ = ["PatchExpand", "SwinUNet"]


class PatchExpand(nn.Module):
    """Linear ``dim -> scale**2 * out_dim``, then rearrange channels into a ``scale`` x larger grid, LayerNorm.

    Shapes (channels last): (B, H, W, dim) -> (B, scale*H, scale*W, out_dim). Swin-Unet uses scale 2 with
    out_dim = dim / 2 between decoder stages and scale 4 with out_dim = dim at the end.
    """

    def __init__(self, dim: int, out_dim: int, scale: int = 2) -> None:
        super().__init__()
        self.scale, self.out_dim = scale, out_dim
        self.expand = nn.Linear(dim, scale * scale * out_dim, bias=False)
        self.norm = nn.LayerNorm(out_dim)

    def forward(self, x: Tensor) -> Tensor:
        b, h, w, _ = x.shape
        s = self.scale
        x = self.expand(x).reshape(b, h, w, s, s, self.out_dim)
        x = x.permute(0, 1, 3, 2, 4, 5).reshape(b, h * s, w * s, self.out_dim)
        return self.norm(x)


def _check_windows(img_size: int, patch_size: int, window_size: int, n_stages: int) -> None:
    if img_size % (patch_size * 2 ** (n_stages - 1)):
        raise ValueError(
            f"img_size {img_size} must be divisible by patch_size * 2**(stages - 1) = {patch_size * 2 ** (n_stages - 1)}"
        )
    grids = [img_size // (patch_size * 2**k) for k in range(n_stages)]
    bad = [g for g in grids if g > window_size and g % window_size]
    if bad:
        raise ValueError(f"window_size {window_size} must divide every stage grid larger than it; grids {grids}")


class SwinUNet(nn.Module):
    """Swin-UNet for (B, in_channels, img_size, img_size) -> logits (B, out_channels, img_size, img_size).

    Stage k works at ``embed_dim * 2**k`` channels with ``num_heads[k]`` heads and ``depths[k]`` Swin
    blocks in the encoder and in the decoder (the bottleneck stage only in the encoder). The attention
    masks are built for ``img_size``, so inputs must have exactly that size (a ``ValueError`` says so).
    Defaults are Swin-T-like widths with the paper's depths (2, 2, 2, 2) and a window of 8 that fits
    512 and 256; a CPU variant lowers ``embed_dim``, ``depths`` and ``num_heads``.
    """

    def __init__(
        self,
        in_channels: int = 1,
        out_channels: int = 1,
        img_size: int = 512,
        patch_size: int = 4,
        window_size: int = 8,
        embed_dim: int = 96,
        depths: tuple[int, ...] = (2, 2, 2, 2),
        num_heads: tuple[int, ...] = (3, 6, 12, 24),
        mlp_ratio: float = 4.0,
        drop_path_rate: float = 0.1,
    ) -> None:
        super().__init__()
        if len(depths) != len(num_heads):
            raise ValueError(f"depths {depths} and num_heads {num_heads} need one entry per stage")
        n = len(depths)
        _check_windows(img_size, patch_size, window_size, n)
        self.img_size = img_size
        self.patch_embed = PatchEmbed(
            img_size=img_size, patch_size=patch_size, in_chans=in_channels, embed_dim=embed_dim,
            norm_layer=nn.LayerNorm, output_fmt="NHWC",
        )  # fmt: skip
        dims = [embed_dim * 2**k for k in range(n)]
        grids = [img_size // (patch_size * 2**k) for k in range(n)]
        rates = torch.linspace(0, drop_path_rate, sum(depths)).tolist()
        stage_rates = [rates[sum(depths[:k]) : sum(depths[: k + 1])] for k in range(n)]

        def stage(k: int, in_dim: int, downsample: bool) -> SwinTransformerStage:
            # timm's input_resolution is the grid entering the stage, before its patch merging
            grid = grids[k - 1] if downsample else grids[k]
            return SwinTransformerStage(
                dim=in_dim, out_dim=dims[k], input_resolution=(grid, grid), depth=depths[k],
                downsample=downsample, num_heads=num_heads[k], window_size=window_size,
                mlp_ratio=mlp_ratio, drop_path=stage_rates[k],
            )  # fmt: skip

        self.encoder = nn.ModuleList(stage(k, dims[k - 1] if k else dims[0], downsample=k > 0) for k in range(n))
        self.bottleneck_norm = nn.LayerNorm(dims[-1])
        # decoder level k = n-2 .. 0: expand from level k+1, fuse the skip, Swin blocks at level k
        self.expand = nn.ModuleList(PatchExpand(dims[k + 1], dims[k]) for k in range(n - 2, -1, -1))
        self.fuse = nn.ModuleList(nn.Linear(2 * dims[k], dims[k]) for k in range(n - 2, -1, -1))
        self.decoder = nn.ModuleList(stage(k, dims[k], downsample=False) for k in range(n - 2, -1, -1))
        self.decoder_norm = nn.LayerNorm(dims[0])
        self.final_expand = PatchExpand(dims[0], dims[0], scale=patch_size)
        self.head = nn.Conv2d(dims[0], out_channels, 1, bias=False)

    def forward(self, x: Tensor) -> Tensor:
        if x.shape[-2:] != (self.img_size, self.img_size):
            raise ValueError(
                f"SwinUNet was built for {self.img_size}x{self.img_size} inputs, got {tuple(x.shape[-2:])}; "
                "set img_size to the input size"
            )
        y = self.patch_embed(x)  # (B, H/4, W/4, C)
        skips = []
        for stage in self.encoder:
            y = stage(y)
            skips.append(y)
        y = self.bottleneck_norm(skips.pop())
        for expand, fuse, stage, skip in zip(self.expand, self.fuse, self.decoder, reversed(skips)):
            y = stage(fuse(torch.cat([expand(y), skip], dim=-1)))
        y = self.final_expand(self.decoder_norm(y))  # (B, H, W, C)
        return self.head(y.permute(0, 3, 1, 2))
