"""SCAR-UNet: a U-Net built from SCAR blocks with ASPP at the bottleneck and an auxiliary head.

Follows the paper's Algorithm 1 and Sec. "High-Fidelity Vessel Segmentation": encoder of SCAR blocks
(z), ASPP context c with ``base_width * 2**depth`` channels (1024 at base 64, depth 4), decoder of
SCAR blocks with skip connections (d), 1x1 head giving logits whose sigmoid is the vessel probability,
and an auxiliary prediction from an intermediate decoder stage.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from angionav.segmentation.blocks import (
    ASPP,
    CoordAttention,
    SimAM,
    SqueezeExcitation,
    crop_to,
    pad_to_multiple,
)

__all__ = ["SCARBlock", "SCARDecoder", "SCAREncoder", "SCARUNet", "binarize"]


def binarize(logits: Tensor, tau: float = 0.5) -> Tensor:
    """Vessel mask ``sigmoid(logits) >= tau`` (the paper's m = 1{y_hat >= tau}); bool, same shape."""
    return torch.sigmoid(logits) >= tau


class SCARBlock(nn.Module):
    """Double 3x3 conv-BN-ReLU, then CoordAttention -> SimAM -> SE (each switchable).

    Shapes: (B, in_ch, H, W) -> (B, out_ch, H, W). With every attention off it is exactly the
    U-Net double conv (same layers, created in the same order).
    """

    def __init__(
        self,
        in_ch: int,
        out_ch: int,
        use_coordatt: bool = True,
        use_simam: bool = True,
        use_se: bool = True,
        se_reduction: int = 16,
        coord_reduction: int = 32,
        simam_lambda: float = 1e-4,
    ) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(in_ch, out_ch, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_ch),
            nn.ReLU(inplace=True),
            nn.Conv2d(out_ch, out_ch, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_ch),
            nn.ReLU(inplace=True),
        )
        attention: list[nn.Module] = []
        if use_coordatt:
            attention.append(CoordAttention(out_ch, reduction=coord_reduction))
        if use_simam:
            attention.append(SimAM(e_lambda=simam_lambda))
        if use_se:
            attention.append(SqueezeExcitation(out_ch, reduction=se_reduction))
        self.attention = nn.Sequential(*attention)

    def forward(self, x: Tensor) -> Tensor:
        return self.attention(self.conv(x))


class SCAREncoder(nn.Module):
    """``len(widths) - 1`` SCAR blocks each followed by 2x2 max-pool, then a SCAR bottleneck block.

    Input (B, in_channels, H, W) with H, W multiples of ``2**(len(widths)-1)``; output the list of
    feature maps [f_0 (widths[0], H), f_1 (widths[1], H/2), ..., z (widths[-1], H/2**depth)].
    """

    def __init__(self, in_channels: int, widths: list[int], **block_kwargs: bool | int | float) -> None:
        super().__init__()
        self.levels = nn.ModuleList()
        prev = in_channels
        for width in widths[:-1]:
            self.levels.append(SCARBlock(prev, width, **block_kwargs))
            prev = width
        self.pool = nn.MaxPool2d(2)
        self.bottleneck = SCARBlock(widths[-2], widths[-1], **block_kwargs)

    def forward(self, x: Tensor) -> list[Tensor]:
        features = []
        for level in self.levels:
            x = level(x)
            features.append(x)
            x = self.pool(x)
        features.append(self.bottleneck(x))
        return features


class SCARDecoder(nn.Module):
    """Per level: 2x2 stride-2 transposed conv (halves channels), concat skip, SCAR block.

    ``forward(features)`` takes the encoder list with its last entry replaced by the context c and returns
    (d, intermediate): d of shape (B, widths[0], H, W) and the output of decoder stage ``aux_stage``
    (0 = the stage right after the bottleneck).
    """

    def __init__(self, widths: list[int], aux_stage: int, **block_kwargs: bool | int | float) -> None:
        super().__init__()
        self.aux_stage = aux_stage
        self.ups = nn.ModuleList()
        self.blocks = nn.ModuleList()
        for k in range(len(widths) - 1, 0, -1):
            self.ups.append(nn.ConvTranspose2d(widths[k], widths[k - 1], 2, stride=2))
            self.blocks.append(SCARBlock(2 * widths[k - 1], widths[k - 1], **block_kwargs))

    def forward(self, features: list[Tensor]) -> tuple[Tensor, Tensor]:
        x, intermediate = features[-1], features[-1]
        for stage, (up, block, skip) in enumerate(zip(self.ups, self.blocks, reversed(features[:-1]))):
            x = block(torch.cat([skip, up(x)], dim=1))
            if stage == self.aux_stage:
                intermediate = x
        return x, intermediate


