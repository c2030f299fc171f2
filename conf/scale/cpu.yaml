# CPU scale: what 2 cores train in minutes (base width 16 at 256x256 is ~1.3 s per batch of 4)
name: cpu
image_size: 256
batch_size: 4
unet_width: 16
