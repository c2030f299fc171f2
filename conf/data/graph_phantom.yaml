# Labelled vessel graphs of phantom ground-truth masks; seeds stay below 100000 (the evaluation images)
_target_: angionav.reasoning.datamodule.GraphDataModule
source: phantom
root: null
num_samples: {train: 64, val: 16}
seeds: {train: 0, val: 50000}
batch_size: 8
num_workers: 0
features: ${features}
graph: {closing_radius: 1, min_spur_length: 10.0, cluster_max_length: 12.0}
phantom: {}                # PhantomConfig fields
