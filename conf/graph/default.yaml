# Graph construction (angionav.graph): mask -> closing -> skeleton -> spur pruning -> key nodes and edges.
# The graph group of train.py (task=graph: data.graph) and figures.py: python train.py task=graph graph.closing_radius=3
# Values equal angionav.graph.dataset.DEFAULT_GRAPH_CFG (a test keeps them equal); types and ranges are checked
# against angionav.settings.GraphSchema. Any change changes the graph cache hash (with the code's CODE_VERSION).
closing_shape: disk          # structuring element K of the closing: disk | square
closing_radius: 1            # px; 0 disables the closing
min_spur_length: 10.0        # L_min, px: endpoint branches shorter than this (degree-2 inner pixels) are pruned
cluster_max_length: 12.0     # px: junctions joined by an edge at most this long form one junction group
skeleton_peel_px: 0.0        # px: trace the skeleton without this rim of the wide vessels (where a 3 px disk fits), so a
                             # thin vessel 1-2 px beside one keeps its own centreline; 0: the closed mask as it is.
                             # models/phantom_gat plans with 1 (its planning_graph.json)
patch_sizes: [32, 64, 96]    # node patch sides, px
encoder: resnet18            # patch encoder: resnet18 | segmentation | none (cached datasets: resnet18 | none)
spacing: pixels              # pixels: lengths in px for every source | sample: mm where the source knows it
