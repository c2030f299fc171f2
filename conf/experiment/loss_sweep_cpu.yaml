# @package _global_
# Sweep of the hybrid loss's Focal Tversky weights (main w2, auxiliary w4), SCAR-UNet on ARCADE (train -> val).
# As in the paper (w2 = w4 = 0.5) the auxiliary weight follows the main one. Screening scale: 128x128, so the
# three points together cost about what one 256 px Table II row does (200 steps each, ~3 min on 2 cores):
#   python train.py experiment=loss_sweep_cpu
#   python evaluate.py table=sweep runs=runs/loss_sweep_cpu name=loss_sweep_cpu
# A full grid over both weights: python train.py experiment=loss_sweep_cpu loss.w2=0.25,0.5,1.0 loss.w4=0.25,0.5,1.0
defaults:
  - override /data: arcade
  - override /scale: cpu

ckpt_path: last
scale:
  image_size: 128
optimizer:
  lr: 3.0e-3                # the paper's 1e-4 suits 100 epochs; in 800 CPU steps it had not left the all-vessel
                             # start (ARCADE val Dice 0.08 at step 200), so CPU scale uses the demo's 3e-3
loss:
  w4: ${loss.w2}
checkpoint_every_n_steps: 50
trainer:
  max_epochs: -1
  max_steps: 200             # Table II's step budget
  check_val_every_n_epoch: null
  val_check_interval: 100
  log_every_n_steps: 25

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      loss.w2: 0.25,0.5,1.0
  sweep:
    dir: runs/loss_sweep_cpu
    subdir: w2=${loss.w2}_w4=${loss.w4}
