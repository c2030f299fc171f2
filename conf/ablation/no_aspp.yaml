# @package _global_
# Table II: SCAR-UNet without aspp
model:
  use_aspp: false
ablations:
  aspp: false
