"""The closed loop (frames -> tracker -> controller -> wire) and its configuration errors."""

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from angionav.sim.controller import Controller
from angionav.sim.frames import FrameRenderer, synthetic_roadmap
from angionav.sim.loop import run_episode
from angionav.sim.synthetic import ap_carm, side_branch_tree, two_branch_tree
from angionav.sim.tracker import TruthTracker
from angionav.sim.wire import Guidewire, SimTree

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def _two_branch_run(target: int, rotate: bool = True, seed: int = 0, side_branch: bool = False):
    carm = ap_carm(128)
    vessels = side_branch_tree("right", carm) if side_branch else two_branch_tree(carm)
    tree = SimTree(vessels, carm)
    k = vessels[target].branch_index
    route = np.concatenate([vessels[0].points_rc[: k + 1], vessels[target].points_rc[1:]])
    split = vessels[0].points_rc[k]
    ctrl = Controller.create(
        route, [split], route[-1], {"rotate": rotate}, 15.0, 45.0, start_rc=tree.project(tree.point(0, 2.0))[0]
    )
    wire = Guidewire.create(tree, {}, seed=seed)
    renderer = FrameRenderer(synthetic_roadmap(vessels, carm), {"size": 128}, seed=seed)
    return run_episode(
        wire,
        ctrl,
        renderer,
        TruthTracker(wire, 0.3, seed),
        {0, target},
        vessels[target].points_3d[-1],
        15.0,
        30.0,
        keep_frames=True,
    )


@pytest.mark.parametrize("target", [1, 2])
def test_loop_reaches_the_target_on_a_two_branch_tree(target):
    ep = _two_branch_run(target)
    assert ep.status == "arrived" and ep.success, ep
    assert ep.final_chain == [0, target] and ep.tip_error_mm <= 2.0
    assert 2.0 < ep.time_s < 30.0 and len(ep.frames_kept) == ep.frames


def test_never_rotating_baseline_misses_a_side_branch():
    """The unrotated tip (bend along the ray) goes straight on past a side branch; the controller that rotates
    enters it."""
    ep = _two_branch_run(1, rotate=False, side_branch=True)
    assert not ep.success and ep.final_chain == [0] and ep.retractions >= 1
    ep = _two_branch_run(1, rotate=True, side_branch=True)
    assert ep.success and ep.final_chain == [0, 1]


def _main(*overrides):
    from angionav.evaluation.entry import main

    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=["table=closed_loop", *overrides])
    with pytest.raises(SystemExit) as exit_info:
        main(cfg)
    return exit_info.value.code


@pytest.mark.parametrize(
    "overrides, words",
    [
        (["closed_loop.render.frame_rate_hz=-15"], "frame_rate_hz must be > 0"),
        (
            ["closed_loop.phantom_seed=300000", "closed_loop.target_xy=[3,3]", "closed_loop.render.size=128"],
            "from the nearest vessel centreline",
        ),
        (["closed_loop.controller.retry_aims=[sideways]"], "retry_aims"),
        (["+closed_loop.sim.stiffness=3"], "unknown sim settings"),
    ],
)
def test_bad_config_is_a_one_line_error(overrides, words, capsys):
    assert _main(*overrides) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("evaluate.py: error:") and words in err, err


@pytest.mark.slow
def test_closed_loop_table_runs_with_the_shipped_models(tmp_path):
    """``evaluate.py table=closed_loop`` with its defaults' models (the shipped GAT at 512 px, the shipped tracker):
    nothing to train first. One short tuning-range case, a gat row and the true route."""
    overrides = [
        "closed_loop.cases=1",
        "closed_loop.seed_start=350000",
        "closed_loop.planners=[gat]",
        "closed_loop.sanity=[ground_truth_route]",
        "closed_loop.controller.max_time_s=15",
        f"out_dir={tmp_path}",
    ]
    from angionav.evaluation.entry import main

    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=["table=closed_loop", *overrides])
    assert cfg.closed_loop.reasoning_run == "models/phantom_gat" and cfg.closed_loop.planning_size == 512
    try:
        main(cfg)
    except SystemExit as stop:
        assert not stop.code, stop.code
    import pandas as pd

    rows = pd.read_csv(tmp_path / "closed_loop.csv")
    assert list(rows["method"]) == ["gat", "ground_truth_route"] and (rows["cases"] == 1).all()
    fails = rows[[c for c in rows.columns if c.startswith("fail_")]].sum(axis=1)
    assert (fails == rows["cases"] - rows["successes"]).all()  # every failure has exactly one label
    cases = pd.read_csv(tmp_path / "closed_loop_cases.csv")
    assert {"failure", "unreachable_junctions", "departure_rc"} <= set(cases.columns)
