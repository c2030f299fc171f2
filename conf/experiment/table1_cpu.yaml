# @package _global_
# Table I at CPU scale on ARCADE (train -> val), one multirun, resumable: re-running the same command
# continues every unfinished row from its last.ckpt (ckpt_path=last) and skips finished ones.
#   python train.py experiment=table1_cpu            # then: python evaluate.py table=table1 runs='runs/table1_cpu/*/*'
defaults:
  - override /data: arcade
  - override /scale: cpu

ckpt_path: last
checkpoint_every_n_steps: 50
trainer:
  max_epochs: -1
  max_steps: 1000            # ~25 min per row on 2 cores for the U-Net family at 256x256, batch 4
  check_val_every_n_epoch: null
  val_check_interval: 250
  log_every_n_steps: 25

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model: unet,attention_unet,deeplabv3plus,transunet,swinunet,scarunet
      seed: 0
  sweep:
    dir: runs/table1_cpu
    subdir: ${run_name}/seed${seed}
