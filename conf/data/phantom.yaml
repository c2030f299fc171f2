# Built-in synthetic DSA phantom (angionav.data.phantom): disjoint seed ranges per split
defaults:
  - /augment@augment: paper
  - /schema/phantom@phantom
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
# phantom: angionav.data.phantom.config.PhantomConfig's defaults (schema/phantom, registered by angionav.settings);
# override any field: data.phantom.difficulty=0.8. size comes from image_size.
