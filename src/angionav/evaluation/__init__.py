"""Evaluation: segmentation metrics, result tables (CSV + LaTeX), run loading and FPS measurement."""
