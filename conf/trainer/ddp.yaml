# Lightning DDP; on CPU it uses the gloo backend (python train.py trainer=ddp trainer.devices=2)
defaults:
  - cpu
  - _self_
accelerator: auto
devices: 2
strategy: ddp
