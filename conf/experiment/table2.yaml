# @package _global_
# Table II (SCAR-UNet ablations) at paper scale (512x512, U-Net widths, batch 16, 100 epochs): for a GPU.
#   python train.py experiment=table2 trainer=gpu data.root=/path/to/your/dataset
defaults:
  - override /data: arcade
  - override /scale: paper
  - override /trainer: gpu

ckpt_path: last
data:
  train_repeats: 6           # the paper augments each image-mask pair up to sixfold
  num_workers: 8
trainer:
  max_epochs: 100

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      model: scarunet
      ablation: "[],no_coordatt,no_simam,no_se,no_aspp,dice_only"
      seed: 0,1,2
  sweep:
    dir: runs/table2
    subdir: ${run_name}-${config_hash:}/seed${seed}
