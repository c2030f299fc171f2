# Several runs at once on one machine through joblib: python train.py -m hydra/launcher=local_parallel ...
defaults:
  - joblib

n_jobs: 2
