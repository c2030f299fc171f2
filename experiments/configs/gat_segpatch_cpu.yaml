seed: 0
num_threads: 1
ckpt_path: null
init_weights: null
overwrite: false
checkpoint_every_n_steps: 50
ablations: {}
model_name: gat
run_name: gat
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
  _target_: angionav.reasoning.datamodule.GraphDataModule
  source: phantom
  cache_root: data/cache
  data_root: null
  num_samples:
    train: 4000
    val: 40
  seed: 0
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
  patch_encoder: segmentation
  patch_weights: models/phantom_scarunet512
  features:
    use_geometry: true
    use_patches: true
  batch_size: 8
  num_workers: 0
  build_workers: 1
  phantom: {}
  predicted_masks:
    num_samples:
      train: 0
      val: 0
    seed: 4000
    segmentation_run: null
    gaps: {}
model:
  _target_: angionav.reasoning.gat.GATReasoner
  in_dim: -1
  hidden: 64
  heads: 4
  layers: 3
  dropout: 0.1
  conv: gat
  negative_slope: 0.2
  num_node_types: 4
  pair_geometry: true
features:
  use_geometry: true
  use_patches: true
task: graph
module:
  _target_: angionav.reasoning.module.GraphReasoningModule
  edge_weight: 1.0
  transition_weight: 1.0
  node_type_weight: 0.5
  num_node_types: 4
monitor: val/transition_acc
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
  max_epochs: 30
  max_steps: -1
  precision: 32
  deterministic: true
  log_every_n_steps: 50
  enable_progress_bar: false
  enable_model_summary: false
  check_val_every_n_epoch: 1
  num_sanity_val_steps: 0
  fast_dev_run: false
  limit_train_batches: null
  limit_val_batches: null
  gradient_clip_val: null
logger:
  _target_: lightning.pytorch.loggers.CSVLogger
  name: csv
