# @package _global_
# DeepLabv3+ (segmentation-models-pytorch), built without downloading weights;
# encoder_weights_path loads a local encoder state dict (a clear error names a missing file)
model_name: deeplabv3plus
model:
  _target_: angionav.segmentation.baselines.deeplabv3plus
  in_channels: 1
  out_channels: 1
  encoder_name: ${scale.deeplab_encoder}
  encoder_weights_path: null
