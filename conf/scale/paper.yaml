# Paper scale (for a GPU): 512x512, U-Net widths (context tensor of 1024 channels), batch 16
name: paper
image_size: 512
crop_size: null
batch_size: 16
unet_width: 64
deeplab_encoder: resnet34
transunet: {resnet_layers: [3, 4, 9], resnet_channels: [256, 512, 1024], stem_channels: 64, norm_groups: 32,
            vit_depth: 12, vit_dim: 768, heads: 12, head_channels: 512, decoder_channels: [256, 128, 64, 16]}
swinunet: {embed_dim: 96, depths: [2, 2, 2, 2], num_heads: [3, 6, 12, 24], window_size: 8}
