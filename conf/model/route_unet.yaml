# @package _global_
# The route-map network: a U-Net over (image, mask, geodesic distance from source, from target)
model_name: route_unet
model:
  _target_: angionav.segmentation.unet.UNet
  in_channels: 4
  out_channels: 1
  base_width: 12
  depth: 5                 # bottleneck at 1/32: a receptive field that spans most of a 256 px input
