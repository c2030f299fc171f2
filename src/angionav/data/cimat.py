"""CIMAT/IMSS 80-angiogram set (the group behind DCA1): 300x300 images with whole-tree binary masks.

Layout under ``root``::

    <root>/Angios_40_training/<k>.png, <k>_gt.png     k = 1..40
    <root>/Angios_40_testing/<k>.png,  <k>_gt.png

Splits: ``train`` = training images 1..32, ``val`` = training images 33..40 (for model selection),
``test`` = the 40 testing images. Masks are read as ``gt >= 128`` (a few stray grey values exist).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from angionav.data.errors import DatasetError

_FOLDERS = {"train": "Angios_40_training", "val": "Angios_40_training", "test": "Angios_40_testing"}
_NUM_VAL = 8


def list_cimat_pairs(root: str | Path, split: str) -> list[tuple[Path, Path]]:
    """(image, mask) paths of ``split``, numeric order."""
    if split not in _FOLDERS:
        raise DatasetError(f"unknown CIMAT split '{split}': choose one of {sorted(_FOLDERS)}")
    folder = Path(root) / _FOLDERS[split]
    if not folder.is_dir():
        raise DatasetError(f"CIMAT folder not found: {folder}")
    images = sorted((p for p in folder.glob("*.png") if not p.stem.endswith("_gt")), key=lambda p: int(p.stem))
    pairs = [(p, p.with_name(f"{p.stem}_gt.png")) for p in images if p.with_name(f"{p.stem}_gt.png").exists()]
    if not pairs:
        raise DatasetError(f"no CIMAT image/mask pairs in {folder}")
    if split == "train":
        return pairs[:-_NUM_VAL]
    if split == "val":
        return pairs[-_NUM_VAL:]
    return pairs


def load_cimat_pair(image_path: Path, mask_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """-> image (H, W) float32 in [0, 1], mask (H, W) bool."""
    image = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE)
    mask = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE)
    if image is None or mask is None:
        raise DatasetError(f"cannot read CIMAT pair {image_path} / {mask_path}")
    return image.astype(np.float32) / 255.0, mask >= 128
