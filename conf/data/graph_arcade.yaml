# Labelled vessel graphs of ARCADE ground-truth masks (labels from the SYNTAX segments)
_target_: angionav.reasoning.datamodule.GraphDataModule
source: arcade
root: ../shared/data/arcade
num_samples: {train: 700, val: 200}
batch_size: 8
num_workers: 0
features: ${features}
graph: {closing_radius: 1, min_spur_length: 10.0, cluster_max_length: 12.0}
