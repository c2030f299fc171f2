"""Segmentation datasets behind one LightningDataModule: ``source`` picks phantom, ARCADE or CIMAT.

Every item is ``{"image": (1, S, S) float32 in [0, 1], "mask": (1, S, S) float32 {0, 1}, "name": str}``
with S = ``image_size``. Images are resized with area interpolation; masks are area-resized and
thresholded at 0.5 so thin vessels keep their width in proportion. ``image_size=None`` keeps the images'
own (native) size: no resizing at all, the mask is the native label raster. ``crop_size`` trains on random
crops of that size (validation and test always see whole images; the networks are fully convolutional).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from angionav.data.arcade import list_arcade_names, load_arcade_sample
from angionav.data.cimat import list_cimat_pairs, load_cimat_pair
from angionav.data.errors import DatasetError
from angionav.data.phantom.config import PHANTOM_SEED_START as PHANTOM_SEED_OFFSETS  # noqa: E402
from angionav.data.transforms import build_train_transform

"""Phantom splits are disjoint seed ranges: split images are never generated twice."""


def resize_pair(image: np.ndarray, mask: np.ndarray, size: int | None) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) float image and bool mask -> (size, size) image and uint8 {0, 1} mask; None keeps (H, W)."""
    if size is not None and image.shape != (size, size):
        image = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)
        mask = cv2.resize(mask.astype(np.float32), (size, size), interpolation=cv2.INTER_AREA) >= 0.5
    return image.astype(np.float32), mask.astype(np.uint8)


def to_item(image: np.ndarray, mask: np.ndarray, name: str, transform: Callable | None) -> dict[str, Any]:
    if transform is not None:
        out = transform(image=image, mask=mask)
        image, mask = out["image"], out["mask"]
    return {
        "image": torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))[None],
        "mask": torch.from_numpy(np.ascontiguousarray(mask, dtype=np.float32))[None],
        "name": name,
    }


class ArcadeSegmentationDataset(Dataset):
    """ARCADE SYNTAX split; the mask is the union of the segment polygons."""

    def __init__(
        self,
        root: str | Path,
        split: str,
        image_size: int | None = 512,
        transform: Callable | None = None,
        max_images: int | None = None,
    ) -> None:
        self.root, self.split, self.image_size, self.transform = Path(root), split, image_size, transform
        self.names = list_arcade_names(root, split)[: max_images or None]

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, i: int) -> dict[str, Any]:
        sample = load_arcade_sample(self.root, self.split, self.names[i])
        image, mask = resize_pair(sample.image, sample.mask, self.image_size)
        return to_item(image, mask, f"arcade_{self.split}_{sample.name}", self.transform)


class CimatSegmentationDataset(Dataset):
    """CIMAT 80-angiogram set (see ``angionav.data.cimat`` for the splits)."""

    def __init__(
        self,
        root: str | Path,
        split: str,
        image_size: int | None = 320,
        transform: Callable | None = None,
        max_images: int | None = None,
    ) -> None:
        self.pairs = list_cimat_pairs(root, split)[: max_images or None]
        self.split, self.image_size, self.transform = split, image_size, transform

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, i: int) -> dict[str, Any]:
        image_path, mask_path = self.pairs[i]
        image, mask = resize_pair(*load_cimat_pair(image_path, mask_path), self.image_size)
        return to_item(image, mask, f"cimat_{self.split}_{image_path.stem}", self.transform)


def make_dataset(
    source: str,
    split: str,
    image_size: int | None,
    transform: Callable | None,
    root: str | None,
    max_images: int | None,
    phantom: dict | None,
    num_samples: dict[str, int],
) -> Dataset:
    """Dataset of ``source`` ('phantom' | 'arcade' | 'cimat80') for ``split`` ('train' | 'val' | 'test')."""
    if source == "phantom":
        if image_size is None:
            raise ValueError("phantom data needs an image_size (the phantom has no native size)")
        from angionav.data.phantom import PhantomSegmentationDataset

        config = {**(phantom or {}), "size": image_size}
        return PhantomSegmentationDataset(
            num_samples[split], seed=PHANTOM_SEED_OFFSETS[split], config=config, transform=transform
        )
    if root is None:
        raise DatasetError(f"data.root must be set for source '{source}'")
    if source == "arcade":
        return ArcadeSegmentationDataset(root, split, image_size, transform, max_images)
    if source == "cimat80":
        return CimatSegmentationDataset(root, split, image_size, transform, max_images)
    raise ValueError(f"unknown data source '{source}': choose phantom, arcade or cimat80")


