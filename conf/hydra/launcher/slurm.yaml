# SLURM through submitit: python train.py -m hydra/launcher=slurm hydra.launcher.partition=<yours> experiment=table1 trainer=gpu
defaults:
  - submitit_slurm

timeout_min: 720
gpus_per_node: 1
tasks_per_node: 1
cpus_per_task: 8
mem_gb: 32
nodes: 1
