# @package _global_
# No auxiliary head: its loss terms (w3, w4) have nothing to act on
model:
  aux: false
ablations:
  aux: false
