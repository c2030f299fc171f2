"""Phantom datasets on disk and in torch: round trips, names, seeds and transforms."""

import json
import subprocess
import sys

import albumentations as A
import cv2
import numpy as np
import pytest
import torch

from angionav.data.phantom import (
    PhantomSegmentationDataset,
    generate_phantom,
    load_phantom_ground_truth,
    write_phantom_dataset,
)
from angionav.data.phantom.cli import main

SMALL = {"size": 64}


def test_dataset_items_follow_the_seed_and_conventions():
    ds = PhantomSegmentationDataset(3, seed=10, config=SMALL)
    assert len(ds) == 3
    item = ds[1]
    assert item["name"] == "phantom_11"
    assert item["image"].shape == (1, 64, 64) and item["image"].dtype == torch.float32
    assert item["mask"].shape == (1, 64, 64) and set(item["mask"].unique().tolist()) <= {0.0, 1.0}
    sample = generate_phantom(11, SMALL)
    np.testing.assert_array_equal(item["image"][0].numpy(), sample.image)
    np.testing.assert_array_equal(item["mask"][0].numpy(), sample.mask.astype(np.float32))
    assert ds[-1]["name"] == "phantom_12"
    with pytest.raises(IndexError, match="out of range for 3"):
        ds[3]


def test_dataset_applies_an_albumentations_transform_on_numpy():
    flip = A.Compose([A.HorizontalFlip(p=1.0)])
    plain, flipped = PhantomSegmentationDataset(1, 5, SMALL)[0], PhantomSegmentationDataset(1, 5, SMALL, flip)[0]
    torch.testing.assert_close(flipped["image"], plain["image"].flip(-1))
    torch.testing.assert_close(flipped["mask"], plain["mask"].flip(-1))


def test_written_dataset_round_trips(tmp_path):
    root = write_phantom_dataset(tmp_path / "ph", 2, seed=7, config=SMALL)
    index = json.loads((root / "index.json").read_text())
    assert [s["name"] for s in index["samples"]] == ["phantom_7", "phantom_8"]
    assert index["config"]["size"] == 64
    original = generate_phantom(8, SMALL)
    back = load_phantom_ground_truth(root / "gt" / "phantom_8.json")
    np.testing.assert_allclose(back.image, original.image, atol=0.5 / 255 + 1e-6)  # 8-bit PNG
    np.testing.assert_array_equal(back.mask, original.mask)
    np.testing.assert_array_equal(back.vessel_id, original.vessel_id)
    assert [v.name for v in back.vessels] == [v.name for v in original.vessels]
    for v, w in zip(back.vessels, original.vessels):
        assert (v.parent, v.branch_index) == (w.parent, w.branch_index)
        np.testing.assert_allclose(v.points_3d, w.points_3d, atol=1e-4)
        np.testing.assert_allclose(v.points_rc, w.points_rc, atol=1e-4)
        np.testing.assert_allclose(v.radius_mm, w.radius_mm, atol=1e-4)
    assert len(back.crossings) == len(original.crossings)
    for c, d in zip(back.crossings, original.crossings):
        assert (c.a, c.b, c.index_a, c.index_b, c.area_px) == (d.a, d.b, d.index_a, d.index_b, d.area_px)
        assert c.depth_separation_mm == pytest.approx(d.depth_separation_mm)
    assert [(r.target, r.vessels, r.crossings) for r in back.routes] == [
        (r.target, r.vessels, r.crossings) for r in original.routes
    ]
    assert back.spacing == pytest.approx(original.spacing) and back.geometry == original.geometry


def test_ground_truth_without_pngs_loads_with_empty_pixels(tmp_path):
    root = write_phantom_dataset(tmp_path / "ph", 1, seed=0, config=SMALL)
    for sub in ("images", "masks", "vessel_ids"):
        (root / sub / "phantom_0.png").unlink()
    back = load_phantom_ground_truth(root / "gt" / "phantom_0.json")
    assert back.image.size == 0 and back.mask.size == 0 and back.vessel_id.size == 0
    assert len(back.vessels) == len(generate_phantom(0, SMALL).vessels)


def test_cli_writes_images_masks_and_json(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "cli"), "--num", "2", "--seed", "3", "--size", "64"]) == 0
    assert "wrote 2 phantom images" in capsys.readouterr().out
    image = cv2.imread(str(tmp_path / "cli" / "images" / "phantom_4.png"), cv2.IMREAD_UNCHANGED)
    mask = cv2.imread(str(tmp_path / "cli" / "masks" / "phantom_4.png"), cv2.IMREAD_UNCHANGED)
    assert image.shape == (64, 64) and image.dtype == np.uint8
    assert set(np.unique(mask).tolist()) <= {0, 255}
    np.testing.assert_array_equal(mask > 0, generate_phantom(4, SMALL).mask)


@pytest.mark.integration
def test_cli_runs_as_a_module(tmp_path):
    out = tmp_path / "mod"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "angionav.data.phantom.cli",
            "--out",
            str(out),
            "--num",
            "1",
            "--size",
            "32",
            "--trees",
            "right",
        ],
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert result.returncode == 0, result.stderr
    gt = json.loads((out / "gt" / "phantom_0.json").read_text())
    assert gt["geometry"]["tree"] == "right" and gt["shape"] == [32, 32]
