# Paper scale (for a GPU): 512x512, U-Net widths (context tensor of 1024 channels), batch 16
name: paper
image_size: 512
batch_size: 16
unet_width: 64
