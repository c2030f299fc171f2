# @package _global_
# Table II: SCAR-UNet without se
model:
  use_se: false
ablations:
  se: false
