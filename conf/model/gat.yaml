# @package _global_
# The paper's graph reasoner: multi-head GATConv (LeakyReLU slope 0.2), bilinear edge scorer
# p_ij = sigmoid(phi_i^T W_e phi_j + b_e), plus continuation and node-type heads
model_name: gat
model:
  _target_: angionav.reasoning.gat.GATReasoner
  in_dim: -1
  hidden: 64
  heads: 4
  layers: 2
  dropout: 0.1
  conv: gat
  negative_slope: 0.2
  num_node_types: 4
  pair_geometry: false   # true: the continuation head also reads the local junction geometry of each transition
