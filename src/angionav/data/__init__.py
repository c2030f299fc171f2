"""Angiogram datasets (phantom, ARCADE, CIMAT), augmentation and datamodules."""
