"""Segmentation datasets behind one LightningDataModule: ``source`` picks phantom, ARCADE or CIMAT.

Every item is ``{"image": (1, S, S) float32 in [0, 1], "mask": (1, S, S) float32 {0, 1}, "name": str}``
with S = ``image_size``. Images are resized with area interpolation; masks are area-resized and
thresholded at 0.5 so thin vessels keep their width in proportion. ``image_size=None`` keeps the images'
own (native) size: no resizing at all, the mask is the native label raster. ``crop_size`` trains on random
crops of that size (validation and test always see whole images; the networks are fully convolutional).
"""

from __future__ import annotations

import random
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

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


class Draw(NamedTuple):
    """One training item as the sampler hands it to the loader: the dataset index and the seed its augmentation
    draws from."""

    index: int
    seed: int


class ResumableRandomSampler(Sampler[Draw]):
    """Shuffles ``n`` indices in an order fixed by ``(seed, epoch)`` and gives each a seed for its augmentation.

    Everything random about an epoch is a function of ``(seed, epoch)``: the order and, for every index, the seed
    of its augmentation (:class:`SeededAugmentation` reseeds the transform from it before loading the item). The
    global torch, numpy and Python generators are not drawn, and no generator state outlives an item, so a
    resumed run, and every DataLoader worker, draws what the uninterrupted run drew. Lightning calls
    ``set_epoch`` before every epoch; :class:`ResumableDataLoader` keeps the place within the epoch.
    """

    def __init__(self, n: int, seed: int) -> None:
        self.n, self.seed, self.epoch = n, int(seed), 0
        self.start = 0  # where the next pass begins (set on resume, consumed by the next pass)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def order(self) -> list[int]:
        """This epoch's permutation (a function of seed and epoch only; the global torch RNG is not drawn)."""
        seed = int(np.random.SeedSequence([self.seed % 2**64, self.epoch]).generate_state(2, np.uint64)[0])
        return torch.randperm(self.n, generator=torch.Generator().manual_seed(seed)).tolist()

    def item_seeds(self) -> np.ndarray:
        """This epoch's augmentation seed of every index (a function of seed and epoch only)."""
        return np.random.SeedSequence([self.seed % 2**64, self.epoch, 1]).generate_state(self.n, np.uint32)

    def __iter__(self):
        start, self.start = self.start, 0
        seeds = self.item_seeds()
        for index in self.order()[start:]:
            yield Draw(index, int(seeds[index]))

    def __len__(self) -> int:
        return self.n


class SeededAugmentation(Dataset):
    """The training set indexed by :class:`Draw`: before loading item ``draw.index`` it reseeds ``transform``
    (the albumentations Compose the dataset applies) from ``draw.seed``, one numpy and one Python generator
    shared by every transform in it, nested Composes included.

    So an item's augmentation depends on its draw alone: not on which items came before it, nor on which
    worker process loads it, nor on generator state a checkpoint would have to carry.
    """

    def __init__(self, dataset: Dataset, transform: Any | None) -> None:
        self.dataset, self.transform = dataset, transform

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, draw: Draw) -> dict[str, Any]:
        index, seed = draw
        if self.transform is not None:
            self.transform.set_random_state(np.random.default_rng(seed), random.Random(seed))
        return self.dataset[index]


class ResumableDataLoader(DataLoader):
    """A DataLoader that Lightning treats as stateful: its place in the epoch goes into checkpoints.

    The place is the number of items of this epoch the training loop has received (counted as batches leave
    the loader), not what the sampler has handed out: worker processes fetch batches ahead, and those are
    drawn again after a resume. Exact for any ``num_workers`` with a :class:`ResumableRandomSampler` over a
    :class:`SeededAugmentation`; another sampler (e.g. Lightning's distributed wrapper) saves nothing.
    """

    _pass_start = 0  # the sampler's start of the pass in progress
    _received = 0  # batches of that pass the training loop has received

    def __iter__(self):
        sampler = self.sampler if isinstance(self.sampler, ResumableRandomSampler) else None
        self._pass_start, self._received = (sampler.start if sampler else 0), 0
        return self._pass()

    def _pass(self):
        """The batches of one pass, the DataLoader's iterator made at the first batch asked for, not when
        ``iter()`` is called: Lightning makes a run's first iterator before it calls ``set_epoch``, and a
        multi-process iterator hands its workers indices (so draws the sampler's order and seeds) as soon as it
        is made. Made eagerly, a run resumed at an epoch's end with workers drew the finished epoch again."""
        for batch in super().__iter__():
            self._received += 1
            yield batch

    def state_dict(self) -> dict[str, int]:
        if not isinstance(self.sampler, ResumableRandomSampler):
            return {}
        received = min(self.sampler.n, self._pass_start + self._received * self.batch_size)
        return {"epoch": self.sampler.epoch, "yielded": received}

    def load_state_dict(self, state: dict[str, int]) -> None:
        """A finished epoch (every item received) resumes at the start of the next one."""
        if state and isinstance(self.sampler, ResumableRandomSampler):
            epoch, received = int(state["epoch"]), int(state["yielded"])
            finished = received >= self.sampler.n
            self.sampler.epoch = epoch + 1 if finished else epoch
            self.sampler.start = 0 if finished else received
            self._pass_start, self._received = self.sampler.start, 0


