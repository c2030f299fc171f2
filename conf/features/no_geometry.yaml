# Ablation: patch embeddings only (no geometric node features)
use_geometry: false
use_patches: true
