# @package _global_
# Table II: SCAR-UNet without coordatt
model:
  use_coordatt: false
ablations:
  coordatt: false
