# Every true route of phantom seeds (ground-truth masks), cached per seed; seeds: train 0.., val 50000..
# (evaluation cases use 100000.., never trained on)
_target_: angionav.reasoning.route_training.RouteMapDataModule
source: phantom
cache_root: ${paths.cache}
num_samples: {train: 64, val: 8}   # phantom seeds per split (about 6 routes each)
seed: 0
size: 256                  # network input side (image and mask area-resized)
batch_size: 8
num_workers: 0
build_workers: 1
phantom: {}                # PhantomConfig fields
