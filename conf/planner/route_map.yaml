# Least expected off-route length under a route map (angionav.reasoning.route_map): a U-Net reads the image, the
# mask and the geodesic distances from both points and marks the route; the search over (node, incoming edge)
# states pays 1 - p per skeleton pixel (the search of the graph's ceiling). Needs route_run (a task=route_map run)
name: route_map
options:
  snap_tolerance_px: 15.0
