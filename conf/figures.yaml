# Figure data for notebooks/: the notebooks read only what this writes (and experiments/results/).
#   python figures.py                                   # every bundle below, into experiments/figure_data/
#   python figures.py segmentation.runs='runs/table2_cpu/*/*' routes.enabled=false
# Bundles hold image pixels (ARCADE may not be redistributed): experiments/figure_data/ is not committed.
defaults:
  - paths: default         # data roots (conf/paths/)
  - graph: default         # graph construction of the graphs bundle (conf/graph/): graph.closing_radius=3
  - _self_

out_dir: experiments/figure_data
device: cpu
arcade_root: ${paths.arcade}
segmentation:              # qualitative segmentation comparison
  enabled: true
  runs: runs/table1_cpu/*/seed0    # run dirs, globs or sweeps: one prediction column per run
  checkpoint: best
  n_images: 4
  images:                  # bundle name -> image source: split (the first images of each run's val split) | phantom
    arcade: split
    phantom: phantom       # phantom test seeds at the runs' input size (ARCADE-trained models on synthetic images)
graphs:                    # ground-truth-mask vessel graphs with bifurcations vs apparent crossings
  enabled: true
  datasets: [phantom, arcade]
  n_images: 3
  scan_images: 40          # keep the n_images of the first 40 with the most crossing nodes (null: the first n_images)
  phantom_size: 512
  graph_kwargs:            # arguments of angionav.graph.build_vessel_graph, from the graph group
    closing_radius: ${graph.closing_radius}
    closing_shape: ${graph.closing_shape}
    min_spur_length: ${graph.min_spur_length}
    cluster_max_length: ${graph.cluster_max_length}
routes:                    # the paper's Fig. 3(a): planners side by side on apparent-crossing cases
  enabled: true
  cases:
    phantom: experiments/cases/phantom_test.jsonl
    arcade: experiments/cases/arcade_val.jsonl
  planners: [dijkstra, heuristic, gat, gat_transitions]
  planner_conf: conf/planner     # each planner's options, as Table III used them
  reasoning_run: models/phantom_gat
  n_cases: 4
  scan_cases: 60           # crossing cases planned to choose from (null: all)
  select: disagree         # disagree: first cases where the planners' outcomes differ | first

hydra:
  run:
    dir: outputs/figures/${now:%Y-%m-%d_%H-%M-%S}
  job:
    name: figures  # the job's log file is figures.log, whichever script started it
    chdir: false
