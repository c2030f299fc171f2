seed: 0
num_threads: 2
ckpt_path: last
init_weights: models/arcade_scarunet
overwrite: false
checkpoint_every_n_steps: 100
ablations: {}
model_name: scarunet
run_name: scarunet_warm3
run_dir: null
callbacks: {}
paths:
  arcade: ../shared/data/arcade
  cimat80: ../shared/data/cimat_angios80
  cache: data/cache
graph:
  closing_shape: disk
  closing_radius: 1
  min_spur_length: 10.0
  cluster_max_length: 12.0
  skeleton_peel_px: 0.0
  patch_sizes:
  - 32
  - 64
  - 96
  encoder: resnet18
  spacing: pixels
scale:
  name: native
  image_size: null
  crop_size: 256
  batch_size: 4
  unet_width: 16
  deeplab_encoder: resnet18
  transunet:
    resnet_layers:
    - 2
    - 2
    - 2
    resnet_channels:
    - 128
    - 256
    - 512
    stem_channels: 32
    norm_groups: 16
    vit_depth: 4
    vit_dim: 256
    heads: 4
    head_channels: 128
    decoder_channels:
    - 128
    - 64
    - 32
    - 16
  swinunet:
    embed_dim: 64
    depths:
    - 2
    - 2
    - 2
    - 2
    num_heads:
    - 2
    - 4
    - 8
    - 16
    window_size: 8
data:
  augment:
    hflip: 0.5
    vflip: 0.5
    rotate90: 0.5
    brightness_contrast: 0.5
    blur: 0.2
    noise: 0.2
    gamma: 0.3
    zoom: 0.3
    shift: 0.3
    elastic: 0.1
    crop_resize: 0.3
  _target_: angionav.data.datamodule.SegmentationDataModule
  source: arcade
  root: ../shared/data/arcade
  image_size: null
  crop_size: 256
  batch_size: 4
  num_workers: 0
  train_repeats: 1
  seed: 0
  max_images:
    train: null
    val: 50
    test: null
  test_split: val
model:
  _target_: angionav.segmentation.scarunet.SCARUNet
  in_channels: 1
  out_channels: 1
  base_width: 16
  depth: 4
  use_coordatt: true
  use_simam: true
  use_se: true
  use_aspp: true
  aux: true
  aspp_rates:
  - 6
  - 12
  - 18
  se_reduction: 16
  coord_reduction: 32
task: segmentation
module:
  _target_: angionav.segmentation.module.SegmentationModule
  threshold: 0.5
  loss:
    _target_: angionav.segmentation.losses.HybridLoss
    w1: 1.0
    w2: 0.5
    w3: 1.0
    w4: 0.5
    alpha: 0.7
    beta: 0.3
    gamma: 0.75
    eps: 1.0
monitor: val/dice
monitor_mode: max
loss:
  _target_: angionav.segmentation.losses.HybridLoss
  w1: 1.0
  w2: 0.5
  w3: 1.0
  w4: 0.5
  alpha: 0.7
  beta: 0.3
  gamma: 0.75
  eps: 1.0
optimizer:
  _target_: torch.optim.AdamW
  _partial_: true
  lr: 0.001
  weight_decay: 0.0001
scheduler:
  _target_: angionav.optim.warmup_cosine
  _partial_: true
  warmup_fraction: 0.05
  min_lr_ratio: 0.01
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: -1
  max_steps: 3000
  precision: 32
  deterministic: true
  log_every_n_steps: 25
  enable_progress_bar: true
  enable_model_summary: false
  check_val_every_n_epoch: null
  num_sanity_val_steps: 0
  fast_dev_run: false
  limit_train_batches: null
  limit_val_batches: null
  gradient_clip_val: null
  val_check_interval: 250
logger:
  _target_: lightning.pytorch.loggers.CSVLogger
  name: csv
steps: 2500
commit: 950ee25
source_run: native_cpu/scarunet_warm3/seed0
