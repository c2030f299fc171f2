"""Attention and context blocks used by SCAR-UNet.

Each block is a small single-purpose ``nn.Module``. All of them keep the input's spatial size;
the three attention blocks also keep the channel count and only rescale the input
(``output = input * gate``, gates in (0, 1)).
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = [
    "ASPP",
    "CoordAttention",
    "SimAM",
    "SqueezeExcitation",
    "conv_bn_relu",
    "crop_to",
    "pad_to_multiple",
]


def conv_bn_relu(in_ch: int, out_ch: int, kernel_size: int = 3, dilation: int = 1) -> nn.Sequential:
    """Conv (no bias, 'same' padding) -> BatchNorm -> ReLU. (B, in_ch, H, W) -> (B, out_ch, H, W)."""
    padding = dilation * (kernel_size - 1) // 2
    return nn.Sequential(
        nn.Conv2d(in_ch, out_ch, kernel_size, padding=padding, dilation=dilation, bias=False),
        nn.BatchNorm2d(out_ch),
        nn.ReLU(inplace=True),
    )


class CoordAttention(nn.Module):
    """Coordinate attention (Hou, Zhou and Feng, CVPR 2021, "Coordinate Attention for Efficient Mobile Network Design").

    Pools the input along each spatial axis separately, mixes the two direction-aware descriptors with a
    shared 1x1 conv (width ``max(8, channels // reduction)``, as in the authors' code), and produces one
    gate per row and one per column: ``out = x * sigmoid(a_h) * sigmoid(a_w)``.

    Shapes: (B, C, H, W) -> (B, C, H, W).
    """

    def __init__(self, channels: int, reduction: int = 32) -> None:
        super().__init__()
        mid = max(8, channels // reduction)
        self.squeeze = nn.Sequential(
            nn.Conv2d(channels, mid, 1, bias=False), nn.BatchNorm2d(mid), nn.Hardswish(inplace=True)
        )
        self.gate_h = nn.Conv2d(mid, channels, 1)
        self.gate_w = nn.Conv2d(mid, channels, 1)

    def gates(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """Row and column gates in (0, 1): shapes (B, C, H, 1) and (B, C, 1, W)."""
        h, w = x.shape[-2:]
        pooled_h = x.mean(dim=3, keepdim=True)  # (B, C, H, 1)
        pooled_w = x.mean(dim=2, keepdim=True).transpose(2, 3)  # (B, C, W, 1)
        mixed = self.squeeze(torch.cat([pooled_h, pooled_w], dim=2))
        mixed_h, mixed_w = torch.split(mixed, [h, w], dim=2)
        return torch.sigmoid(self.gate_h(mixed_h)), torch.sigmoid(self.gate_w(mixed_w.transpose(2, 3)))

    def forward(self, x: Tensor) -> Tensor:
        gate_h, gate_w = self.gates(x)
        # in-place second product: several times faster on CPU than x * gate_h * gate_w, autograd-safe
        return (x * gate_h).mul_(gate_w)


class SimAM(nn.Module):
    """Parameter-free attention (Yang, Zhang, Li and Xie, ICML 2021, "SimAM").

    Each neuron t of a channel gets the inverse of its minimal energy (the paper's eq. 5 / 6),
    ``1/e_t = (t - mu)^2 / (4 (sigma^2 + lambda)) + 1/2``, with mu the channel mean over H*W and
    ``sigma^2 = sum (x - mu)^2 / (H*W - 1)`` (the authors' estimate), and the output is
    ``x * sigmoid(1/e_t)``. Distinctive neurons (low energy) are kept, the rest damped.

    Shapes: (B, C, H, W) -> (B, C, H, W); needs H*W >= 2.
    """

    def __init__(self, e_lambda: float = 1e-4) -> None:
        super().__init__()
        self.e_lambda = e_lambda

    def inverse_energy(self, x: Tensor) -> Tensor:
        """1 / e_t for every neuron, shape (B, C, H, W)."""
        if x.shape[-2] * x.shape[-1] < 2:
            raise ValueError(f"SimAM needs at least 2 pixels per channel, got spatial size {tuple(x.shape[-2:])}")
        n = x.shape[-2] * x.shape[-1] - 1
        deviation = x - x.mean(dim=(2, 3), keepdim=True)
        variance = torch.linalg.vector_norm(deviation, dim=(2, 3), keepdim=True).square() / n
        # in-place on fresh temporaries (autograd-safe): half the CPU time of the literal expression,
        # which matters at 512 x 512 (torch.var_mean is slower still on CPU)
        return deviation.square().mul_(1 / (4 * (variance + self.e_lambda))).add_(0.5)

    def forward(self, x: Tensor) -> Tensor:
        return self.inverse_energy(x).sigmoid_() * x


class SqueezeExcitation(nn.Module):
    """Squeeze-and-excitation channel gate (Hu, Shen and Sun, CVPR 2018, "Squeeze-and-Excitation Networks").

    Global average pool -> FC (C -> max(1, C // reduction)) -> ReLU -> FC -> sigmoid, one gate per channel:
    ``out = x * gate``.

    Shapes: (B, C, H, W) -> (B, C, H, W).
    """

    def __init__(self, channels: int, reduction: int = 16) -> None:
        super().__init__()
        hidden = max(1, channels // reduction)
        self.fc = nn.Sequential(nn.Conv2d(channels, hidden, 1), nn.ReLU(inplace=True), nn.Conv2d(hidden, channels, 1))

    def gates(self, x: Tensor) -> Tensor:
        """Channel gates in (0, 1), shape (B, C, 1, 1)."""
        return torch.sigmoid(self.fc(x.mean(dim=(2, 3), keepdim=True)))

    def forward(self, x: Tensor) -> Tensor:
        return x * self.gates(x)


class ASPP(nn.Module):
    """Atrous spatial pyramid pooling (Chen et al. 2017, DeepLabv3; 2018, DeepLabv3+).

    Five parallel branches on the input: a 1x1 conv, one 3x3 conv per dilation rate in ``rates``, and an
    image-pooling branch (global average -> 1x1 conv -> ReLU -> broadcast back to H x W). Their
    concatenation is projected by a 1x1 conv-BN-ReLU to ``out_channels``.

    Each branch has ``branch_channels`` channels; the default ``out_channels // 4`` (256 at the paper's
    1024-channel context) matches DeepLab's 256-channel branches and keeps the dilated convs cheap.
    The pooling branch has no BatchNorm, so training works with batch size 1 (a 1x1 map per sample).

    Shapes: (B, in_channels, H, W) -> (B, out_channels, H, W).
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        rates: tuple[int, ...] = (6, 12, 18),
        branch_channels: int | None = None,
    ) -> None:
        super().__init__()
        branch = branch_channels if branch_channels is not None else max(1, out_channels // 4)
        self.branches = nn.ModuleList(
            [conv_bn_relu(in_channels, branch, kernel_size=1)]
            + [conv_bn_relu(in_channels, branch, kernel_size=3, dilation=r) for r in rates]
        )
        self.image_pool = nn.Sequential(
            nn.AdaptiveAvgPool2d(1), nn.Conv2d(in_channels, branch, 1), nn.ReLU(inplace=True)
        )
        self.project = conv_bn_relu(branch * (len(rates) + 2), out_channels, kernel_size=1)

    def forward(self, x: Tensor) -> Tensor:
        pooled = self.image_pool(x).expand(-1, -1, *x.shape[-2:])
        return self.project(torch.cat([b(x) for b in self.branches] + [pooled], dim=1))


def pad_to_multiple(x: Tensor, multiple: int) -> tuple[Tensor, tuple[int, int]]:
    """Reflect-pad the bottom and right of (B, C, H, W) so H and W are multiples of ``multiple``.

    Returns the padded tensor and the original (H, W) for :func:`crop_to`. Raises ``ValueError``
    when the input is too small to reflect (a pad must be shorter than the side it mirrors).
    """
    h, w = x.shape[-2:]
    pad_h, pad_w = -h % multiple, -w % multiple
    if pad_h == 0 and pad_w == 0:
        return x, (h, w)
    if pad_h >= h or pad_w >= w:
        raise ValueError(
            f"input {h}x{w} is too small to reflect-pad to a multiple of {multiple}; "
            f"use at least {multiple}x{multiple} pixels"
        )
    return F.pad(x, (0, pad_w, 0, pad_h), mode="reflect"), (h, w)


def crop_to(x: Tensor, size: tuple[int, int]) -> Tensor:
    """Crop (B, C, H, W) back to the top-left ``size`` = (h, w) that :func:`pad_to_multiple` returned."""
    return x[..., : size[0], : size[1]]


def read_local_state_dict(path: str | Path, what: str, hint: str) -> dict[str, Tensor]:
    """A state dict from a local file (a Lightning-style ``{"state_dict": ...}`` is unwrapped).

    Pretrained weights are never downloaded; a missing file raises ``FileNotFoundError`` naming the path,
    ``what`` was looked for and ``hint`` (what to put there, or which option to leave unset).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found at '{path}'. Pretrained weights are never downloaded: {hint}")
    state = torch.load(path, map_location="cpu", weights_only=True)
    return state.get("state_dict", state)
