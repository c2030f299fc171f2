"""Shared test fixtures: repository paths, the optional real data, and quiet, offline defaults."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import angionav.data.phantom.config  # noqa: F401  (Hydra ConfigStore: schema/phantom, as train.py registers it)

os.environ.setdefault("NO_ALBUMENTATIONS_UPDATE", "1")
os.environ.setdefault("WANDB_MODE", "disabled")

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
ARCADE_ROOT = SHARED_DATA / "arcade"
CIMAT_ROOT = SHARED_DATA / "cimat_angios80"


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


@pytest.fixture(scope="session")
def arcade_root() -> Path:
    if not (ARCADE_ROOT / "syntax" / "val" / "images").is_dir():
        pytest.skip(f"real ARCADE data not found at {ARCADE_ROOT} (../shared/data/arcade from the repo root)")
    return ARCADE_ROOT


@pytest.fixture(scope="session")
def cimat_root() -> Path:
    if not (CIMAT_ROOT / "Angios_40_training").is_dir():
        pytest.skip(f"real CIMAT data not found at {CIMAT_ROOT} (../shared/data/cimat_angios80 from the repo root)")
    return CIMAT_ROOT


@pytest.fixture(autouse=True, scope="session")
def _few_threads():
    import torch

    torch.set_num_threads(min(2, torch.get_num_threads()))


# Fixtures that train tiny models in subprocesses (train.py, module-scoped): every test that uses one is in the
# integration tier, deselected by default (`make test-slow` runs it).
_SUBPROCESS_FIXTURES = {"sweep", "rows", "runs", "bundles"}


def pytest_collection_modifyitems(config, items) -> None:
    for item in items:
        if _SUBPROCESS_FIXTURES & set(getattr(item, "fixturenames", ())) and item.path.name in (
            "test_evaluate.py",
            "test_figures.py",
        ):
            item.add_marker(pytest.mark.integration)
