# L = w1 Dice(main) + w2 FT(main) + w3 Dice(aux) + w4 FT(aux)   (paper eq. for L_total)
_target_: angionav.segmentation.losses.HybridLoss
w1: 1.0
w2: 0.5
w3: 1.0
w4: 0.5
alpha: 0.7                 # Focal Tversky weight on false positives
beta: 0.3                  # ... on false negatives
gamma: 0.75
eps: 1.0
