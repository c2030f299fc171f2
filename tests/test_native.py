"""Native-resolution segmentation: random training crops, whole-image validation, tiled inference, segment.py."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from torch import nn

from angionav.data.datamodule import SegmentationDataModule
from angionav.segmentation.inference import Segmenter

ARCADE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "arcade"
needs_arcade = pytest.mark.skipif(not (ARCADE / "syntax" / "val").is_dir(), reason="ARCADE data not present")


def _where(big: np.ndarray, crop: np.ndarray) -> tuple[float, tuple[int, int]]:
    """(smallest squared difference, (row, col)) of ``crop`` slid over ``big``."""
    res = cv2.matchTemplate(big.astype(np.float32), crop.astype(np.float32), cv2.TM_SQDIFF)
    lo, _, loc, _ = cv2.minMaxLoc(res)
    return lo, (loc[1], loc[0])


def test_phantom_training_crops_are_windows_of_the_whole_image():
    dm = SegmentationDataModule(
        source="phantom", image_size=64, crop_size=32, augment={}, seed=0, num_samples={"train": 2, "val": 1, "test": 1}
    )
    whole = SegmentationDataModule(source="phantom", image_size=64, augment={}, num_samples={"train": 2})
    item, full = dm.dataset("train")[0], whole.dataset("train")[0]
    assert item["image"].shape == (1, 32, 32) and dm.dataset("val")[0]["image"].shape == (1, 64, 64)
    err, (r, c) = _where(full["image"][0].numpy(), item["image"][0].numpy())
    assert err < 1e-6
    assert torch.equal(item["mask"][0], full["mask"][0, r : r + 32, c : c + 32])


@needs_arcade
def test_arcade_native_items_keep_the_label_raster():
    from angionav.data.arcade import load_arcade_sample

    dm = SegmentationDataModule(
        source="arcade",
        root=str(ARCADE),
        image_size=None,
        crop_size=128,
        augment={},
        seed=0,
        max_images={"train": 2, "val": 2},
    )
    val = dm.dataset("val")[0]
    sample = load_arcade_sample(ARCADE, "val", dm.dataset("val").names[0])
    assert val["image"].shape == (1, 512, 512)
    assert np.array_equal(val["mask"][0].numpy().astype(bool), sample.mask)  # the native raster, unresized
    crop = dm.dataset("train")[1]
    assert crop["image"].shape == (1, 128, 128)
    native = load_arcade_sample(ARCADE, "train", dm.dataset("train").names[1])
    err, (r, c) = _where(native.image, crop["image"][0].numpy())
    assert err < 1e-6
    assert np.array_equal(crop["mask"][0].numpy().astype(bool), native.mask[r : r + 128, c : c + 128])


def test_native_scale_config_composes_without_a_resize():
    from hydra import compose, initialize_config_dir

    conf = Path(__file__).resolve().parents[1] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        cfg = compose("train", overrides=["experiment=arcade_native_cpu"])
    assert cfg.data.image_size is None and cfg.data.crop_size == 256 and cfg.data.source == "arcade"
    assert cfg.optimizer.lr == pytest.approx(3e-3)


def test_tile_blending_equals_whole_image_on_one_tile():
    from angionav.segmentation.scarunet import SCARUNet

    torch.manual_seed(0)
    seg = Segmenter(SCARUNet(base_width=4, depth=2).eval(), size_multiple=4)
    image = np.random.default_rng(0).random((64, 64)).astype(np.float32)
    whole = seg.predict_probs(image)
    np.testing.assert_allclose(seg.predict_tiled(image, 64), whole, atol=1e-6)
    assert np.abs(whole - 0.5).max() > 1e-3  # not a constant output


def test_gaussian_tiles_of_a_pointwise_net_equal_the_whole_image():
    net = nn.Conv2d(1, 1, 1)
    with torch.no_grad():
        net.weight.fill_(4.0), net.bias.fill_(-2.0)
    seg = Segmenter(net.eval(), tile_size=32)
    image = np.random.default_rng(1).random((80, 112)).astype(np.float32)
    expected = 1 / (1 + np.exp(-(4 * image - 2)))
    np.testing.assert_allclose(seg.predict_probs(image), expected, atol=1e-5)  # blended from 32 px tiles


def _model_folder(tmp_path: Path) -> Path:
    """A shipped-model folder (model.pt fp16 state dict + config.yaml) of a tiny SCAR-UNet."""
    from hydra.utils import instantiate

    cfg = OmegaConf.create(
        {
            "model": {"_target_": "angionav.segmentation.scarunet.SCARUNet", "base_width": 4, "depth": 2},
            "module": {"threshold": 0.5},
            "data": {"image_size": None},
        }
    )
    net = instantiate(cfg.model)
    folder = tmp_path / "model"
    folder.mkdir()
    torch.save({k: v.half() for k, v in net.state_dict().items()}, folder / "model.pt")
    OmegaConf.save(cfg, folder / "config.yaml")
    return folder


def test_segment_writes_masks_at_the_image_size_and_reports_bad_files(tmp_path, capsys):
    import segment

    folder = _model_folder(tmp_path)
    inputs = tmp_path / "in"
    inputs.mkdir()
    rng = np.random.default_rng(0)
    cv2.imwrite(str(inputs / "a.png"), (rng.random((70, 90)) * 255).astype(np.uint8))
    (inputs / "broken.png").write_bytes(b"not a png")
    cfg = OmegaConf.load(Path(segment.__file__).parent / "conf" / "segment.yaml")
    cfg.input, cfg.output, cfg.segmentation_run, cfg.save_prob = str(inputs), str(tmp_path / "out"), str(folder), True
    status = segment.run(cfg)
    err = capsys.readouterr().err
    assert status == 2
    assert [line for line in err.splitlines() if line.startswith("error:")] == [
        line for line in err.splitlines() if "broken.png" in line and line.startswith("error:")
    ]
    mask = cv2.imread(str(tmp_path / "out" / "a_mask.png"), cv2.IMREAD_UNCHANGED)
    prob = cv2.imread(str(tmp_path / "out" / "a_prob.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (70, 90) and set(np.unique(mask)) <= {0, 255} and prob.dtype == np.uint16
    seg = Segmenter.from_run(folder)
    expected = seg.probs_at_image_size(cv2.imread(str(inputs / "a.png"), cv2.IMREAD_GRAYSCALE) / 255.0)
    assert np.array_equal(mask == 255, expected >= 0.5)
    np.testing.assert_allclose(prob / 65535.0, expected, atol=2e-5)
