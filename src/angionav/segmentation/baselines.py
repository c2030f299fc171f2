"""Baseline segmentation networks taken from well-kept libraries (MONAI, segmentation-models-pytorch).

Each factory returns an ``nn.Module`` mapping (B, in_channels, H, W) to logits (B, out_channels, H, W).
The other baselines are classes in their own modules: :class:`~angionav.segmentation.unet.UNet`,
:class:`~angionav.segmentation.transunet.TransUNet`, :class:`~angionav.segmentation.swinunet.SwinUNet`.
No factory downloads weights.
"""

from __future__ import annotations

from pathlib import Path

import segmentation_models_pytorch as smp
from monai.networks.nets import AttentionUnet
from timm.models._manipulate import adapt_input_conv
from torch import nn

from angionav.segmentation.blocks import read_local_state_dict

__all__ = ["attention_unet", "deeplabv3plus"]


def attention_unet(in_channels: int = 1, out_channels: int = 1, base_width: int = 32, depth: int = 4) -> nn.Module:
    """Attention U-Net (Oktay et al. 2018) from MONAI, widths ``base_width * 2**k`` for k = 0..depth.

    H and W must be multiples of ``2**depth``.
    """
    return AttentionUnet(
        spatial_dims=2,
        in_channels=in_channels,
        out_channels=out_channels,
        channels=[base_width * 2**k for k in range(depth + 1)],
        strides=[2] * depth,
    )


def deeplabv3plus(
    in_channels: int = 1,
    out_channels: int = 1,
    encoder_name: str = "resnet34",
    encoder_weights_path: str | None = None,
) -> nn.Module:
    """DeepLabv3+ (Chen et al. 2018) from segmentation-models-pytorch, output stride 16.

    The encoder is built without weights (smp's default would download ImageNet weights). With
    ``encoder_weights_path`` a local encoder state dict (e.g. torchvision's ``resnet34`` ``.pth``) is loaded;
    a 3-channel first conv is adapted to ``in_channels`` (summed over RGB for one channel, as smp and timm
    do). H and W must be multiples of 32 (smp raises otherwise).
    """
    model = smp.DeepLabV3Plus(
        encoder_name=encoder_name, encoder_weights=None, in_channels=in_channels, classes=out_channels
    )
    if encoder_weights_path is not None:
        load_encoder_weights(model.encoder, encoder_weights_path)
    return model


def load_encoder_weights(encoder: nn.Module, path: str | Path) -> None:
    """Load a local state dict into ``encoder`` (strict), adapting first-conv input channels.

    Raises ``FileNotFoundError`` with a clear message when ``path`` does not exist.
    """
    state = read_local_state_dict(
        path,
        "encoder weights",
        "put a local state dict there, or leave encoder_weights_path unset to train from scratch.",
    )
    own = encoder.state_dict()
    for key, value in state.items():
        target = own.get(key)
        if target is not None and value.ndim == 4 and value.shape[1] != target.shape[1]:
            state[key] = adapt_input_conv(target.shape[1], value)
    encoder.load_state_dict(state)
