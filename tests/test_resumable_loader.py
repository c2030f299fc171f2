"""The training loader resumes mid-epoch: its order and every item's augmentation are functions of (seed, epoch,
index), and its state is the place in the epoch the training loop has reached, with or without workers."""

from __future__ import annotations

import albumentations as A
import lightning as L
import numpy as np
import pytest
import torch
from lightning.fabric.utilities.types import _Stateful

from angionav.data.datamodule import (
    Draw,
    ResumableDataLoader,
    ResumableRandomSampler,
    SeededAugmentation,
    SegmentationDataModule,
)


def loader(n: int = 10, seed: int = 3) -> ResumableDataLoader:
    data = SeededAugmentation(torch.arange(n), None)
    return ResumableDataLoader(data, batch_size=3, sampler=ResumableRandomSampler(n, seed))


def batches(dl) -> list[list[int]]:
    return [b.tolist() for b in dl]


def indices(sampler) -> list[int]:
    return [draw.index for draw in sampler]


def test_order_and_seeds_are_fixed_by_seed_and_epoch():
    a, b, c = ResumableRandomSampler(10, 3), ResumableRandomSampler(10, 3), ResumableRandomSampler(10, 4)
    first = list(a)
    assert sorted(indices(first)) == list(range(10)) and first == list(b)
    assert indices(first) != indices(c) and {d.seed for d in first}.isdisjoint({d.seed for d in c})
    a.set_epoch(1)
    second = list(a)
    assert sorted(indices(second)) == list(range(10)) and indices(second) != indices(first)
    assert dict(second) != dict(first)  # item i's augmentation seed changes with the epoch
    state = torch.get_rng_state(), np.random.get_state()[1].copy()  # noqa: NPY002
    list(ResumableRandomSampler(10, 3))
    assert torch.equal(torch.get_rng_state(), state[0])  # the global generators are not drawn
    assert np.array_equal(np.random.get_state()[1], state[1])  # noqa: NPY002


def test_state_mid_epoch_resumes_the_remaining_batches():
    whole = loader()
    whole.sampler.set_epoch(2)
    expected = batches(whole)
    interrupted = loader()
    interrupted.sampler.set_epoch(2)
    it = iter(interrupted)
    seen = [next(it).tolist(), next(it).tolist()]
    state = interrupted.state_dict()
    assert state == {"epoch": 2, "yielded": 6}
    fresh = loader()
    fresh.load_state_dict(state)
    fresh.sampler.set_epoch(2)  # Lightning sets the epoch before the first batch
    assert seen + batches(fresh) == expected
    assert batches(fresh) == expected  # iterated again, it starts from the first batch


def test_a_finished_epoch_resumes_at_the_start_of_the_next():
    """The next epoch's number comes from the state itself, not from a later ``set_epoch``: a multi-process
    iterator draws its first indices as soon as it is made."""
    done = loader()
    batches(done)
    assert done.state_dict() == {"epoch": 0, "yielded": 10}
    fresh = loader()
    fresh.load_state_dict(done.state_dict())
    assert fresh.state_dict() == {"epoch": 1, "yielded": 0}
    reference = loader()
    reference.sampler.set_epoch(1)
    assert batches(fresh) == batches(reference)


def test_the_datamodule_train_loader_is_stateful_for_lightning():
    dm = SegmentationDataModule(num_samples={"train": 4, "val": 2}, image_size=32, batch_size=2, seed=0)
    dm.setup("fit")
    assert isinstance(dm.train_dataloader(), _Stateful) and not isinstance(dm.val_dataloader(), _Stateful)
    assert len(dm.train_dataloader()) == 2 and sorted(indices(dm.train_dataloader().sampler)) == [0, 1, 2, 3]


class Corner(torch.utils.data.Dataset):
    """A 4x4 image whose top-left value says which flips the transform applied (0: none, 3: h, 12: v, 15: both)."""

    def __init__(self, transform) -> None:
        self.transform = transform

    def __len__(self) -> int:
        return 64

    def __getitem__(self, i: int) -> int:
        return int(self.transform(image=np.arange(16, dtype=np.float32).reshape(4, 4))["image"][0, 0])


