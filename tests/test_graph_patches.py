"""Node patch crops, normalisation and the two patch encoders (ResNet-18, a segmentation encoder)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from torch import nn

from angionav.graph import patches as P
from angionav.graph.patches import PatchEmbedder, crop_patches, normalise_patches, resnet18_trunk

torch.set_num_threads(1)


def test_crop_is_centred_and_reflects_at_the_border() -> None:
    image = np.arange(64 * 64, dtype=np.float32).reshape(64, 64)
    rc = np.array([[10, 20], [0, 0], [63, 63]])
    p = crop_patches(image, rc, 32)
    assert p.shape == (3, 32, 32)
    assert p[0, 16, 16] == image[10, 20]
    np.testing.assert_array_equal(p[0, 6:, 4:], image[0:26, 8:36])
    # Reflection without repeating the edge pixel: one step outside row 0 is row 1.
    assert p[1, 15, 16] == image[1, 0] and p[1, 16, 15] == image[0, 1]
    assert p[2, 17, 16] == image[62, 63]


def test_normalised_patches_have_zero_mean_unit_variance() -> None:
    rng = np.random.default_rng(0)
    p = normalise_patches(rng.random((4, 16, 16)).astype(np.float32) * 5 + 2)
    np.testing.assert_allclose(p.mean(axis=(1, 2)), 0, atol=1e-5)
    np.testing.assert_allclose(p.std(axis=(1, 2)), 1, atol=1e-4)
    assert not normalise_patches(np.ones((1, 8, 8), np.float32)).any()


@pytest.fixture
def image() -> np.ndarray:
    rng = np.random.default_rng(1)
    return rng.random((64, 64)).astype(np.float32)


def test_resnet18_embedding_shape_warning_and_contrast_invariance(image: np.ndarray, monkeypatch) -> None:
    monkeypatch.setattr(P, "_warned_random", False)
    torch.manual_seed(0)
    with pytest.warns(UserWarning, match="randomly initialised"):
        emb = PatchEmbedder("resnet18", patch_sizes=(32, 64, 96))
    rc = np.array([[5, 5], [32, 40], [60, 10]])
    f = emb.embed(image, rc)
    assert f.shape == (3, 3 * 512) and f.dtype == np.float32 and emb.feature_dim == 1536
    # Patches are normalised, so a brightness/contrast change of the image changes nothing.
    np.testing.assert_allclose(emb.embed(0.3 * image + 0.5, rc), f, rtol=1e-3, atol=1e-4)
    assert not np.allclose(f[0], f[1])  # different neighbourhoods, different embeddings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        PatchEmbedder("resnet18", patch_sizes=(32,))  # warned once already


def test_resnet18_loads_local_weights_and_reports_a_missing_file(tmp_path, image: np.ndarray) -> None:
    torch.manual_seed(3)
    reference = resnet18_trunk().eval()
    path = tmp_path / "resnet18.pt"
    torch.save(reference.state_dict(), path)
    emb = PatchEmbedder("resnet18", patch_sizes=(32,), weights_path=path)
    rc = np.array([[20, 20]])
    x = torch.from_numpy(normalise_patches(crop_patches(image, rc, 32))).unsqueeze(1).expand(-1, 3, -1, -1)
    with torch.inference_mode():
        np.testing.assert_allclose(emb.embed(image, rc), reference(x).numpy(), rtol=1e-4, atol=1e-5)
    with pytest.raises(FileNotFoundError, match="nothing is downloaded"):
        PatchEmbedder("resnet18", weights_path=tmp_path / "absent.pt")


def test_segmentation_encoder_is_global_pooled(image: np.ndarray) -> None:
    from angionav.segmentation.scarunet import SCARUNet

    torch.manual_seed(0)
    net = SCARUNet(base_width=4, depth=2, aspp_rates=(1, 2, 3))
    emb = PatchEmbedder("segmentation", patch_sizes=(32, 64), segmentation_encoder=net)
    rc = np.array([[10, 10], [40, 50]])
    f = emb.embed(image, rc)
    assert f.shape == (2, 2 * net.context_channels)
    with torch.inference_mode():  # un-normalised [0, 1] patches by default for this encoder
        x = torch.from_numpy(crop_patches(image, rc, 32)).unsqueeze(1)
        expected = net.encode(x)[-1].mean(dim=(2, 3)).numpy()
    np.testing.assert_allclose(f[:, : net.context_channels], expected, rtol=1e-4, atol=1e-5)
    # Any callable mapping (B, 1, h, w) -> (B, C, h', w') works too.
    conv = nn.Conv2d(1, 7, 3)
    f2 = PatchEmbedder("segmentation", patch_sizes=(32,), segmentation_encoder=conv).embed(image, rc)
    assert f2.shape == (2, 7)


def test_bad_encoder_choices_say_what_is_wrong() -> None:
    with pytest.raises(ValueError, match=r"valid: \['resnet18', 'segmentation'\]"):
        PatchEmbedder("vgg")
    with pytest.raises(ValueError, match="needs segmentation_encoder"):
        PatchEmbedder("segmentation")
    bad = PatchEmbedder("segmentation", patch_sizes=(32,), segmentation_encoder=lambda x: x.flatten(1))
    with pytest.raises(ValueError, match=r"\(B, C, h, w\)"):
        bad.embed(np.zeros((40, 40), np.float32), np.array([[5, 5]]))


def test_unweighted_resnet_is_the_same_function_in_every_process():
    """Caches and planning must see the same random features when no weights are given."""
    import torch

    from angionav.graph.patches import resnet18_trunk

    torch.manual_seed(123)
    a = resnet18_trunk()
    torch.manual_seed(456)
    b = resnet18_trunk()
    assert all(torch.equal(p, q) for p, q in zip(a.state_dict().values(), b.state_dict().values()))
    torch.manual_seed(7)
    expected = torch.rand(3)
    torch.manual_seed(7)
    resnet18_trunk()
    assert torch.equal(torch.rand(3), expected)  # the caller's random stream is left untouched
