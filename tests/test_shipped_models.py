"""The shipped models under models/ load and reproduce the per-image val Dice their model card states."""

from __future__ import annotations

import json
import re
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


def test_phantom_512_segmenter_reproduces_its_card():
    _check("phantom_scarunet512", needs_arcade=False)


def test_arcade_segmenter_reproduces_its_card():
    _check("arcade_scarunet", needs_arcade=True)


def test_arcade_unet_reproduces_its_card():
    _check("arcade_unet", needs_arcade=True)


def test_phantom_gat_is_small_loads_and_reproduces_committed_table3_rows():
    """models/phantom_gat: under 20 MB, loads as a reasoning run, and re-plans the first committed Table III case
    (gat_transitions and gat_verified, ground-truth mask) to the outcomes experiments/results/table3_cases.csv records."""
    import pandas as pd

    folder = REPO / "models" / "phantom_gat"
    if not (folder / "model.pt").is_file():
        pytest.skip("models/phantom_gat is not shipped in this checkout")
    assert (folder / "model.pt").stat().st_size < 20 * 2**20
    card = (folder / "README.md").read_text()
    assert "task=graph" in card and re.search(r"\| steps \| \d+ \|", card)
    from angionav.evaluation.table3 import Variant, planner_options, run_cases
    from angionav.planning import PLANNERS
    from angionav.planning.cases import read_cases
    from angionav.reasoning.loading import Reasoner

    reasoner = Reasoner.from_run(folder)
    committed = pd.read_csv(REPO / "experiments" / "results" / "table3_cases.csv")
    case = read_cases(REPO / "experiments" / "cases" / "phantom_crossings_test.jsonl")[0]
    options = planner_options(REPO / "conf" / "planner", PLANNERS)
    assert reasoner.verifier is not None and (folder / "route_verifier.pt").stat().st_size < 2**20
    _, per_case = run_cases([case], Variant("", ["gat_transitions", "gat_verified"], True, None, options, reasoner))
    for got in per_case:
        want = committed[(committed["case"] == case.id) & (committed["planner"] == got["planner"])].iloc[0]
        for key in ("topological", "arrival_two_sided", "j_crossing-x_n", "j_crossing-x_ok", "j_bifurcation_ok"):
            assert got[key] == want[key], (got["planner"], key)
