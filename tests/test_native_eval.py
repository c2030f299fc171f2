"""native_eval: a model's segmentation scores at each image's own size, on ARCADE or the CIMAT layout."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from test_pipeline import darkness_run

from angionav.data.errors import DatasetError
from angionav.evaluation.native_eval import BASELINES, evaluate_native, main


def _cimat(root: Path, n_train: int = 10, n_test: int = 2) -> Path:
    """A CIMAT-layout folder: a dark bar on a bright 60 x 60 image; the mask marks the bar, or only its top half
    (a label missing a branch) on odd images."""
    for folder, n in (("Angios_40_training", n_train), ("Angios_40_testing", n_test)):
        (root / folder).mkdir(parents=True)
        for k in range(1, n + 1):
            image = np.full((60, 60), 220, np.uint8)
            image[10:50, 28:33] = 40
            mask = np.zeros((60, 60), np.uint8)
            mask[10 : 30 if k % 2 else 50, 28:33] = 255
            cv2.imwrite(str(root / folder / f"{k}.png"), image)
            cv2.imwrite(str(root / folder / f"{k}_gt.png"), mask)
    return root


def test_cimat_scores_against_the_masks(tmp_path):
    root = _cimat(tmp_path / "cimat")
    seg = darkness_run(tmp_path / "seg", image_size=None)
    test = evaluate_native(seg, root, "test", progress=False, dataset="cimat")
    # image 1: half the bar labelled (precision 0.5, Dice 2/3); image 2: all of it (Dice 1)
    assert test["dataset"] == "cimat" and test["n_images"] == 2 and test["per_image"]["name"] == ["1", "2"]
    assert test["per_image"]["dice_img"] == pytest.approx([2 / 3, 1.0])
    assert test["precision"] == pytest.approx(300 / 400) and test["recall"] == pytest.approx(1.0)
    resized = evaluate_native(seg, root, "test", progress=False, dataset="cimat", input_size=32)
    assert resized["model_grid"] == 32 and resized["per_image"]["dice_img"][1] > 0.9  # the bar survives 60 -> 32 -> 60
    val = evaluate_native(seg, root, "val", progress=False, dataset="cimat")
    assert val["n_images"] == 8  # the last eight training images are CIMAT's validation split


def test_cli_writes_json_and_refuses_a_missing_folder(tmp_path, capsys):
    root = _cimat(tmp_path / "cimat")
    seg = darkness_run(tmp_path / "seg", image_size=None)
    out = tmp_path / "scores.json"
    assert main([str(seg), "--dataset", "cimat", "--root", str(root), "--split", "test", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["dice"] == pytest.approx(2 * 300 / (2 * 300 + 100))
    capsys.readouterr()
    assert main([str(seg), "--dataset", "cimat", "--root", str(tmp_path / "none"), "--split", "test"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: CIMAT folder not found")


def test_sanity_rows_separate(tmp_path):
    root = _cimat(tmp_path / "cimat")
    rows = {b: evaluate_native(f"baseline:{b}", root, "test", progress=False, dataset="cimat") for b in BASELINES}
    assert rows["label"]["dice"] == 1.0 and rows["label"]["model"] == "baseline:label"
    assert rows["all"]["precision"] == pytest.approx(300 / 7200) and rows["all"]["recall"] == 1.0
    # random pixels at the training split's vessel fraction (0.042 here) score about that fraction
    assert rows["random"]["dice"] < 0.15
    # the dark bar is a ridge: Sato keeps the training fraction of each image's pixels, mostly on it
    assert rows["sato"]["dice"] > 0.6
    with pytest.raises(DatasetError, match="unknown baseline"):
        evaluate_native("baseline:otsu", root, "test", progress=False, dataset="cimat")
