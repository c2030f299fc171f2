# @package _global_
# Table II "w/o Hybrid Loss (Dice only)": the Focal Tversky terms are switched off
loss:
  w2: 0.0
  w4: 0.0
ablations:
  hybrid_loss: false
