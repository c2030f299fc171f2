# Shortest path by arc length on the skeleton graph (the paper's first baseline)
name: dijkstra
options:
  snap_tolerance_px: 15.0
  smoothing_sigma_px: 2.0