def test_an_items_augmentation_depends_on_its_draw_alone_and_transforms_draw_independently():
    """The same draw gives the same augmentation whatever came before; and the flips are not one coin: a Compose
    built with ``seed=`` gives each of its transforms an identical generator (albumentations 2.0), so a
    horizontal and a vertical flip of p=0.5 would always fire together. Reseeded per item, they share one
    generator and draw in turn."""

    def flips():
        return A.Compose([A.HorizontalFlip(p=0.5), A.VerticalFlip(p=0.5)], seed=0)

    seeded_alone = Corner(flips())
    assert sorted({seeded_alone[0] for _ in range(64)}) == [0, 15]  # the seeded Compose on its own: one coin
    transform = flips()
    data = SeededAugmentation(Corner(transform), transform)
    corners = [data[Draw(0, seed)] for seed in range(64)]
    assert [data[Draw(0, seed)] for seed in reversed(range(64))] == corners[::-1]
    assert set(corners) == {0, 3, 12, 15}


def test_workers_give_the_same_batches_and_resume_exactly():
    """num_workers=2 (which fetch batches ahead) gives num_workers=0's augmented batches, and its state after
    one batch is one batch, so a loader resumed from it yields the remaining batches of the epoch."""

    def train_loader(workers: int) -> ResumableDataLoader:
        dm = SegmentationDataModule(
            num_samples={"train": 6, "val": 2}, image_size=32, batch_size=2, seed=5, num_workers=workers
        )
        dm.setup("fit")
        dl = dm.train_dataloader()
        dl.sampler.set_epoch(1)
        return dl

    expected = [b["image"] for b in train_loader(0)]
    with_workers = train_loader(2)
    assert all(torch.equal(a, b["image"]) for a, b in zip(expected, with_workers, strict=True))
    it = iter(with_workers)
    first = next(it)["image"]
    state = with_workers.state_dict()
    assert state == {"epoch": 1, "yielded": 2}  # not the batches the workers have fetched ahead
    del it
    fresh = train_loader(2)
    fresh.load_state_dict(state)
    fresh.sampler.set_epoch(1)
    rest = [b["image"] for b in fresh]
    assert len(rest) == 2 and all(torch.equal(a, b) for a, b in zip(expected, [first, *rest], strict=True))
    assert not torch.equal(expected[0], expected[1])


def train_loader_of(workers: int, epoch: int | None = None) -> ResumableDataLoader:
    dm = SegmentationDataModule(
        num_samples={"train": 6, "val": 2}, image_size=32, batch_size=2, seed=5, num_workers=workers
    )
    dm.setup("fit")
    dl = dm.train_dataloader()
    if epoch is not None:
        dl.sampler.set_epoch(epoch)
    return dl


def images(batches_) -> list[torch.Tensor]:
    return [b["image"] for b in batches_]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return len(a) == len(b) and all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("workers", [0, 2])
def test_a_pass_draws_the_epoch_set_after_its_iterator_is_made(workers):
    """Lightning makes a run's first training iterator before it calls ``set_epoch``; worker processes are
    handed indices as soon as a multi-process iterator exists. The pass begins at its first batch, so it draws
    the epoch set in between (made eagerly, a run resumed at an epoch's end with workers drew the finished
    epoch's order and augmentation again)."""
    expected = images(train_loader_of(0, epoch=3))
    dl = train_loader_of(workers)
    it = iter(dl)
    dl.sampler.set_epoch(3)
    assert same(images(it), expected)
    assert not same(images(train_loader_of(0, epoch=0)), expected)


