# Labelled vessel graphs of phantom ground-truth masks (cached); seeds: train 0.., val 50000.. (evaluation
# cases use 100000.., never trained on)
_target_: angionav.reasoning.datamodule.GraphDataModule
source: phantom
cache_root: ${paths.cache}
data_root: null
num_samples: {train: 64, val: 16}
seed: 0
graph: ${graph}            # the graph group (conf/graph/): graph.closing_radius=3
patch_encoder: resnet18    # resnet18 | segmentation | none (features=no_patches skips the embedding)
patch_weights: null        # resnet18: a local torchvision state dict (null: random init, warned);
                           # segmentation: a segmentation run or model folder (its trained encoder)
features: ${features}
batch_size: 8
num_workers: 0
build_workers: 1
phantom: {}                # PhantomConfig fields
predicted_masks:           # more graphs, of the masks a segmentation run predicts (labels from the 3D truth)
  num_samples: {train: 0, val: 0}
  seed: 4000               # first seed of each split's range; clear of the seeds the segmenter trained on
  segmentation_run: null   # e.g. models/phantom_scarunet512
  gaps: {}                 # angionav.graph.gaps.GapSettings keys; empty: plan.py's gap edges