class SCARUNet(nn.Module):
    """SCAR-UNet with widths ``base_width * 2**k``, k = 0..depth.

    Input (B, in_channels, H, W) float. Output logits (B, out_channels, H, W) when ``aux=False``;
    ``{"main": (B, out_channels, H, W), "aux": (B, out_channels, H, W)}`` when ``aux=True`` (in train and
    eval mode alike). The auxiliary logits come from decoder stage ``max(0, depth // 2 - 1)`` (1/4
    resolution at depth 4) through a 1x1 conv, upsampled bilinearly to the input size.

    H and W that are not multiples of ``2**depth`` are reflect-padded at the bottom/right and the
    outputs cropped back, so any input of at least ``2**depth`` pixels per side works.
    With ``use_coordatt = use_simam = use_se = use_aspp = aux = False`` this is :class:`UNet`.
    ``threshold`` is the paper's tau, used by :meth:`predict_mask`. ASPP branches have
    ``base_width * 2**depth / 4`` channels (see :class:`~angionav.segmentation.blocks.ASPP`).
    """

    def __init__(
        self,
        in_channels: int = 1,
        out_channels: int = 1,
        base_width: int = 64,
        depth: int = 4,
        use_coordatt: bool = True,
        use_simam: bool = True,
        use_se: bool = True,
        use_aspp: bool = True,
        aux: bool = True,
        aspp_rates: tuple[int, ...] = (6, 12, 18),
        se_reduction: int = 16,
        coord_reduction: int = 32,
        threshold: float = 0.5,
    ) -> None:
        super().__init__()
        if depth < 1:
            raise ValueError(f"depth must be >= 1, got {depth}")
        widths = [base_width * 2**k for k in range(depth + 1)]
        block_kwargs = dict(
            use_coordatt=use_coordatt,
            use_simam=use_simam,
            use_se=use_se,
            se_reduction=se_reduction,
            coord_reduction=coord_reduction,
        )
        self.depth, self.widths, self.threshold = depth, widths, threshold
        self.encoder = SCAREncoder(in_channels, widths, **block_kwargs)
        self.aspp = ASPP(widths[-1], widths[-1], rates=tuple(aspp_rates)) if use_aspp else nn.Identity()
        aux_stage = max(0, depth // 2 - 1)
        self.decoder = SCARDecoder(widths, aux_stage=aux_stage, **block_kwargs)
        self.head = nn.Conv2d(widths[0], out_channels, 1)
        self.aux_head = nn.Conv2d(widths[depth - 1 - aux_stage], out_channels, 1) if aux else None

    @property
    def context_channels(self) -> int:
        """Channels of the ASPP context tensor c (the last entry of :meth:`encode`)."""
        return self.widths[-1]

    def encode(self, x: Tensor) -> list[Tensor]:
        """Multiscale features of (B, in_channels, h, w): [f_0, ..., f_{depth-1}, c].

        f_k has ``base_width * 2**k`` channels at 1/2**k of the (padded) input size; c is the ASPP
        context with ``base_width * 2**depth`` channels at 1/2**depth. Inputs whose sides are not
        multiples of ``2**depth`` are reflect-padded first, so the maps cover the padded image.
        """
        x, _ = pad_to_multiple(x, 2**self.depth)
        features = self.encoder(x)
        features[-1] = self.aspp(features[-1])
        return features

    def forward(self, x: Tensor) -> Tensor | dict[str, Tensor]:
        size = x.shape[-2:]
        d, intermediate = self.decoder(self.encode(x))
        main = crop_to(self.head(d), size)
        if self.aux_head is None:
            return main
        aux = nn.functional.interpolate(
            self.aux_head(intermediate), size=d.shape[-2:], mode="bilinear", align_corners=False
        )
        return {"main": main, "aux": crop_to(aux, size)}

    @torch.no_grad()
    def predict_mask(self, x: Tensor) -> Tensor:
        """Bool vessel mask (B, out_channels, H, W): ``sigmoid(main logits) >= self.threshold``."""
        out = self(x)
        return binarize(out["main"] if isinstance(out, dict) else out, self.threshold)
