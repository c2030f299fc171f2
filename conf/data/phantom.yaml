# Built-in synthetic DSA phantom (angionav.data.phantom): disjoint seed ranges per split
defaults:
  - /augment@augment: paper
_target_: angionav.data.datamodule.SegmentationDataModule
source: phantom
root: null
image_size: ${scale.image_size}
crop_size: ${scale.crop_size}
batch_size: ${scale.batch_size}
num_workers: 0
train_repeats: 1
seed: ${seed}               # augmentation seed (albumentations has its own generator)
num_samples: {train: 64, val: 16, test: 16}
phantom:                   # PhantomConfig fields (angionav.data.phantom.config); size comes from image_size
  detector_size_mm: 170.0
  source_detector_mm: 1100.0
  source_isocentre_mm: 750.0
  primary_angle_deg: [-40.0, 55.0]
  secondary_angle_deg: [-35.0, 35.0]
  standard_views: true
  view_jitter_deg: 10.0
  pan_fraction: 0.08
  trees: [left, right]
  tree_probabilities: [0.65, 0.35]
  length_scale: 1.0
  tortuosity: 1.0
  difficulty: 0.5          # 0 easy .. 1 hard
  contrast_per_mm: null
  noise_poisson: null
  noise_gaussian: null
  blur_sigma_px: null
  background_texture: null
  vignetting: 0.25
  catheter: true
  border_px: 6
