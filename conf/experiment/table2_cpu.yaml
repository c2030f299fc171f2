# @package _global_
# Table II (SCAR-UNet ablations) at CPU scale on ARCADE (train -> val), one multirun, resumable: re-running the same command
# continues every unfinished row from its last.ckpt (ckpt_path=last) and skips finished ones.
#   python train.py experiment=table2_cpu            # seeds 0-2; then: python evaluate.py table=table2 runs='runs/table2_cpu/*/*'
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
  max_steps: 200             # six rows share one 2-core CPU budget with Table I: 200 steps each (~6 min per row at
                             # ~1.7 s per step, 256x256, batch 4); the full row is its own 200-step run, so Table II
                             # compares equal budgets (Table I's 800-step SCAR-UNet row is not reused)
  check_val_every_n_epoch: null
  val_check_interval: 100
  log_every_n_steps: 25

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model: scarunet
      ablation: "[],no_coordatt,no_simam,no_se,no_aspp,dice_only"
      seed: 0,1,2
  sweep:
    dir: runs/table2_cpu
    subdir: ${run_name}-${config_hash:}/seed${seed}
