# Offline by default: no network is needed; sync later with `wandb sync <run_dir>/wandb/offline-run-*`
_target_: lightning.pytorch.loggers.WandbLogger
project: angionav
name: ${run_name}
offline: true
