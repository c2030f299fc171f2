# Node features of the paper: geometry (theta_i, d_i, l_i and crossing evidence) and patch embeddings
use_geometry: true
use_patches: true
