# Built-in synthetic DSA phantom (angionav.data.phantom): disjoint seed ranges per split
defaults:
  - /augment@augment: paper
_target_: angionav.data.datamodule.SegmentationDataModule
source: phantom
root: null
image_size: ${scale.image_size}
batch_size: ${scale.batch_size}
num_workers: 0
train_repeats: 1
num_samples: {train: 64, val: 16, test: 16}
phantom: {}                # PhantomConfig fields, e.g. data.phantom.difficulty=0.8
