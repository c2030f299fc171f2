# Labelled vessel graphs of ARCADE ground-truth masks (labels from the SYNTAX segments), cached
_target_: angionav.reasoning.datamodule.GraphDataModule
source: arcade
cache_root: ${paths.cache}
data_root: ${paths.arcade}
num_samples: {train: null, val: null}
graph: ${graph}            # the graph group (conf/graph/)
patch_encoder: resnet18
patch_weights: null
features: ${features}
batch_size: 8
num_workers: 0
build_workers: 1
