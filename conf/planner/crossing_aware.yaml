# Search over (junction, incoming edge) states on crossing-aware clusters (graph.crossings): long bridges of
# shallow crossings and merged bands joined into one cluster, arms paired into through-paths by a maximum-weight
# matching on direction and width continuity; leaving a crossing by a non-partner arm costs crossing_penalty.
# Cluster settings chosen on phantom training seeds 0-59 (82 crossing cases), never on the held-out seeds.
name: crossing_aware
options:
  snap_tolerance_px: 15.0
  length_weight: 1.0          # x arc length / image diagonal
  crossing_penalty: 2.0       # in image diagonals of length
  pairing_straight_deg: 30.0  # largest turn of a through-path
  band_min_length: 0.7        # bridges longer than this x the widest arm must be wider than it to merge
  smoothing_sigma_px: 2.0
