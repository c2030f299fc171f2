"""Training of the route-map network (``reasoning.route_map``): phantom samples, their cache, and the module.

``python train.py task=route_map`` trains a U-Net on every true route of phantom seeds: input the image, the
ground-truth mask and the two geodesic distance maps, target the route's cover. Loss: BCE over the mask's
pixels (outside the mask the answer is known) plus soft Dice of the cover; every batch is turned or flipped by
one of the eight symmetries of the square (the phantom has no preferred orientation). Logged: ``{train,val}/loss``
and ``val/route_dice`` (Dice of the cover at p >= 0.5, over the validation routes' pixels).

Samples are cached per seed (``<cache_root>/route_map/<key>/<seed>.npz``, compressed uint8), the key hashing the input size,
the phantom settings and :data:`CACHE_VERSION`.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import Dataset

from angionav.data.datamodule import PHANTOM_SEED_OFFSETS, ResumableTrainingData, make_loader
from angionav.optim import configure_optimizers
from angionav.reasoning.route_map import ROUTE_SIZE, phantom_route_samples
from angionav.symmetry import dihedral

CACHE_VERSION = 1
log = logging.getLogger(__name__)


def _seed_file(folder: Path, seed: int, size: int, phantom: dict) -> Path:
    path = folder / f"{seed}.npz"
    if not path.is_file():
        x, y, crossing = phantom_route_samples(seed, size, phantom or None)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, x=x, y=y, crossing=crossing)
        tmp.replace(path)
    return path


class RouteMapDataset(Dataset):
    """Route samples of phantom seeds ``seeds``, built into the cache when missing, held in memory as uint8.

    Items: ``{"x": (4, S, S) float32, "y": (1, S, S) float32, "crossing": bool}``.
    """

    def __init__(
        self,
        seeds: range,
        cache_root: str | Path = "data/cache",
        size: int = ROUTE_SIZE,
        phantom: Mapping | None = None,
        workers: int = 1,
    ) -> None:
        phantom = dict(phantom or {})
        key = hashlib.sha1(
            json.dumps({"size": size, "phantom": phantom, "version": CACHE_VERSION}, sort_keys=True).encode()
        ).hexdigest()[:10]
        folder = Path(cache_root) / "route_map" / key
        folder.mkdir(parents=True, exist_ok=True)
        missing = [s for s in seeds if not (folder / f"{s}.npz").is_file()]
        if missing:
            log.info("route map cache: building %d of %d seeds in %s", len(missing), len(seeds), folder)
            args = [(folder, s, size, phantom) for s in missing]
            if workers > 1:
                with ProcessPoolExecutor(workers) as pool:
                    list(pool.map(_seed_file, *zip(*args), chunksize=8))
            else:
                for a in args:
                    _seed_file(*a)
        xs, ys, cs = [], [], []
        for s in seeds:
            with np.load(folder / f"{s}.npz") as z:
                xs.append(z["x"])
                ys.append(z["y"])
                cs.append(z["crossing"])
        self.x = torch.from_numpy(np.concatenate(xs)) if xs else torch.zeros((0, 4, size, size), dtype=torch.uint8)
        self.y = torch.from_numpy(np.concatenate(ys)) if ys else torch.zeros((0, size, size), dtype=torch.uint8)
        self.crossing = torch.from_numpy(np.concatenate(cs)) if cs else torch.zeros(0, dtype=torch.bool)

    def __len__(self) -> int:
        return len(self.x)

    def __getitem__(self, i: int) -> dict:
        return {
            "x": self.x[i].float() / 255.0,
            "y": self.y[i][None].float() / 255.0,
            "crossing": bool(self.crossing[i]),
        }


class RouteMapDataModule(ResumableTrainingData):
    """Train / val loaders of phantom route samples.

    Args:
        source: "phantom" (the only source with true routes in 3D). cache_root: the cache folder.
        num_samples: {"train": seeds, "val": seeds}, counted from ``seed`` inside each split's seed range.
        size: network input side. batch_size, num_workers: DataLoader settings; build_workers: processes that
            build a missing cache. phantom: PhantomConfig fields.
    """

    def __init__(
        self,
        source: str = "phantom",
        cache_root: str = "data/cache",
        num_samples: Mapping | None = None,
        seed: int = 0,
        size: int = ROUTE_SIZE,
        batch_size: int = 8,
        num_workers: int = 0,
        build_workers: int = 1,
        phantom: Mapping | None = None,
    ) -> None:
        super().__init__()
        if source != "phantom":
            raise ValueError(f"route maps train on phantom routes only (source=phantom), got source={source}")
        self.cache_root, self.size, self.seed = cache_root, int(size), int(seed)
        self.num_samples = dict(num_samples or {"train": 64, "val": 8})
        self.batch_size, self.num_workers, self.build_workers = batch_size, num_workers, build_workers
        self.phantom = dict(phantom or {})
        self.datasets: dict[str, RouteMapDataset] = {}

    def setup(self, stage: str | None = None) -> None:
        for split in ("train", "val"):
            if split not in self.datasets:
                first = PHANTOM_SEED_OFFSETS[split] + self.seed
                seeds = range(first, first + int(self.num_samples[split]))
                self.datasets[split] = RouteMapDataset(
                    seeds, self.cache_root, self.size, self.phantom, self.build_workers
                )

    def train_dataloader(self):
        return self.resumable(make_loader(self.datasets["train"], self.batch_size, True, None, self.num_workers))

    def val_dataloader(self):
        return make_loader(self.datasets["val"], self.batch_size, False, None, self.num_workers)


def disputed_pixels(
    x: torch.Tensor, y: torch.Tensor, shortest_tol: float = 0.02, detour_tol: float = 0.08
) -> torch.Tensor:
    """(B, 1, S, S) bool: the mask pixels where the route's cover and the shortest paths disagree.

    From the inputs' geodesic channels (``route_map.route_inputs``), in units of the side: a *shortcut* pixel lies
    on a shortest path between the two points (d_source + d_target at most ``shortest_tol`` above their least
    sum, about 5 px at 256) but off the cover; a *detour* pixel lies on the cover but more than ``detour_tol``
    (about 20 px) off every shortest path. Both are where a route map has to overrule the geodesic channels: at
    the crossings that decide the route."""
    from angionav.reasoning.route_map import DISTANCE_CLIP

    total = (x[:, 2:3] + x[:, 3:4]) * DISTANCE_CLIP
    on_mask = x[:, 1:2] >= 0.5
    least = torch.where(on_mask, total, torch.full_like(total, float("inf"))).amin(dim=(2, 3), keepdim=True)
    cover = y >= 0.5
    shortcut = (total <= least + shortest_tol) & ~cover
    detour = (total > least + detour_tol) & cover
    return on_mask & (shortcut | detour)


def route_loss(
    logit: torch.Tensor,
    y: torch.Tensor,
    mask: torch.Tensor,
    dice_weight: float = 1.0,
    pixel_weight: torch.Tensor | None = None,
) -> dict:
    """BCE over the pixels where ``mask`` > 0 (each weighted by ``pixel_weight``, default 1) plus ``dice_weight`` x
    soft Dice of ``y`` (per sample, averaged)."""
    m = (mask > 0).float()
    w = m if pixel_weight is None else m * pixel_weight
    bce = (F.binary_cross_entropy_with_logits(logit, y, reduction="none") * w).sum() / w.sum().clamp_min(1.0)
    p = torch.sigmoid(logit) * m
    dims = tuple(range(1, p.ndim))
    dice = 1.0 - (2.0 * (p * y).sum(dims) + 1.0) / (p.sum(dims) + y.sum(dims) + 1.0)
    return {"bce": bce, "dice": dice.mean(), "loss": bce + dice_weight * dice.mean()}


class RouteMapModule(L.LightningModule):
    """Trains ``net`` ((B, 4, S, S) -> (B, 1, S, S) logits) on route samples (module docstring).

    Args:
        net: the U-Net. optimizer / scheduler: partials as in the other modules. dice_weight: weight of soft Dice.
        augment: the eight square symmetries on training batches. disputed_weight: BCE weight of the
            ``disputed_pixels`` (1: every mask pixel alike).
    """

    def __init__(
        self,
        net: torch.nn.Module,
        optimizer: Callable,
        scheduler: Callable | None = None,
        dice_weight: float = 1.0,
        augment: bool = True,
        disputed_weight: float = 1.0,
    ) -> None:
        super().__init__()
        self.save_hyperparameters(ignore=["net", "optimizer", "scheduler"])
        self.net = net
        self.optimizer_factory, self.scheduler_factory = optimizer, scheduler
        self.dice_weight, self.augment = float(dice_weight), bool(augment)
        self.disputed_weight = float(disputed_weight)
        self._dice = torch.zeros(3, dtype=torch.float64)  # intersection, predicted, true pixels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        x, y = batch["x"], batch["y"]
        if self.augment:
            k, flip = int(torch.randint(4, (1,))), bool(torch.randint(2, (1,)))
            x, y = dihedral(x, k, flip), dihedral(y, k, flip)
        weight = None
        if self.disputed_weight != 1.0:
            weight = 1.0 + (self.disputed_weight - 1.0) * disputed_pixels(x, y).float()
        parts = route_loss(self.net(x), y, x[:, 1:2], self.dice_weight, weight)
        for name, v in parts.items():
            self.log(f"train/{name}", v, batch_size=len(x), prog_bar=name == "loss", on_step=True, on_epoch=False)
        return parts["loss"]

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        x, y = batch["x"], batch["y"]
        logit = self.net(x)
        parts = route_loss(logit, y, x[:, 1:2], self.dice_weight)
        self.log("val/loss", parts["loss"], batch_size=len(x), on_epoch=True, on_step=False, prog_bar=True)
        pred, true = (logit >= 0) & (x[:, 1:2] > 0), y >= 0.5
        self._dice += torch.tensor(
            [(pred & true).sum().item(), pred.sum().item(), true.sum().item()], dtype=torch.float64
        )

    def on_validation_epoch_end(self) -> None:
        inter, npred, ntrue = self._dice.tolist()
        self.log("val/route_dice", 2 * inter / max(npred + ntrue, 1.0))
        self._dice.zero_()

    def configure_optimizers(self) -> dict:
        return configure_optimizers(self, self.optimizer_factory, self.scheduler_factory)


__all__ = ["CACHE_VERSION", "RouteMapDataModule", "RouteMapDataset", "RouteMapModule", "disputed_pixels", "route_loss"]
