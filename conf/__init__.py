"""Hydra configs of angionav, shipped with the package (see angionav.config.conf_dir)."""