def make_loader(
    dataset: Dataset,
    batch_size: int,
    shuffle: bool,
    seed: int | None,
    num_workers: int = 0,
    transform: Any | None = None,
    collate_fn: Callable | None = None,
) -> DataLoader:
    """A training loader (``shuffle=True``: resumable mid-epoch, ``transform`` reseeded per item) or an
    evaluation loader in dataset order. ``seed`` fixes the training order (None: the global torch seed).

    Every loader has its own generator: making an iterator draws a worker base seed from the loader's
    generator, else from the global torch RNG, and a validation pass that drew it would move the training
    process's dropout (once per pass without workers, only on the first pass with persistent workers: a
    resumed run would draw once more than the uninterrupted one)."""
    seed = seed if seed is not None else torch.initial_seed()
    generator = torch.Generator().manual_seed(seed % 2**63)
    common = {"batch_size": batch_size, "num_workers": num_workers, "persistent_workers": num_workers > 0}
    if collate_fn is not None:
        common["collate_fn"] = collate_fn
    if shuffle:
        return ResumableDataLoader(
            SeededAugmentation(dataset, transform),
            sampler=ResumableRandomSampler(len(dataset), seed),
            generator=generator,
            **common,
        )
    return DataLoader(dataset, shuffle=False, generator=generator, drop_last=False, **common)


class ResumableTrainingData(L.LightningDataModule):
    """A datamodule whose training loader (:func:`make_loader`, ``shuffle=True``) resumes mid-epoch, and which
    carries that loader's place in its epoch through checkpoints itself.

    Lightning restores a stateful loader only when the loader is made after the checkpoint's loop state is
    loaded, and only if it counts the run as restarting. With a ``max_epochs`` limit, ``configure_optimizers``
    reading ``trainer.estimated_stepping_batches`` (the per-step schedule's length) makes the training loader
    before that, and Lightning then drops the place (Lightning issue #20550): a run resumed mid-epoch began its
    epoch again. A datamodule's state is loaded before any loader is made, so every training loader made through
    :meth:`resumable` starts at the checkpoint's place, whatever Lightning does (its own restore, when it comes,
    loads the same place). Subclasses call ``super().__init__()`` and return ``self.resumable(loader)`` from
    ``train_dataloader``.
    """

    def __init__(self) -> None:
        super().__init__()
        self._train_loader: ResumableDataLoader | None = None  # the last one made, whose place is saved
        self._train_place: dict[str, int] = {}  # a checkpoint's place, for the next training loader made

    def resumable(self, loader: ResumableDataLoader) -> ResumableDataLoader:
        """``loader``, put at a restored checkpoint's place (once), and remembered as the one whose place is
        saved."""
        if self._train_place:
            loader.load_state_dict(self._train_place)
            self._train_place = {}
        self._train_loader = loader
        return loader

    def state_dict(self) -> dict[str, dict[str, int]]:
        if self._train_loader is not None:
            return {"train_loader": self._train_loader.state_dict()}
        return {"train_loader": dict(self._train_place)} if self._train_place else {}

    def load_state_dict(self, state: dict[str, dict[str, int]]) -> None:
        place = dict(state.get("train_loader") or {})
        if self._train_loader is not None:
            self._train_loader.load_state_dict(place)
        else:
            self._train_place = place


class SegmentationDataModule(ResumableTrainingData):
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
        self.train_transform: Callable | None = None  # reseeded per item by SeededAugmentation

    def dataset(self, split: str) -> Dataset:
        if split not in self.datasets:
            transform = (
                build_train_transform(self.image_size, self.crop_size, self.augment, seed=self.seed)
                if split == "train"
                else None
            )
            if split == "train":
                self.train_transform = transform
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
        transform = self.train_transform if shuffle else None
        return make_loader(dataset, self.batch_size, shuffle, self.seed, self.num_workers, transform)

    def train_dataloader(self) -> DataLoader:
        dataset = self.dataset("train")
        if self.train_repeats > 1:
            dataset = torch.utils.data.ConcatDataset([dataset] * self.train_repeats)
        return self.resumable(self._loader(dataset, shuffle=True))

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.dataset("val"), shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader(self.dataset(self.test_split), shuffle=False)
