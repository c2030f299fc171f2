"""angionav: from a 2D coronary angiogram to a guidewire route.

Stages (sub-packages follow the data's way through the system):
``data`` -> ``segmentation`` -> ``graph`` -> ``reasoning`` -> ``planning``; ``evaluation`` measures;
``pipeline`` is the one place the stages meet.
"""

import os
import warnings

# albumentations otherwise checks for updates over the network at import time.
os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
os.environ.setdefault("WANDB_MODE", "offline")
# torch-geometric 2.8 scripts a class at import time, which torch 2.14 answers with a deprecation warning on every
# run of plan.py; it is theirs to change, not the user's to read.
warnings.filterwarnings(
    "ignore", message=r"`torch\.jit\.script` is deprecated", category=FutureWarning, module=r"torch\.jit\._script"
)

__version__ = "0.1.0"
