# The paper's method: shortest path on -log p_ij, optional geometric priors as additive edge costs
name: gat
options:
  snap_tolerance_px: 15.0
  length_weight: 1.0        # x arc length / image diagonal (breaks ties between equally likely routes)
  curvature_weight: 0.0     # x theta_ij (rad)
  diameter_prior_weight: 0.0  # x |log(d_ij / median d)|
  smoothing_sigma_px: 2.0
