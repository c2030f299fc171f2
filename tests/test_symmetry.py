"""Symmetries of the square (angionav.symmetry) and test-time augmentation of the segmenter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from angionav.errors import ConfigError
from angionav.segmentation.inference import Segmenter
from angionav.symmetry import TTA_CHOICES, dihedral, dihedral_inverse, symmetric_mean


def test_each_symmetry_is_undone_by_its_inverse_and_the_sets_are_distinct():
    x = torch.arange(12.0).reshape(1, 1, 3, 4)  # not square: the turns swap the axes
    for name, syms in TTA_CHOICES.items():
        seen = set()
        for k, flip in syms:
            y = dihedral(x, k, flip)
            assert torch.equal(dihedral_inverse(y, k, flip), x), (name, k, flip)
            seen.add((tuple(y.shape), tuple(y.flatten().tolist())))
        assert len(seen) == len(syms)  # no symmetry listed twice
    assert {tuple(dihedral(x, k, f).shape) for k, f in TTA_CHOICES["flips"]} == {(1, 1, 3, 4)}  # flips keep the shape


def test_symmetric_mean_of_an_equivariant_map_is_the_map_and_of_a_ramp_its_average():
    x = torch.rand(2, 1, 6, 6, generator=torch.Generator().manual_seed(0))
    for tta in TTA_CHOICES:
        torch.testing.assert_close(symmetric_mean(torch.sigmoid, x, tta), torch.sigmoid(x))
    # a map that is not equivariant: it adds the column index; over the four flips the ramp averages to its mean
    ramp = torch.arange(6.0).expand(6, 6)
    out = symmetric_mean(lambda y: y + ramp, x, "flips")
    torch.testing.assert_close(out, x + ramp.mean())
    with pytest.raises(ValueError, match="tta='both'"):
        symmetric_mean(torch.sigmoid, x, "both")


def _corner_net() -> nn.Module:
    """A small conv net that is not flip-equivariant (an asymmetric 3 x 3 kernel), so augmentation changes it."""
    torch.manual_seed(0)
    net = nn.Sequential(nn.Conv2d(1, 4, 3, padding=1), nn.ReLU(), nn.Conv2d(4, 1, 3, padding=1))
    return net.eval()


def test_flip_augmented_probabilities_are_the_mean_over_the_flipped_images():
    net = _corner_net()
    image = np.random.default_rng(0).random((24, 40)).astype(np.float32)
    plain = Segmenter(net)
    tta = Segmenter(net, tta="flips")
    expected = np.mean(
        [
            plain.predict_probs(image),
            plain.predict_probs(image[:, ::-1].copy())[:, ::-1],
            plain.predict_probs(image[::-1].copy())[::-1],
            plain.predict_probs(image[::-1, ::-1].copy())[::-1, ::-1],
        ],
        axis=0,
    )
    got = tta.predict_probs(image)
    np.testing.assert_allclose(got, expected, atol=1e-6)
    assert np.abs(got - plain.predict_probs(image)).max() > 1e-4  # the augmentation did something
    # and the augmented prediction commutes with a flip of the image
    np.testing.assert_allclose(tta.predict_probs(image[:, ::-1].copy())[:, ::-1], got, atol=1e-6)


def test_augmented_tiles_equal_the_augmented_whole_image_on_one_tile():
    net = _corner_net()
    image = np.random.default_rng(1).random((32, 32)).astype(np.float32)
    seg = Segmenter(net, tta="dihedral")
    np.testing.assert_allclose(seg.predict_tiled(image, 32), seg.predict_probs(image), atol=1e-6)


def test_an_unknown_augmentation_is_a_one_line_config_error(tmp_path):
    from test_native import _model_folder

    folder = _model_folder(tmp_path)
    with pytest.raises(ConfigError, match="tta=rotate: use one of none, flips, dihedral"):
        Segmenter.from_run(folder, tta="rotate")
    assert Segmenter.from_run(folder, tta="flips").tta == "flips"


def test_plan_and_segment_configs_hand_tta_to_the_segmenter(tmp_path, capsys):
    import cv2
    from hydra import compose, initialize_config_dir
    from test_native import _model_folder

    import segment
    from angionav.pipeline import Pipeline

    folder = _model_folder(tmp_path)
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((32, 32), np.uint8))
    conf = str(Path(__file__).resolve().parents[1] / "conf")
    with initialize_config_dir(config_dir=conf, version_base="1.3"):
        plan = compose("plan", [f"segmentation_run={folder}", "reasoning_run=null", "planner=dijkstra", "tta=flips"])
        default = compose("plan", [f"segmentation_run={folder}", "reasoning_run=null", "planner=dijkstra"])
        seg_cfg = compose("segment", [f"segmentation_run={folder}", f"input={tmp_path / 'a.png'}", "tta=bogus"])
    assert Pipeline.from_config(plan).segmenter.tta == "flips"
    assert Pipeline.from_config(default).segmenter.tta == "none"
    with pytest.raises(SystemExit):
        segment.run(seg_cfg)
    assert "tta=bogus: use one of none, flips, dihedral" in capsys.readouterr().err
