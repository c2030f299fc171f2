"""angionav: from a 2D coronary angiogram to a guidewire route.

Stages (sub-packages follow the data's way through the system):
``data`` -> ``segmentation`` -> ``graph`` -> ``reasoning`` -> ``planning``; ``evaluation`` measures;
``pipeline`` is the one place the stages meet.
"""
import os

# albumentations otherwise checks for updates over the network at import time.
os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
os.environ.setdefault("WANDB_MODE", "offline")

__version__ = "0.1.0"
