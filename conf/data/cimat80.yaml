# CIMAT 80 angiograms (300x300): train = training 1-32, val = training 33-40, test = testing 1-40
defaults:
  - /augment@augment: paper
_target_: angionav.data.datamodule.SegmentationDataModule
source: cimat80
root: ${paths.cimat80}
image_size: ${scale.image_size}
crop_size: ${scale.crop_size}
batch_size: ${scale.batch_size}
num_workers: 0
train_repeats: 1
seed: ${seed}               # augmentation seed (albumentations has its own generator)
max_images: {train: null, val: null, test: null}
