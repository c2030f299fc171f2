# @package _global_
# Attention U-Net (Oktay et al. 2018, MONAI) with SCAR-UNet's widths
model_name: attention_unet
model:
  _target_: angionav.segmentation.baselines.attention_unet
  in_channels: 1
  out_channels: 1
  base_width: ${scale.unet_width}
  depth: 4