def test_the_datamodule_carries_the_place_to_a_loader_made_after_or_before_the_restore():
    """Lightning drops a stateful loader's place when the loader was made before the checkpoint's loops were
    restored (``estimated_stepping_batches`` in ``configure_optimizers`` with a ``max_epochs`` limit); the
    datamodule's own state is restored first and puts the place into the loader it makes, or into the one it
    made already."""
    expected = images(train_loader_of(0, epoch=1))
    dm = SegmentationDataModule(num_samples={"train": 6, "val": 2}, image_size=32, batch_size=2, seed=5)
    dm.setup("fit")
    dl = dm.train_dataloader()
    dl.sampler.set_epoch(1)
    it = iter(dl)
    first = next(it)["image"]
    state = dm.state_dict()
    assert state == {"train_loader": {"epoch": 1, "yielded": 2}}
    for made_before in (False, True):
        resumed = SegmentationDataModule(num_samples={"train": 6, "val": 2}, image_size=32, batch_size=2, seed=5)
        resumed.setup("fit")
        early = resumed.train_dataloader() if made_before else None
        resumed.load_state_dict(state)
        assert resumed.state_dict() == state  # a pending place is saved again as it is
        dl = early if made_before else resumed.train_dataloader()
        assert same([first, *images(dl)], expected), made_before
        assert same(images(resumed.train_dataloader()), images(train_loader_of(0, epoch=0)))  # used once
    assert SegmentationDataModule().state_dict() == {}


class Tiny(L.LightningModule):
    """One convolution; records the names of the items of every training batch. Its schedule's length comes
    from ``trainer.estimated_stepping_batches``, as the real modules' does."""

    def __init__(self) -> None:
        super().__init__()
        self.conv = torch.nn.Conv2d(1, 1, 3, padding=1)
        self.seen: list[list[str]] = []

    def training_step(self, batch, batch_idx):
        self.seen.append(list(batch["name"]))
        return self.conv(batch["image"]).mean()

    def configure_optimizers(self):
        from functools import partial

        from angionav.optim import configure_optimizers, warmup_cosine

        return configure_optimizers(self, partial(torch.optim.SGD, lr=0.1), warmup_cosine)


class SaveAtStep(L.Callback):
    def __init__(self, path, step: int) -> None:
        self.path, self.step = path, step

    def on_train_batch_end(self, trainer, *args) -> None:
        if trainer.global_step == self.step:
            trainer.save_checkpoint(self.path)


@pytest.mark.parametrize("limit", ["max_epochs", "max_steps"])
def test_lightning_resumes_mid_epoch_at_the_checkpoints_place(tmp_path, limit):
    """A run resumed from a mid-epoch checkpoint is fed the batches the uninterrupted run was fed after it,
    with the schedule's length read from ``estimated_stepping_batches`` and an epoch limit (Lightning issue
    #20550: its own restore of the loader is skipped there) or a step limit."""

    def fit(callbacks, ckpt_path=None) -> list[list[str]]:
        dm = SegmentationDataModule(num_samples={"train": 8, "val": 2}, image_size=32, batch_size=2, seed=7)
        module = Tiny()
        stop = {"max_epochs": 3} if limit == "max_epochs" else {"max_steps": 12, "max_epochs": -1}
        trainer = L.Trainer(
            **stop,
            limit_val_batches=0,
            logger=False,
            enable_checkpointing=False,
            enable_progress_bar=False,
            enable_model_summary=False,
            callbacks=callbacks,
            default_root_dir=tmp_path,
        )
        trainer.fit(module, datamodule=dm, ckpt_path=ckpt_path)
        return module.seen

    ckpt = tmp_path / "step5.ckpt"
    whole = fit([SaveAtStep(ckpt, 5)])
    assert len(whole) == 12
    assert fit([], ckpt_path=str(ckpt)) == whole[5:]


@pytest.mark.parametrize("workers", [0, 2])
def test_no_loader_draws_the_global_random_state(workers):
    """Making an iterator draws a worker base seed; from the global torch RNG, a validation pass would move the
    training process's dropout (with persistent workers on the first pass only: one draw more after a resume)."""
    dm = SegmentationDataModule(
        num_samples={"train": 4, "val": 2}, image_size=32, batch_size=2, seed=0, num_workers=workers
    )
    dm.setup("fit")
    for loader_, n_batches in ((dm.val_dataloader(), 1), (dm.train_dataloader(), 2)):
        for _ in range(2):  # the first pass starts persistent workers, the second reuses them
            state = torch.get_rng_state()
            assert len(list(loader_)) == n_batches
            assert torch.equal(torch.get_rng_state(), state)
