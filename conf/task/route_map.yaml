# @package _global_
# Route maps: a U-Net marks the route between two points from the image, the mask and geodesic distances
# (angionav.reasoning.route_map): python train.py task=route_map
defaults:
  - override /data: route_phantom
  - override /model: route_unet
task: route_map
module:
  _target_: angionav.reasoning.route_training.RouteMapModule
  dice_weight: 1.0          # x soft Dice of the route's cover, besides BCE over the mask's pixels
  augment: true             # the eight symmetries of the square on training batches
  disputed_weight: 1.0      # BCE weight of the pixels where the cover and the shortest paths disagree (1: none)
monitor: val/route_dice
monitor_mode: max
