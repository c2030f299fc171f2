# @package _global_
# Table II: SCAR-UNet without simam
model:
  use_simam: false
ablations:
  simam: false
