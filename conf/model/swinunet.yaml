# @package _global_
# Swin-UNet (Cao et al. 2022): pure Swin U-shape from timm stages; window 8 divides every stage grid at 256 and 512
model_name: swinunet
model:
  _target_: angionav.segmentation.swinunet.SwinUNet
  in_channels: 1
  out_channels: 1
  img_size: ${scale.image_size}
  patch_size: 4
  embed_dim: ${scale.swinunet.embed_dim}
  depths: ${scale.swinunet.depths}
  num_heads: ${scale.swinunet.num_heads}
  window_size: ${scale.swinunet.window_size}
