# Labelled vessel graphs of ARCADE ground-truth masks (labels from the SYNTAX segments), cached
_target_: angionav.reasoning.datamodule.GraphDataModule
source: arcade
cache_root: data/cache
data_root: ../shared/data/arcade
num_samples: {train: null, val: null}
graph: {}
patch_encoder: resnet18
patch_weights: null
features: ${features}
batch_size: 8
num_workers: 0
build_workers: 1
