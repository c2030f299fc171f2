# Plan a guidewire route on one angiogram:
#   python plan.py image=<file> source=[x,y] target=[x,y]
# or on many (the cases format of angionav.planning.cases: one JSON object per line,
# {"id": ..., "image": ..., "source": [x, y], "target": [x, y], "mask": ..., "spacing": ..., "via": ...}, paths relative
# to the cases file; "phantom:<seed>" and "arcade:<split>/<name>" images are built in):
#   python plan.py cases=<file.jsonl>
# Points are image pixels, x = column, y = row. Errors print one line to stderr and exit with status 2.
# Every key is typed and range-checked against angionav.settings.PlanSchema: an unknown key (with or without
# +) or a wrong value is a one-line error.
defaults:
  - planner: gat_verified     # conf/planner/: dijkstra | heuristic | gat | gat_transitions | gat_ranked |
                              # gat_verified | crossing_aware | route_map (name + options)
  - graph: inherit            # conf/graph/: inherit (the reasoning run's settings) | default; graph.closing_radius=3
  - paths: default            # conf/paths/: data roots
  - _self_

image: null                 # PNG, JPEG, TIFF (8/16 bit) or DICOM (XA multi-frame too)
source: null                # [x, y]
target: null                # [x, y]
via: null                   # [[x, y], ...]: points the route must pass, in order (one image=; a cases file gives
                            # each case's "via"), e.g. a point on the vessel meant before a target that lies where
                            # two vessels overlap in 2D
mask: null                  # optional vessel mask file (same size as the image): replaces segmentation
frame: null                 # frame of a multi-frame DICOM/TIFF; null picks the darkest (most contrast) frame
spacing: null               # [s_row, s_col] mm per pixel; null reads the DICOM header (else lengths in pixels)
cases: null                 # JSONL cases file: batch mode
use_case_masks: true        # batch: a case's mask (its "mask" file, or a built-in image's ground truth) replaces
                            # segmentation; false segments every image
arcade_root: ${paths.arcade}  # where "arcade:" cases are read from
out_dir: outputs/plan       # overlay PNGs and JSON records go here

segmentation_run: models/arcade_scarunet   # shipped model folder, run directory or .ckpt: the ARCADE SCAR-UNet
                            # (native 512 px) for real angiograms; models/phantom_scarunet for phantom images;
                            # null: every case brings a mask
reasoning_run: models/phantom_gat         # the gat planners' GAT: shipped model folder, run directory or .ckpt;
                            # the shipped one is trained on 512 px phantom graphs (no ARCADE GAT is shipped)
route_run: null              # the route_map planner's U-Net: a task=route_map run directory (none is shipped:
                            # python train.py task=route_map ..., see the README's Table III notes)
patch_weights: null         # local ResNet-18 weights for the patch embedder, when the reasoning run used them
device: cpu                 # cpu | cuda | auto
threshold: null             # in (0, 1): mask = prob >= threshold; null: the segmentation run's own
input_size: null            # model grid side (a multiple of the model's divisor); null: the run's training size
max_point_distance_px: 15.0 # source/target may lie at most this far from the vessel mask (image pixels);
                            # it replaces planner.options.snap_tolerance_px, which counts model-grid pixels
uncertain_margin: 0.15      # in [0, 0.5]: flag a crossing whose probability is within this of 0.5
max_image_pixels: 50000000  # largest width x height decoded (checked from the header first), image and mask
tile_size: null             # null: whole-image segmentation; else Gaussian-blended tiles of this side (model grid)
runtime: torch              # torch | onnxruntime (CPU, about 2x faster: the model folder's model.onnx; 'bench' extra)
tta: none                   # segmentation test-time augmentation: none | flips (4 passes) | dihedral (8 passes)
gaps:                       # routes over a broken mask (angionav.graph.gaps); lengths in image pixels
  enabled: true             # gap edges: minimal paths on -log p between skeleton endpoints and other mask pieces
  extend_points: true       # a source/target off the mask (> max_point_distance_px) is joined within reach_px
  extend_near_px: 3.0       # also extend a point farther than this (px) from the mask, within max_point_distance_px (0: off, snapped)
  given_masks: false        # also repair a given mask= (Sato vesselness stands in for the model's probabilities)
  max_gap_px: 60.0          # longest off-mask stretch of a gap edge
  min_gap_prob: 0.01        # least mean vessel probability over a gap edge's off-mask pixels
  reach_px: 150.0           # farthest a source/target may lie from the mask and still be connected
  min_point_prob: 0.01      # least mean vessel probability over an extension's off-mask pixels
  connect_px: 150.0         # source and target still on different mask pieces: join the two pieces by a minimal path this long at most (0: off)
  vesselness_weight: 1.5    # where the mask does not carry the route: repair paths follow max(p, w * Sato vesselness of the image) (0: the model's p alone)
  # max_gap_px, min_gap_prob, reach_px, connect_px, vesselness_weight chosen on 190 ARCADE *train* routes (README)
  same_piece_detour: 0.0    # also bridge a skeleton endpoint to its own mask piece where the way round inside the mask is longer than this x the straight distance + 20 px (0: off)
  same_piece_min_prob: 0.1  # least mean vessel probability over such a bridge's off-mask pixels
  cost_factor: 3.0          # the planners pay this many times the length of a gap edge or extension

hydra:
  run:
    dir: ${out_dir}
  output_subdir: .hydra
  job:
    name: plan  # the job's log file is plan.log, whichever script started it
    chdir: false
