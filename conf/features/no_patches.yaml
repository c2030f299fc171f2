# Ablation: geometric node features only (no DSA patch embeddings)
use_geometry: true
use_patches: false
