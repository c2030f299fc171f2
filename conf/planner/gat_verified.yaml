# The route verifier's choice among the k cheapest gat_transitions routes (k and the network: the reasoning
# model's route_verifier.pt, fitted with python -m angionav.evaluation.ranking_data --verifier)
name: gat_verified
options:
  snap_tolerance_px: 15.0
  edge_weight: 1.0          # x -log p_ij of each edge (of the gat_transitions candidates)
  length_weight: 1.0        # x arc length / image diagonal
  smoothing_sigma_px: 2.0
