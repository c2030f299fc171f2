# ARCADE SYNTAX task: mask = union of segment polygons; train and val as shipped (no test split here)
defaults:
  - /augment@augment: paper
_target_: angionav.data.datamodule.SegmentationDataModule
source: arcade
root: ${paths.arcade}
image_size: ${scale.image_size}
crop_size: ${scale.crop_size}
batch_size: ${scale.batch_size}
num_workers: 0
train_repeats: 1
seed: ${seed}               # augmentation seed (albumentations has its own generator)
max_images: {train: null, val: null, test: null}
test_split: val
