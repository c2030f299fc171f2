"""Torch dataset of phantom angiograms generated on the fly (item i uses seed ``seed + i``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from angionav.data.phantom.config import PhantomConfig, as_config
from angionav.data.phantom.generate import generate_phantom


def _to_tensor(array: Any) -> torch.Tensor:
    tensor = array if isinstance(array, torch.Tensor) else torch.from_numpy(np.ascontiguousarray(array))
    tensor = tensor.float()
    return tensor[None] if tensor.ndim == 2 else tensor


class PhantomSegmentationDataset(Dataset):
    """Image / mask pairs for segmentation training, generated deterministically per index.

    Items are dicts ``{"image": (1, H, W) float32 in [0, 1], "mask": (1, H, W) float32 {0, 1},
    "name": "phantom_<seed + i>"}``. ``transform`` (an albumentations Compose) is called on numpy
    arrays, ``transform(image=HxW float32, mask=HxW uint8)``, before the conversion to tensors.
    """

    def __init__(
        self,
        num_samples: int,
        seed: int = 0,
        config: PhantomConfig | Mapping[str, Any] | None = None,
        transform: Callable[..., dict] | None = None,
    ) -> None:
        if num_samples < 0:
            raise ValueError(f"num_samples must be >= 0, got {num_samples}")
        self.num_samples = int(num_samples)
        self.seed = int(seed)
        self.config = as_config(config)
        self.transform = transform

    def __len__(self) -> int:
        return self.num_samples

    def __getitem__(self, index: int) -> dict[str, Any]:
        if not -self.num_samples <= index < self.num_samples:
            raise IndexError(f"index {index} out of range for {self.num_samples} phantom samples")
        index %= self.num_samples
        sample = generate_phantom(self.seed + index, self.config)
        image, mask = sample.image, sample.mask.astype(np.uint8)
        if self.transform is not None:
            out = self.transform(image=image, mask=mask)
            image, mask = out["image"], out["mask"]
        return {
            "image": _to_tensor(image),
            "mask": (_to_tensor(mask) > 0).float(),
            "name": f"phantom_{self.seed + index}",
        }
