"""Segmentation networks (SCAR-UNet, U-Net, baselines), their building blocks and the hybrid loss."""

from angionav.segmentation.blocks import ASPP, CoordAttention, SimAM, SqueezeExcitation
from angionav.segmentation.losses import HybridLoss, focal_tversky_loss, soft_dice_loss
from angionav.segmentation.scarunet import SCARBlock, SCARUNet, binarize
from angionav.segmentation.unet import UNet

__all__ = [
    "ASPP",
    "CoordAttention",
    "HybridLoss",
    "SCARBlock",
    "SCARUNet",
    "SimAM",
    "SqueezeExcitation",
    "UNet",
    "binarize",
    "focal_tversky_loss",
    "soft_dice_loss",
]
