seed: 0
num_threads: 1
ckpt_path: null
overwrite: false
checkpoint_every_n_steps: 50
ablations: {}
model_name: scarunet
run_name: scarunet
run_dir: runs/ship/phantom_segmentation
callbacks: {}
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
  _target_: angionav.demo.GeneratedOnceDataModule
  source: phantom
  root: null
  image_size: 128
  crop_size: null
  batch_size: 4
  num_workers: 0
  train_repeats: 1
  seed: 0
  num_samples:
    train: 48
    val: 8
    test: 16
  phantom:
    detector_size_mm: 170.0
    source_detector_mm: 1100.0
    source_isocentre_mm: 750.0
    primary_angle_deg:
    - -40.0
    - 55.0
    secondary_angle_deg:
    - -35.0
    - 35.0
    standard_views: true
    view_jitter_deg: 10.0
    pan_fraction: 0.08
    trees:
    - left
    - right
    tree_probabilities:
    - 0.65
    - 0.35
    length_scale: 1.0
    tortuosity: 1.0
    difficulty: 0.2
    contrast_per_mm: null
    noise_poisson: null
    noise_gaussian: null
    blur_sigma_px: null
    background_texture: null
    vignetting: 0.25
    catheter: true
    border_px: 6
model:
  _target_: angionav.segmentation.scarunet.SCARUNet
  in_channels: 1
  out_channels: 1
  base_width: 8
  depth: 3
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
  lr: 0.003
  weight_decay: 0.0001
scheduler:
  _target_: angionav.optim.warmup_cosine
  _partial_: true
  warmup_fraction: 0.05
  min_lr_ratio: 0.01
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 60
  max_steps: -1
  precision: 32
  deterministic: true
  log_every_n_steps: 5
  enable_progress_bar: false
  enable_model_summary: false
  check_val_every_n_epoch: 1
  num_sanity_val_steps: 0
  fast_dev_run: false
  limit_train_batches: null
  limit_val_batches: null
  gradient_clip_val: null
  max_time: 00:00:12:00
logger:
  _target_: lightning.pytorch.loggers.CSVLogger
  name: csv
steps: 408
commit: 7b1a2e3+dirty
source_run: ship/phantom_segmentation
