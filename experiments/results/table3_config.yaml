# Written by evaluate.py: rerun the command from the repository root to rebuild the table.
command: python evaluate.py table=table3
commit: 3fdd750
config:
  paths:
    arcade: ../shared/data/arcade
    cimat80: ../shared/data/cimat_angios80
    cache: data/cache
  graph:
    closing_shape: null
    closing_radius: null
    min_spur_length: null
    cluster_max_length: null
    skeleton_peel_px: null
    patch_sizes: null
    encoder: null
    spacing: null
    code_version: null
  closed_loop:
    cases: 40
    seed_start: 300000
    only_crossing: true
    planners:
    - dijkstra
    - heuristic
    - gat
    - gat_transitions
    - gat_ranked
    sanity:
    - ground_truth_route
    - never_rotate
    reasoning_run: models/phantom_gat
    planning_size: 512
    planner_options: {}
    tracker: models/tip_tracker
    seed: 0
    phantom_seed: null
    target_xy: null
    render_frames: 0
    frames_dir: outputs/closed_loop
    gif_every: 2
    sim:
      bend_deg: 45.0
      lookahead_mm: 2.0
      tip_slip: 0.1
      rotation_backlash_deg: 10.0
      rotation_noise_deg: 2.0
      initial_rotation_deg: 90.0
      start_mm: 2.0
      radius_mm: 0.18
    render:
      frame_rate_hz: 15.0
      size: 256
      difficulty: 0.5
      wire_attenuation: 0.35
      tip_attenuation: 0.9
      tip_marker_mm: 3.0
      min_radius_px: 0.8
    controller:
      advance_speed_mm_s: 15.0
      approach_speed_mm_s: 6.0
      retract_speed_mm_s: 20.0
      max_rotation_deg_s: 360.0
      kp: 8.0
      ki: 0.0
      kd: 0.05
      align_tol_deg: 5.0
      approach_px: 10.0
      pass_px: 6.0
      junction_reach_px: 5.0
      straight_deg: 12.0
      off_route_px: 5.0
      confirm_frames: 3
      retract_margin_mm: 3.0
      retry_aims:
      - side
      - straight
      - opposite
      - back
      - 135
      - 45
      - 225
      - 315
      lost_mm: 10.0
      arrive_px: 2.0
      stall_frames: 45
      stall_px: 1.0
      max_retract_mm: 80.0
      max_time_s: 60.0
      rotate: true
      anchor_junctions: true
      skeleton_off_route_px: 7.0
  runs: null
  table: table3
  name: null
  split: val
  checkpoint: best
  device: auto
  max_images: null
  data_override: {}
  out_dir: experiments/results
  fps:
    enabled: true
    warmup: 3
    repeats: 10
    rounds: 3
    reference: unet
  table3:
    cases:
      phantom: experiments/cases/phantom_crossings_test.jsonl
    planners:
    - dijkstra
    - heuristic
    - crossing_aware
    - gat
    - gat_transitions
    - gat_ranked
    - gat_verified
    sanity: true
    ceilings: true
    masks:
    - ground_truth
    reasoning_run: models/phantom_gat
    route_run: null
    segmentation_run: null
    arcade_root: ../shared/data/arcade
    max_cases: null
    all_routes: false
    diagnostics: false
    compare: {}
    planner_conf: conf/planner
    max_point_distance_px: 15.0
    graph:
      closing_shape: null
      closing_radius: null
      min_spur_length: null
      cluster_max_length: null
      skeleton_peel_px: null
      patch_sizes: null
      encoder: null
      spacing: null
      code_version: null
    tta: none
    gaps:
      enabled: true
  junctions:
    cases: experiments/cases/phantom_crossings_test.jsonl
    reasoning_run: models/phantom_gat
    max_images: null
    graph:
      closing_shape: null
      closing_radius: null
      min_spur_length: null
      cluster_max_length: null
      skeleton_peel_px: null
      patch_sizes: null
      encoder: null
      spacing: null
      code_version: null
