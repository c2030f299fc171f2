# @package _global_
# Graph reasoning: train the GAT (or GCN) on labelled vessel graphs: python train.py task=graph
defaults:
  - /features@features: all
  - override /data: graph_phantom
  - override /model: gat
task: graph
module:
  _target_: angionav.reasoning.module.GraphReasoningModule
  edge_weight: 1.0          # BCE on edge validity
  transition_weight: 1.0    # BCE on "a vessel continues from edge_a into edge_b"
  node_type_weight: 0.5     # CE on endpoint / bifurcation / crossing / other
  num_node_types: ${model.num_node_types}
monitor: val/transition_acc
monitor_mode: max
