# Native scale: images at their own pixel size (ARCADE 512x512), no down-scaling. Training sees random
# crop_size crops; validation, test and the pipeline see whole images (the networks are fully convolutional,
# an image side must be a multiple of 2**depth = 16, which 512 is). Widths as the CPU scale.
name: native
image_size: null             # null = the image's own size
crop_size: 256
batch_size: 4
unet_width: 16
deeplab_encoder: resnet18
transunet: {resnet_layers: [2, 2, 2], resnet_channels: [128, 256, 512], stem_channels: 32, norm_groups: 16,
            vit_depth: 4, vit_dim: 256, heads: 4, head_channels: 128, decoder_channels: [128, 64, 32, 16]}
swinunet: {embed_dim: 64, depths: [2, 2, 2, 2], num_heads: [2, 4, 8, 16], window_size: 8}
