# plan.py's graph options: null takes the reasoning run's value (its graphs were built so), or the default of
# conf/graph/default.yaml when there is no reasoning run. Set any key to override: graph.closing_radius=3.
closing_shape: null
closing_radius: null
min_spur_length: null
cluster_max_length: null
skeleton_peel_px: null
patch_sizes: null
encoder: null
spacing: null
code_version: null
