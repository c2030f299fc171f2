"""The map between an image's own pixel grid and the model's input grid.

The pipeline segments and builds the graph on the model grid (the resolution the networks were trained
at), with the pixel spacing scaled to match, and maps the route back to the image's own pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Resize:
    """The map between an image's own pixel grid and the model's input grid.

    Pixel centres are aligned, so a point at (r, c) in the original grid sits at
    ((r + 0.5) * f_row - 0.5, (c + 0.5) * f_col - 0.5) in the model grid, with f = model / original.
    """

    original_shape: tuple[int, int]
    model_shape: tuple[int, int]

    @property
    def factor(self) -> tuple[float, float]:
        """(f_row, f_col): model pixels per original pixel."""
        return (self.model_shape[0] / self.original_shape[0], self.model_shape[1] / self.original_shape[1])

    @property
    def is_identity(self) -> bool:  # noqa: D102
        return self.original_shape == self.model_shape

    def image_to_model(self, image: np.ndarray) -> np.ndarray:
        """(H, W) float image -> (h, w) model input (area averaging when shrinking, bilinear when growing)."""
        if self.is_identity:
            return image.astype(np.float32, copy=False)
        shrink = self.model_shape[0] * self.model_shape[1] < self.original_shape[0] * self.original_shape[1]
        out = cv2.resize(
            image.astype(np.float32),
            (self.model_shape[1], self.model_shape[0]),
            interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR,
        )
        return np.clip(out, 0.0, 1.0)

    def mask_to_model(self, mask: np.ndarray) -> np.ndarray:
        """(H, W) bool mask -> (h, w) bool (nearest neighbour)."""
        if self.is_identity:
            return mask.astype(bool)
        out = cv2.resize(
            mask.astype(np.uint8), (self.model_shape[1], self.model_shape[0]), interpolation=cv2.INTER_NEAREST
        )
        return out.astype(bool)

    def rc_to_model(self, rc: np.ndarray) -> np.ndarray:
        """(..., 2) (row, col) original pixels -> float model pixels."""
        return (np.asarray(rc, dtype=np.float64) + 0.5) * np.asarray(self.factor) - 0.5

    def rc_to_original(self, rc: np.ndarray) -> np.ndarray:
        """(..., 2) (row, col) model pixels -> float original pixels."""
        return (np.asarray(rc, dtype=np.float64) + 0.5) / np.asarray(self.factor) - 0.5

    def spacing_to_model(self, spacing: tuple[float, float] | None) -> tuple[float, float]:
        """mm per original pixel -> mm per model pixel; None (unknown) -> original-pixel units per model pixel,
        so lengths measured in the model grid come out in original pixels."""
        s = (1.0, 1.0) if spacing is None else spacing
        f = self.factor
        return (s[0] / f[0], s[1] / f[1])


def plan_resize(shape: tuple[int, int], size: int | None, multiple: int = 1) -> Resize:
    """Choose the model grid for an image of ``shape`` (H, W).

    Args:
        size: square side the model expects (e.g. 512, the paper's input); None keeps the image's size.
        multiple: the model's size divisor (2**depth for a U-Net); a kept size is rounded to it.
    """
    h, w = int(shape[0]), int(shape[1])
    if size is not None:
        return Resize((h, w), (int(size), int(size)))
    m = max(1, int(multiple))
    return Resize((h, w), (max(m, round(h / m) * m), max(m, round(w / m) * m)))
