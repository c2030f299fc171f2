# @package _global_
# GCN comparison (uniform neighbour weights, which the paper argues against); same heads as the GAT
model_name: gcn
model:
  _target_: angionav.reasoning.gat.GATReasoner
  in_dim: -1
  hidden: 64
  heads: 1
  layers: 2
  dropout: 0.1
  conv: gcn
  num_node_types: 4
