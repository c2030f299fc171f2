# Closed loop in simulation (evaluate.py table=closed_loop): angionav.evaluation.closed_loop.run_closed_loop's
# arguments. Pixel values are at render.size; see angionav/sim/{wire,frames,controller}.py for what each does.
cases: 40                  # held-out phantom cases (one per seed, a true route passing an apparent crossing)
seed_start: 300000         # closed-loop seeds (angionav.sim.config.CLOSED_LOOP_SEED_START): never trained on
only_crossing: true
planners: [dijkstra, heuristic, gat, gat_transitions, gat_ranked]
sanity: [ground_truth_route, never_rotate]   # the controller's ceiling and a trivial baseline
reasoning_run: models/phantom_gat            # the gat planners' GAT: the shipped model (or a trained reasoning run)
planning_size: 512         # the pipeline's model grid: the shipped GAT was trained on 512 px phantom graphs
planner_options: {}
tracker: models/tip_tracker   # shipped tip tracker folder, or "truth" (exact tip: no tracking error)
seed: 0                    # wire and frame noise (the same for every row of a case)
phantom_seed: null         # with target_xy: run one case on this phantom seed ...
target_xy: null            # ... to this [x, y] pixel on the tree (the ostium is the start)
render_frames: 0           # write PNG frames and a GIF for the first N cases under frames_dir
frames_dir: outputs/closed_loop
gif_every: 2               # GIF keeps every n-th frame
sim:                       # angionav.sim.config.WireConfig
  bend_deg: 45.0
  lookahead_mm: 2.0
  tip_slip: 0.1
  rotation_backlash_deg: 10.0
  rotation_noise_deg: 2.0
  initial_rotation_deg: 90.0
  start_mm: 2.0
  radius_mm: 0.18
render:                    # angionav.sim.config.RenderConfig
  frame_rate_hz: 15.0
  size: 256
  difficulty: 0.5
  wire_attenuation: 0.35
  tip_attenuation: 0.9
  tip_marker_mm: 3.0
  min_radius_px: 0.8
controller:                # angionav.sim.config.ControllerConfig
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
  retry_aims: [side, straight, opposite, back, 135, 45, 225, 315]   # names or rotations (deg)
  lost_mm: 10.0
  arrive_px: 2.0
  stall_frames: 45
  stall_px: 1.0
  max_retract_mm: 80.0
  max_time_s: 60.0
  rotate: true
  anchor_junctions: true     # a planner's junctions moved back to where the mask splits (angionav.sim.anchor)
  skeleton_off_route_px: 7.0 # off_route_px for a planner's (skeleton) route; the true route keeps off_route_px
