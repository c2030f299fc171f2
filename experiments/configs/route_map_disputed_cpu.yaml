seed: 0
num_threads: 2
ckpt_path: null
init_weights: runs/route_map/phantom/route_unet-e069951a/seed0
overwrite: false
checkpoint_every_n_steps: 50
ablations: {}
model_name: route_unet
run_name: route_unet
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
  patch_sizes:
  - 32
  - 64
  - 96
  encoder: resnet18
  spacing: pixels
scale:
  name: cpu
  image_size: 256
  crop_size: null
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
  _target_: angionav.reasoning.route_training.RouteMapDataModule
  source: phantom
  cache_root: data/cache
  num_samples:
    train: 1500
    val: 30
  seed: 0
  size: 256
  batch_size: 8
  num_workers: 0
  build_workers: 1
  phantom: {}
model:
  _target_: angionav.segmentation.unet.UNet
  in_channels: 4
  out_channels: 1
  base_width: 12
  depth: 5
task: route_map
module:
  _target_: angionav.reasoning.route_training.RouteMapModule
  dice_weight: 1.0
  augment: true
  disputed_weight: 5
monitor: val/route_dice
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
  max_epochs: 10
  max_steps: 800
  precision: 32
  deterministic: true
  log_every_n_steps: 25
  enable_progress_bar: false
  enable_model_summary: false
  check_val_every_n_epoch: 1
  num_sanity_val_steps: 0
  fast_dev_run: false
  limit_train_batches: null
  limit_val_batches: null
  gradient_clip_val: null
  val_check_interval: 200
logger:
  _target_: lightning.pytorch.loggers.CSVLogger
  name: csv
