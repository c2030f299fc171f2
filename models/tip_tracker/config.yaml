model:
  base_width: 8
  depth: 3
training:
  steps: 700
  batch: 12
  lr: 0.003
  crop_px: 64
  sigma_px: 1.5
  train_seeds:
  - 200000
  - 200047
  frames: 576
  seed: 0
  train_s: 1917.4
  render:
    frame_rate_hz: 15.0
    size: 256
    difficulty: 0.5
    wire_attenuation: 0.35
    tip_attenuation: 0.9
    tip_marker_mm: 3.0
    min_radius_px: 0.8
tracking:
  roi_px: 64
  min_confidence: 0.2
heldout:
  full:
    frames: 200
    median_px: 0.6360006565179264
    p95_px: 2.0005192689663858
    mean_px: 0.7841471650816609
    miss_rate: 0.0
  roi:
    frames: 200
    median_px: 0.37205248173258826
    p95_px: 1.5952213674271796
    mean_px: 0.5143633811456441
    miss_rate: 0.0
  heldout_seeds:
  - 250000
  - 250019
  miss_px: 5.0
