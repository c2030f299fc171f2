# Graph construction (angionav.graph): mask -> closing -> skeleton -> spur pruning -> key nodes and edges.
# Any change here changes the cache hash of angionav.graph.dataset.VesselGraphDataset (with code_version).
closing_shape: disk          # structuring element K of the closing: disk | square
closing_radius: 1            # px; 0 disables the closing
min_spur_length: 10.0        # L_min, px: endpoint branches shorter than this (degree-2 inner pixels) are pruned
cluster_max_length: 12.0     # px: junctions joined by an edge at most this long form one junction group
patch_sizes: [32, 64, 96]    # node patch sides, px
encoder: resnet18            # patch encoder: resnet18 | segmentation | none (cached datasets: resnet18 | none)
spacing: pixels              # pixels: lengths in px for every source | sample: mm where the source knows it
code_version: graph-v4       # mirrors angionav.graph.dataset.CODE_VERSION; bump to invalidate caches
