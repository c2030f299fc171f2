# @package _global_
# Optuna (TPE) search over the hybrid-loss weights and the learning rate, maximising val/dice:
#   python train.py hparams_search=scarunet_optuna data=arcade
defaults:
  - override /hydra/sweeper: optuna

hydra:
  mode: MULTIRUN
  sweeper:
    direction: maximize
    study_name: scarunet_hybrid_loss
    storage: null
    n_trials: 20
    n_jobs: 1
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 0
    params:
      loss.w2: interval(0.0, 1.0)
      loss.w4: interval(0.0, 1.0)
      optimizer.lr: tag(log, interval(1e-5, 1e-3))
  sweep:
    dir: runs/optuna/${hydra:runtime.choices.data}
    subdir: trial${hydra:job.num}
