# Search over (junction group, incoming edge) states with -log continuation costs: a route passes a
# crossing straight on and never switches vessel there
name: gat_transitions
options:
  snap_tolerance_px: 15.0
  edge_weight: 1.0          # x -log p_ij of each edge
  length_weight: 1.0        # x arc length / image diagonal
  smoothing_sigma_px: 2.0
