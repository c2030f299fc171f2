# @package _global_
task: segmentation
module:
  _target_: angionav.segmentation.module.SegmentationModule
  threshold: 0.5           # tau: mask = prob >= tau
  loss: ${loss}
monitor: val/dice
monitor_mode: max
