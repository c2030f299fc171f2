# Evaluation entry config: rebuild each run from its own saved config, score one split, write a table.
#   python evaluate.py table=table1 runs='runs/table1_cpu/*/*'
#   python evaluate.py table=table2 runs='runs/table2_cpu/*/*'
#   python evaluate.py table=sweep  runs=runs/loss_sweep_cpu
#   python evaluate.py table=table3     (phantom crossing cases, ground-truth masks, the shipped phantom GAT)
#   python evaluate.py table=table3 table3.masks=[ground_truth,predicted] table3.segmentation_run=RUN [+table3.cases.arcade=FILE]
#   python evaluate.py table=junctions  (configuration accuracy and crossing precision / recall of the scorers)
# Writes <out_dir>/<name or table>.csv and .tex (booktabs); table3 also <name>_cases.csv (per case) and
# <name>_config.yaml (the command and this resolved config).
defaults:
  - paths: default         # data roots (conf/paths/)
  - graph: inherit         # graph options over each reasoning run's own (null: the run's value)
  - closed_loop: default   # table=closed_loop settings (conf/closed_loop/)
  - _self_

runs: null                 # run dirs, globs or sweep dirs: one string or a list [a,b]
table: table1              # table1 | table2 | sweep | table3 | junctions | closed_loop
name: null                 # output file stem; null: the table name
split: val                 # val | test (a datamodule's test may be another split: ARCADE's is val)
checkpoint: best           # best | last | a path to a .ckpt
device: auto               # auto (cuda if available) | cpu | cuda; FPS is measured on it too
max_images: null           # score only the first N images of the split
data_override: {}          # merged into every run's data config, e.g. +data_override.root=../shared/data/arcade
out_dir: experiments/results
fps:
  enabled: true
  warmup: 3
  repeats: 10
  rounds: 3                # interleaved rounds over all models; each model keeps its median round
  reference: unet          # run_name the FPS ratio is taken against
table3:                    # table=table3: arguments of angionav.evaluation.table3.evaluate_table3
  cases:                   # dataset name -> JSON Lines case file (angionav.planning.cases), or
                           # phantom-seeds:FIRST:COUNT (the crossing cases of those seeds, e.g. training seeds 0:60)
    phantom: experiments/cases/phantom_crossings_test.jsonl   # 301 held-out crossing cases (seeds 200000..)
  planners: [dijkstra, heuristic, crossing_aware, gat, gat_transitions, gat_ranked, gat_verified]
  sanity: true             # rows true_route, straight_line, random_walk (the metric separates)
  ceilings: true           # rows ceiling_node, ceiling_state, ceiling_crossing (uncapped, per graph representation)
  masks: [ground_truth]    # ground_truth: planning alone; predicted: the whole pipeline (needs segmentation_run)
  reasoning_run: models/phantom_gat   # trained GAT run or shipped model (the gat planners)
  route_run: null          # a task=route_map run directory, for planner route_map (+ to table3.planners)
  segmentation_run: null   # trained segmentation run directory (masks=predicted), or one per dataset:
                           # 'table3.segmentation_run={phantom: RUN, arcade: RUN}'
  arcade_root: ${paths.arcade}
  max_cases: null          # only the first N cases of each file
  all_routes: false        # also rows over every case, apparent crossing or not (variant "all routes")
  diagnostics: false       # also rows: gat planners on ground-truth labels (given masks)
  compare: {}              # label -> another reasoning run, scored with the gat planners (e.g. {gcn: RUN})
  planner_conf: conf/planner   # folder of <planner>.yaml whose options go to the planners (as plan.py)
  max_point_distance_px: 15.0  # as plan.py: a source/target farther from the mask fails the case
  graph: ${graph}          # the graph group: settings over the reasoning run's (null keys: the run's), as plan.py
  tta: none                # predicted masks: the segmenter's test-time augmentation, as plan.py's tta (none | flips | dihedral)
  gaps: {enabled: true}    # as plan.py's gaps (unset keys: GapSettings' defaults, which are plan.yaml's); they act on
                           # predicted masks only (gaps.given_masks false); null: off (the tables before 2026-12-24)

junctions:                 # table=junctions: arguments of angionav.evaluation.junction_eval.evaluate_junctions
  cases: ${table3.cases.phantom}      # phantom case file (its images' graphs) or phantom-seeds:FIRST:COUNT
  reasoning_run: ${table3.reasoning_run}
  max_images: null         # only the first N images
  graph: ${graph}          # as table3.graph

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  job:
    name: evaluate  # the job's log file is evaluate.log, whichever script started it
    chdir: false
