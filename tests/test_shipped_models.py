"""The shipped models under models/ load and reproduce the per-image val Dice their model card states."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ARCADE = REPO.parent / "shared" / "data" / "arcade"


def _check(name: str, needs_arcade: bool) -> None:
    folder = REPO / "models" / name
    if not (folder / "model.pt").is_file():
        pytest.skip(f"models/{name} is not shipped in this checkout")
    if needs_arcade and not (ARCADE / "syntax" / "val").is_dir():
        pytest.skip("ARCADE data (../shared/data/arcade) not present")
    from angionav.evaluation.ship_models import val_check

    assert (folder / "model.pt").stat().st_size < 20 * 2**20
    card = json.loads((folder / "metrics.json").read_text())["val_check"]
    assert card["names"][0] in (folder / "README.md").read_text()
    got = val_check(folder, card["n_images"], data_root=ARCADE if needs_arcade else None)
    assert got["names"] == card["names"]
    assert got["dice_img"] == pytest.approx(card["dice_img"], abs=2e-3)


def test_phantom_segmenter_reproduces_its_card():
    _check("phantom_scarunet", needs_arcade=False)


def test_arcade_segmenter_reproduces_its_card():
    _check("arcade_scarunet", needs_arcade=True)
