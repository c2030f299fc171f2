# @package _global_
# TransUNet (Chen et al. 2021): R50-ViT hybrid encoder from timm parts, cascaded upsampler; sizes from conf/scale
model_name: transunet
model:
  _target_: angionav.segmentation.transunet.TransUNet
  in_channels: 1
  out_channels: 1
  img_size: ${scale.image_size}
  weights_path: null        # local timm R50-ViT hybrid checkpoint (nothing is downloaded)
  resnet_layers: ${scale.transunet.resnet_layers}
  resnet_channels: ${scale.transunet.resnet_channels}
  stem_channels: ${scale.transunet.stem_channels}
  norm_groups: ${scale.transunet.norm_groups}
  vit_depth: ${scale.transunet.vit_depth}
  vit_dim: ${scale.transunet.vit_dim}
  heads: ${scale.transunet.heads}
  head_channels: ${scale.transunet.head_channels}
  decoder_channels: ${scale.transunet.decoder_channels}
