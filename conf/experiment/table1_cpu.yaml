# @package _global_
# Table I at CPU scale on ARCADE (train -> val), one multirun, resumable: re-running the same command
# continues every unfinished row from its last.ckpt (ckpt_path=last) and skips finished ones.
#   python train.py experiment=table1_cpu            # then: python evaluate.py table=table1 runs='runs/table1_cpu/*/*'
defaults:
  - override /data: arcade
  - override /scale: cpu

ckpt_path: last
optimizer:
  lr: 3.0e-3                # the paper's 1e-4 suits 100 epochs; in 800 CPU steps it had not left the all-vessel
                             # start (ARCADE val Dice 0.08 at step 200), so CPU scale uses the demo's 3e-3
checkpoint_every_n_steps: 50
trainer:
  max_epochs: -1
  max_steps: 800             # same step budget per row; measured s/step at 256x256, batch 4, 2 cores: U-Net 1.3,
                             # SCAR-UNet 1.7, TransUNet 1.8, Swin-UNet 1.9 (~25 min); two runs side by side at
                             # num_threads=1 took ~3 s (Attention U-Net, SCAR-UNet) to ~4.5 s (TransUNet) per step,
                             # DeepLabv3+ ~6.5 s with three runs on the 2 cores
  check_val_every_n_epoch: null
  val_check_interval: 200
  log_every_n_steps: 25

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model: unet,attention_unet,deeplabv3plus,transunet,swinunet,scarunet
      seed: 0
  sweep:
    dir: runs/table1_cpu
    subdir: ${run_name}-${config_hash:}/seed${seed}
