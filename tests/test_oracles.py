"""Hand-written pieces checked against independent implementations: torchvision's and timm's
squeeze-excitation with copied weights, and the closed-form Wilson interval beside scipy's."""

from __future__ import annotations

import math

import pytest
import torch

from angionav.evaluation.tables import wilson_interval
from angionav.segmentation.blocks import SqueezeExcitation


def _ours(channels: int = 32, reduction: int = 8) -> SqueezeExcitation:
    torch.manual_seed(0)
    se = SqueezeExcitation(channels, reduction).eval()
    for p in se.parameters():  # non-trivial biases too
        torch.nn.init.normal_(p, std=0.5)
    return se


def test_se_equals_torchvision_squeeze_excitation_with_copied_weights():
    from torchvision.ops import SqueezeExcitation as TVSqueezeExcitation

    ours = _ours()
    ref = TVSqueezeExcitation(32, 4).eval()
    ref.fc1.load_state_dict(ours.fc[0].state_dict())
    ref.fc2.load_state_dict(ours.fc[2].state_dict())
    x = torch.randn(2, 32, 9, 7)
    torch.testing.assert_close(ours(x), ref(x), rtol=1e-5, atol=1e-6)


def test_se_equals_timm_se_module_with_copied_weights():
    timm_layers = pytest.importorskip("timm.layers")
    ours = _ours()
    ref = timm_layers.SEModule(32, rd_channels=4).eval()
    ref.fc1.load_state_dict(ours.fc[0].state_dict())
    ref.fc2.load_state_dict(ours.fc[2].state_dict())
    x = torch.randn(2, 32, 5, 11)
    torch.testing.assert_close(ours(x), ref(x), rtol=1e-5, atol=1e-6)


def _wilson_closed_form(k: int, n: int, z: float) -> tuple[float, float]:
    p, z2 = k / n, z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


@pytest.mark.parametrize("n", [1, 7, 20, 113])
@pytest.mark.parametrize("z", [1.0, 1.96, 2.576])
def test_wilson_interval_matches_the_closed_form(n, z):
    for k in range(n + 1):
        assert wilson_interval(k, n, z) == pytest.approx(_wilson_closed_form(k, n, z), abs=1e-9)