class ResumableRandomSampler(Sampler[int]):
    """Shuffles ``n`` indices in an order fixed by ``(seed, epoch)`` and resumes mid-epoch from its state.

    Lightning calls ``set_epoch`` before every epoch and saves the train loader's ``state_dict`` (see
    :class:`ResumableDataLoader`) in each checkpoint; a run resumed from a checkpoint taken after k batches of an
    epoch yields that epoch's remaining indices, so it sees the batches the uninterrupted run saw.
    """

    def __init__(self, n: int, seed: int) -> None:
        self.n, self.seed, self.epoch = n, int(seed), 0
        self._start = self._yielded = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def order(self) -> list[int]:
        """This epoch's permutation (a function of seed and epoch only; the global torch RNG is not drawn)."""
        seed = int(np.random.SeedSequence([self.seed % 2**64, self.epoch]).generate_state(2, np.uint64)[0])
        return torch.randperm(self.n, generator=torch.Generator().manual_seed(seed)).tolist()

    def __iter__(self):
        start, self._start = self._start, 0
        self._yielded = start
        for index in self.order()[start:]:
            self._yielded += 1
            yield index

    def __len__(self) -> int:
        return self.n

    def state_dict(self) -> dict[str, int]:
        return {"epoch": self.epoch, "yielded": self._yielded}

    def load_state_dict(self, state: dict[str, int]) -> None:
        """A finished epoch (all indices yielded) resumes at the start of the next one."""
        self.epoch = int(state["epoch"])
        self._start = self._yielded = int(state["yielded"]) if int(state["yielded"]) < self.n else 0


class ResumableDataLoader(DataLoader):
    """A DataLoader that Lightning treats as stateful: its sampler's place in the epoch goes into checkpoints.

    Exact for ``num_workers=0``; with workers the augmentation generators live in the worker processes, which
    checkpoints do not reach. A sampler without state (e.g. Lightning's distributed wrapper) saves nothing.
    """

    def state_dict(self) -> dict[str, int]:
        return self.sampler.state_dict() if hasattr(self.sampler, "state_dict") else {}

    def load_state_dict(self, state: dict[str, int]) -> None:
        if state and hasattr(self.sampler, "load_state_dict"):
            self.sampler.load_state_dict(state)


class SegmentationDataModule(L.LightningDataModule):
    """Train/val/test loaders for one source. ``augment`` holds the probabilities of ``build_augmentation``;
    ``train_repeats`` iterates the (augmented) training set several times per epoch (the paper: up to 6x).
    ``image_size=None`` keeps native resolution; ``crop_size`` trains on random crops of that side."""

    def __init__(
        self,
        source: str = "phantom",
        root: str | None = None,
        image_size: int | None = 256,
        batch_size: int = 4,
        crop_size: int | None = None,
        num_workers: int = 0,
        augment: dict | None = None,
        train_repeats: int = 1,
        max_images: dict[str, int | None] | None = None,
        num_samples: dict[str, int] | None = None,
        phantom: dict | None = None,
        test_split: str = "test",
        seed: int | None = None,
    ) -> None:
        super().__init__()
        self.source, self.root, self.image_size, self.crop_size = source, root, image_size, crop_size
        self.batch_size, self.num_workers, self.train_repeats = batch_size, num_workers, train_repeats
        self.augment = dict(augment or {})
        self.max_images = dict(max_images or {})
        self.num_samples = {"train": 64, "val": 16, "test": 16, **dict(num_samples or {})}
        self.phantom = dict(phantom or {})
        self.test_split = test_split
        self.seed = seed
        self.datasets: dict[str, Dataset] = {}

    def dataset(self, split: str) -> Dataset:
        if split not in self.datasets:
            transform = (
                build_train_transform(self.image_size, self.crop_size, self.augment, seed=self.seed)
                if split == "train"
                else None
            )
            self.datasets[split] = make_dataset(
                self.source,
                split,
                self.image_size,
                transform,
                self.root,
                self.max_images.get(split),
                self.phantom,
                self.num_samples,
            )
        return self.datasets[split]

    def setup(self, stage: str | None = None) -> None:
        if stage in (None, "fit"):
            self.dataset("train")
        if stage in (None, "fit", "validate"):
            self.dataset("val")
        if stage in (None, "test"):
            self.dataset(self.test_split)

    def _loader(self, dataset: Dataset, shuffle: bool) -> DataLoader:
        if shuffle:  # resumable mid-epoch; its own generator, so making iterators leaves the global RNG alone
            seed = self.seed if self.seed is not None else torch.initial_seed()
            return ResumableDataLoader(
                dataset,
                batch_size=self.batch_size,
                sampler=ResumableRandomSampler(len(dataset), seed),
                generator=torch.Generator().manual_seed(seed % 2**63),
                num_workers=self.num_workers,
                persistent_workers=self.num_workers > 0,
            )
        return DataLoader(
            dataset,
            batch_size=self.batch_size,
            shuffle=False,
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
            drop_last=False,
        )

    def train_dataloader(self) -> DataLoader:
        dataset = self.dataset("train")
        if self.train_repeats > 1:
            dataset = torch.utils.data.ConcatDataset([dataset] * self.train_repeats)
        return self._loader(dataset, shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.dataset("val"), shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader(self.dataset(self.test_split), shuffle=False)
