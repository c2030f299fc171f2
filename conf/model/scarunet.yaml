# @package _global_
# SCAR-UNet; CPU-scale width by default, scale=paper sets base_width 64 (context tensor 1024 channels)
model_name: scarunet
model:
  _target_: angionav.segmentation.scarunet.SCARUNet
  in_channels: 1
  out_channels: 1
  base_width: ${scale.unet_width}
  depth: 4
  use_coordatt: true
  use_simam: true
  use_se: true
  use_aspp: true
  aux: true
  aspp_rates: [6, 12, 18]
  se_reduction: 16
  coord_reduction: 32
