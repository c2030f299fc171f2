# CPU scale: what 2 cores train in minutes (base width 16 at 256x256 is ~1.3 s per batch of 4)
name: cpu
image_size: 256
crop_size: null             # train on whole (resized) images
batch_size: 4
unet_width: 16
deeplab_encoder: resnet18
transunet: {resnet_layers: [2, 2, 2], resnet_channels: [128, 256, 512], stem_channels: 32, norm_groups: 16,
            vit_depth: 4, vit_dim: 256, heads: 4, head_channels: 128, decoder_channels: [128, 64, 32, 16]}
swinunet: {embed_dim: 64, depths: [2, 2, 2, 2], num_heads: [2, 4, 8, 16], window_size: 8}
