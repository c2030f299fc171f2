"""Datasets: ARCADE polygons become the union mask, CIMAT splits, resizing, augmentation switches, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT, load_arcade_sample, rasterise_yolo_polygons
from angionav.data.cimat import list_cimat_pairs
from angionav.data.datamodule import SegmentationDataModule, resize_pair
from angionav.data.errors import DatasetError
from angionav.data.transforms import build_augmentation


def test_yolo_polygons_rasterise_to_segment_map(tmp_path):
    label = tmp_path / "1.txt"
    # class 5 (segment 6): square 0.25..0.5 of a 64 image = pixels 16..32; class 0 (segment 1): a triangle
    label.write_text("5 0.25 0.25 0.5 0.25 0.5 0.5 0.25 0.5\n0 0.75 0.75 0.9 0.75 0.75 0.9\n")
    seg = rasterise_yolo_polygons(label, (64, 64))
    assert seg[20, 20] == 5 and seg[17, 31] == 5
    assert seg[10, 10] == -1 and seg[40, 40] == -1
    assert seg[49, 49] == 0
    square = (seg == 5).sum()
    assert 16 * 16 <= square <= 17 * 17  # the filled square, boundary pixels included


def test_syntax_tables_are_consistent():
    assert len(SYNTAX_NAMES) == 25
    assert set(SYNTAX_PARENT) == set(SYNTAX_NAMES)
    for name, parents in SYNTAX_PARENT.items():
        assert all(p in SYNTAX_PARENT for p in parents), name
    assert SYNTAX_PARENT["1"] == () and SYNTAX_PARENT["5"] == ()


@pytest.mark.real_data
def test_arcade_mask_is_union_of_segments(arcade_root):
    sample = load_arcade_sample(arcade_root, "val", "1")
    assert sample.image.shape == (512, 512) and sample.image.dtype == np.float32
    assert np.array_equal(sample.mask, sample.segment_map >= 0)
    assert 0.01 < sample.mask.mean() < 0.2
    # vessels are dark: contrast between vessel and background pixels
    assert sample.image[sample.mask].mean() < sample.image[~sample.mask].mean()


@pytest.mark.real_data
def test_cimat_splits_are_disjoint(cimat_root):
    train, val, test = (list_cimat_pairs(cimat_root, s) for s in ("train", "val", "test"))
    assert (len(train), len(val), len(test)) == (32, 8, 40)
    assert not {p for p, _ in train} & {p for p, _ in val}


def test_resize_keeps_binary_mask():
    image = np.random.default_rng(0).random((128, 128), dtype=np.float32)
    mask = np.zeros((128, 128), bool)
    mask[:, 60:68] = True
    small_image, small_mask = resize_pair(image, mask, 64)
    assert small_image.shape == (64, 64) and set(np.unique(small_mask)) <= {0, 1}
    assert small_mask[:, 30:34].all() and small_mask.sum() == 64 * 4


def test_each_augmentation_can_be_switched_off():
    names = [
        "hflip",
        "vflip",
        "rotate90",
        "brightness_contrast",
        "blur",
        "noise",
        "gamma",
        "zoom",
        "shift",
        "elastic",
        "crop_resize",
    ]
    assert build_augmentation(64, **{n: 0.0 for n in names}) is None
    for name in names:
        only = build_augmentation(64, **{n: (1.0 if n == name else 0.0) for n in names})
        assert len(only.transforms) == 1
    hflip = build_augmentation(64, **{n: (1.0 if n == "hflip" else 0.0) for n in names})
    image = np.arange(64 * 64, dtype=np.float32).reshape(64, 64) / 4096
    out = hflip(image=image, mask=np.zeros((64, 64), np.uint8))
    assert np.allclose(out["image"], image[:, ::-1])


def test_missing_dataset_root_names_the_path(tmp_path):
    dm = SegmentationDataModule(source="arcade", root=str(tmp_path / "nowhere"), image_size=64)
    with pytest.raises(DatasetError, match="nowhere"):
        dm.setup("fit")


@pytest.mark.real_data
def test_arcade_datamodule_batches(arcade_root):
    dm = SegmentationDataModule(
        source="arcade",
        root=str(arcade_root),
        image_size=128,
        batch_size=2,
        max_images={"train": 4, "val": 2},
        augment={"hflip": 0.5},
    )
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))
    assert batch["image"].shape == (2, 1, 128, 128) and batch["mask"].dtype == torch.float32
    assert set(torch.unique(batch["mask"]).tolist()) <= {0.0, 1.0}
    assert len(dm.val_dataloader().dataset) == 2
