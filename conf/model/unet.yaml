# @package _global_
# Plain U-Net with SCAR-UNet's widths
model_name: unet
model:
  _target_: angionav.segmentation.unet.UNet
  in_channels: 1
  out_channels: 1
  base_width: ${scale.unet_width}
  depth: 4
