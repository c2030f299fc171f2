# Labelled vessel graphs of phantom ground-truth masks (cached); seeds: train 0.., val 50000.. (evaluation
# cases use 100000.., never trained on)
_target_: angionav.reasoning.datamodule.GraphDataModule
source: phantom
cache_root: ${paths.cache}
data_root: null
num_samples: {train: 64, val: 16}
seed: 0
graph: ${graph}            # the graph group (conf/graph/): graph.closing_radius=3
patch_encoder: resnet18    # resnet18 | none (features=no_patches skips the embedding)
patch_weights: null        # local torchvision resnet18 state dict; null: random init (warned)
features: ${features}
batch_size: 8
num_workers: 0
build_workers: 1
phantom: {}                # PhantomConfig fields
