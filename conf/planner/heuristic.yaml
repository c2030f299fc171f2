# Explicit rules at every junction group: direction continuity, diameter consistency, and the crossing test
# (4 external edges pairing into two near-straight continuations: never turn there). Weights chosen on
# phantom validation seeds (50000+), never on the evaluation seeds.
name: heuristic
options:
  snap_tolerance_px: 15.0
  length_weight: 1.0        # x arc length / image diagonal
  angle_weight: 0.25        # per radian of turn
  diameter_weight: 2.0      # per unit |log(d_a / d_b)|
  straight_deg: 40.0        # largest turn that counts as straight on in the crossing test
  smoothing_sigma_px: 2.0
