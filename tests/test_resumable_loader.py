"""The training loader resumes mid-epoch: its sampler's order is a function of (seed, epoch) and its state."""

from __future__ import annotations

import torch
from lightning.fabric.utilities.types import _Stateful

from angionav.data.datamodule import ResumableDataLoader, ResumableRandomSampler, SegmentationDataModule


def loader(n: int = 10, seed: int = 3) -> ResumableDataLoader:
    data = torch.arange(n)
    return ResumableDataLoader(data, batch_size=3, sampler=ResumableRandomSampler(n, seed))


def batches(dl) -> list[list[int]]:
    return [b.tolist() for b in dl]


def test_order_is_a_permutation_fixed_by_seed_and_epoch():
    a, b, c = ResumableRandomSampler(10, 3), ResumableRandomSampler(10, 3), ResumableRandomSampler(10, 4)
    first = list(a)
    assert sorted(first) == list(range(10)) and first == list(b) and first != list(c)
    a.set_epoch(1)
    assert sorted(list(a)) == list(range(10)) and list(a) != first
    state = torch.get_rng_state()
    list(ResumableRandomSampler(10, 3))
    assert torch.equal(torch.get_rng_state(), state)  # the global torch RNG is not drawn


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
    done = loader()
    batches(done)
    fresh = loader()
    fresh.load_state_dict(done.state_dict())
    fresh.sampler.set_epoch(1)
    reference = loader()
    reference.sampler.set_epoch(1)
    assert batches(fresh) == batches(reference)


def test_the_datamodule_train_loader_is_stateful_for_lightning():
    dm = SegmentationDataModule(num_samples={"train": 4, "val": 2}, image_size=32, batch_size=2, seed=0)
    dm.setup("fit")
    assert isinstance(dm.train_dataloader(), _Stateful) and not isinstance(dm.val_dataloader(), _Stateful)
    assert len(dm.train_dataloader()) == 2 and sorted(dm.train_dataloader().sampler) == [0, 1, 2, 3]
