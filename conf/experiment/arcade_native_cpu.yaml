# @package _global_
# SCAR-UNet on ARCADE at native resolution (512x512, no down-scaling), CPU scale: random 256x256 training crops
# (scale=native sets the crop), whole-image validation on the first 50 val images for model selection (all 200
# are scored afterwards with evaluate.py / the model card), the paper's hybrid loss.
#   python train.py experiment=arcade_native_cpu [trainer.max_steps=...] [num_threads=2]
defaults:
  - override /data: arcade
  - override /scale: native
  - override /model: scarunet

ckpt_path: last
optimizer:
  lr: 3.0e-3                 # as table1_cpu: the paper's 1e-4 is for 100 GPU epochs
checkpoint_every_n_steps: 100
data:
  max_images: {train: null, val: 50, test: null}
trainer:
  max_epochs: -1
  max_steps: 2000
  check_val_every_n_epoch: null
  val_check_interval: 250
  log_every_n_steps: 25

hydra:
  run:
    dir: runs/native_cpu/${run_name}/seed${seed}
