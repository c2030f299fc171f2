# Training entry config: python train.py [group=choice ...] [key=value ...]
defaults:
  - _self_                 # first, so that experiment/ and hparams_search/ override the values below
  - paths: default         # data roots (conf/paths/)
  - graph: default         # graph construction (conf/graph/), used by task=graph: graph.closing_radius=3
  - scale: cpu
  - data: phantom
  - model: scarunet
  - task: segmentation
  - loss: hybrid
  - optimizer: adamw
  - scheduler: warmup_cosine
  - trainer: cpu
  - logger: csv
  - ablation: []
  - optional experiment: null
  - optional hparams_search: null

seed: 0
num_threads: null          # torch threads; null keeps torch's default
ckpt_path: null            # "last" resumes this run directory's checkpoints/last.ckpt
init_weights: null         # warm start: network weights of a run folder or a shipped model (models/arcade_scarunet)
overwrite: false           # true: train again over a finished (done.yaml) or unfinished run in the same folder
checkpoint_every_n_steps: 50
ablations: {}              # filled by conf/ablation/*: component -> false when switched off
model_name: ???              # set by conf/model/*
run_name: ${run_name:${model_name},${ablations}}
run_dir: null              # set only when composing without Hydra's runtime (tests)
callbacks: {}

hydra:
  run:
    dir: runs/${task}/${data.source}/${run_name}-${config_hash:}/seed${seed}
  sweep:
    dir: runs/multirun/${task}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${run_name}-${config_hash:}/seed${seed}/${hydra:job.num}
  job:
    name: train  # the job's log file is train.log, whichever script started it
    chdir: false
