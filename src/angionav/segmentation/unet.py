"""Plain U-Net (Ronneberger, Fischer and Brox, MICCAI 2015) with 'same' padding and BatchNorm.

Written on its own, not as a SCAR-UNet with its attention switched off, so that the test
"SCAR-UNet with every addition off equals this U-Net" compares two independent implementations.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from angionav.segmentation.blocks import crop_to, pad_to_multiple

__all__ = ["UNet"]


class DoubleConv(nn.Sequential):
    """Two 3x3 conv-BN-ReLU layers: (B, in_ch, H, W) -> (B, out_ch, H, W)."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__(
            nn.Conv2d(in_ch, out_ch, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_ch),
            nn.ReLU(inplace=True),
            nn.Conv2d(out_ch, out_ch, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_ch),
            nn.ReLU(inplace=True),
        )


class UNet(nn.Module):
    """U-Net with widths ``base_width * 2**k`` for k = 0..depth (the last is the bottleneck).

    Encoder: ``depth`` DoubleConv + 2x2 max-pool levels, then a DoubleConv bottleneck. Decoder: per level
    a 2x2 stride-2 transposed conv halving the channels, concatenation with the skip, DoubleConv.
    Head: 1x1 conv to ``out_channels`` logits.

    Input (B, in_channels, H, W) -> logits (B, out_channels, H, W). H and W that are not multiples of
    ``2**depth`` are reflect-padded at the bottom/right and the output is cropped back.
    """

    def __init__(self, in_channels: int = 1, out_channels: int = 1, base_width: int = 64, depth: int = 4) -> None:
        super().__init__()
        widths = [base_width * 2**k for k in range(depth + 1)]
        self.depth = depth
        self.down = nn.ModuleList()
        prev = in_channels
        for width in widths[:-1]:
            self.down.append(DoubleConv(prev, width))
            prev = width
        self.pool = nn.MaxPool2d(2)
        self.bottom = DoubleConv(widths[-2], widths[-1])
        self.up = nn.ModuleList()
        self.up_conv = nn.ModuleList()
        for k in range(depth, 0, -1):
            self.up.append(nn.ConvTranspose2d(widths[k], widths[k - 1], 2, stride=2))
            self.up_conv.append(DoubleConv(2 * widths[k - 1], widths[k - 1]))
        self.out = nn.Conv2d(widths[0], out_channels, 1)

    def forward(self, x: Tensor) -> Tensor:
        x, size = pad_to_multiple(x, 2**self.depth)
        skips = []
        for level in self.down:
            x = level(x)
            skips.append(x)
            x = self.pool(x)
        x = self.bottom(x)
        for up, conv, skip in zip(self.up, self.up_conv, reversed(skips)):
            x = conv(torch.cat([skip, up(x)], dim=1))
        return crop_to(self.out(x), size)
