"""figures.py bundles from tiny real runs, and the figure notebooks executed on them headless (nbclient)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest
from conftest import REPO
from hydra import compose, initialize_config_dir

from angionav.evaluation import figure_data as F
from angionav.planning.cases import read_cases
from angionav.runs import find_runs

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "NO_ALBUMENTATIONS_UPDATE": "1", "WANDB_MODE": "disabled"}
TINY_SEG = [
    "scale.image_size=64",
    "scale.unet_width=4",
    "scale.batch_size=2",
    "data.num_samples.train=4",
    "data.num_samples.val=2",
    "trainer.enable_progress_bar=false",
    "num_threads=1",
    "trainer.max_epochs=1",
]
TINY_GAT = [
    "task=graph",
    "data.num_samples.train=2",
    "data.num_samples.val=1",
    "data.batch_size=2",
    "model.hidden=8",
    "trainer.enable_progress_bar=false",
    "num_threads=1",
    "trainer.max_epochs=1",
    "features=no_patches",
]
NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))
FIGURE_NOTEBOOKS = {
    "segmentation_comparison": ["segmentation_phantom.png", "table1_cpu_dice.png"],
    "vessel_graphs": ["graphs_phantom.png", "graph_crossings_phantom.png"],
    "planner_comparison": ["planners_phantom.png", "table3_phantom.png"],
}


def train(tmp: Path, *overrides: str) -> None:
    done = subprocess.run(
        [sys.executable, str(REPO / "train.py"), *overrides], cwd=REPO, env=ENV, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-3000:]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """A tiny U-Net and SCAR-UNet sweep on phantoms, and a tiny GAT run on phantom graphs."""
    tmp = tmp_path_factory.mktemp("figure_runs")
    train(tmp, "-m", "model=unet,scarunet", *TINY_SEG, f"hydra.sweep.dir={tmp / 'seg'}")
    train(tmp, *TINY_GAT, f"run_dir={tmp / 'gat'}", f"data.cache_root={tmp / 'cache'}")
    return {"seg": tmp / "seg", "gat": tmp / "gat"}


@pytest.fixture(scope="module")
def cases_file(tmp_path_factory) -> Path:
    """The first planning cases of the committed phantom test set (one image with apparent crossings)."""
    lines = (REPO / "experiments" / "cases" / "phantom_test.jsonl").read_text().splitlines()[:4]
    path = tmp_path_factory.mktemp("cases") / "cases.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def bundles(runs, cases_file, tmp_path_factory) -> Path:
    """figures.py with its real config, shrunk: every bundle the notebooks read, in one folder."""
    out = tmp_path_factory.mktemp("figure_data")
    done = subprocess.run(
        [
            sys.executable,
            str(REPO / "figures.py"),
            f"out_dir={out}",
            f"segmentation.runs={runs['seg']}",
            "segmentation.n_images=2",
            "~segmentation.images.arcade",
            "+segmentation.images.val=split",
            "graphs.datasets=[phantom]",
            "graphs.n_images=2",
            "graphs.scan_images=3",
            "graphs.phantom_size=160",
            f"routes.cases={{phantom: {cases_file}}}",
            f"routes.reasoning_run={runs['gat']}",
            "routes.n_cases=2",
            f"hydra.run.dir={out / 'hydra'}",
        ],
        cwd=REPO,
        env=ENV,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return out


def test_bundle_round_trip(tmp_path):
    arrays = {"image": np.random.default_rng(0).random((2, 5, 5)).astype(np.float32)}
    path = F.save_bundle(tmp_path / "x.npz", arrays, {"names": ["a", "b"], "graphs": [{"node_rc": [[1, 2]]}]})
    back = F.load_bundle(path)
    np.testing.assert_array_equal(back["image"], arrays["image"])
    assert back["meta"] == {"names": ["a", "b"], "graphs": [{"node_rc": [[1, 2]]}]}


def test_segmentation_bundle_holds_each_runs_masks_and_dice(bundles, runs):
    for name in ("segmentation_phantom.npz", "segmentation_val.npz"):  # phantom seeds; the runs' own val split
        b = F.load_bundle(bundles / name)
        assert b["meta"]["labels"] == ["SCAR-UNet", "U-Net"]  # find_runs order: scarunet, unet
        n = len(b["image"])
        assert n == 2 and b["pred"].shape == (2, n, 64, 64) and b["pred"].dtype == bool
        for j in range(2):
            for i in range(n):
                p, g = b["pred"][j, i], b["mask"][i]
                expected = 2 * (p & g).sum() / max(p.sum() + g.sum(), 1) if (p.sum() + g.sum()) else 1.0
                assert b["dice"][j, i] == pytest.approx(expected, abs=1e-3)
    assert F.load_bundle(bundles / "segmentation_val.npz")["meta"]["names"][0] == "phantom:val:0"


def test_unfinished_runs_are_left_out_of_the_segmentation_figure(runs, tmp_path):
    unet = find_runs(runs["seg"])[1]
    (unet / "checkpoints" / "best.ckpt").rename(tmp_path / "best.ckpt")
    try:
        arrays, meta = F.segmentation_bundle(runs["seg"], n_images=1, images="phantom")
    finally:
        (tmp_path / "best.ckpt").rename(unet / "checkpoints" / "best.ckpt")
    assert meta["labels"] == ["SCAR-UNet"] and arrays["pred"].shape[0] == 1


def test_figure_data_loads_each_checkpoint_once_for_all_image_sources(runs, tmp_path, monkeypatch):
    import angionav.runs as R

    calls = []
    real = R.load_run
    monkeypatch.setattr(R, "load_run", lambda run, *a, **k: (calls.append(str(run)), real(run, *a, **k))[1])
    written = F.write_figure_data(
        {
            "out_dir": tmp_path,
            "graphs": {"enabled": False},
            "routes": {"enabled": False},
            "segmentation": {"runs": str(runs["seg"]), "n_images": 1, "images": {"phantom": "phantom", "val": "split"}},
        }
    )
    assert sorted(calls) == sorted(map(str, find_runs(runs["seg"])))  # two runs, two image sources: two loads
    assert [p.name for p in written] == ["segmentation_phantom.npz", "segmentation_val.npz"]
    monkeypatch.setattr(R, "load_run", real)
    alone, _ = F.segmentation_bundle(runs["seg"], n_images=1, images="phantom")  # the same as loading anew
    np.testing.assert_array_equal(F.load_bundle(written[0])["pred"], alone["pred"])


def test_graph_bundle_keeps_the_images_with_most_crossings(bundles):
    b = F.load_bundle(bundles / "graphs_phantom.npz")
    meta = b["meta"]
    assert meta["scanned"] == 3 and len(meta["graphs"]) == 2 and b["image"].shape == (2, 160, 160)
    all_three = F.graph_bundle("phantom", n_images=3, phantom_size=160)[1]["graphs"]
    counts = [g["node_type"].count(2) for g in all_three]
    kept = [int(n.split(":")[1]) - 100000 for n in meta["names"]]
    assert sorted(counts[k] for k in kept) == sorted(counts)[1:]
    for g in meta["graphs"]:
        assert len(g["edges"]) == len(g["edge_paths"]) == len(g["edge_vessel"])
        assert len(g["node_rc"]) == len(g["node_type"]) and set(g["node_type"]) <= {0, 1, 2, 3}


def test_route_bundle_agrees_with_table3(bundles, cases_file, runs):
    b = F.load_bundle(bundles / "routes_phantom.npz")
    meta = b["meta"]
    crossing = [c for c in read_cases(cases_file) if c.is_crossing_case]
    assert meta["scanned"] == len(crossing) and len(meta["cases"]) == min(2, len(crossing))
    from angionav.reasoning.loading import Reasoner

    rsn = Reasoner.from_run(runs["gat"])
    from angionav.evaluation.table3 import Variant, planner_options, run_cases

    options = planner_options(str(REPO / "conf" / "planner"), meta["planners"])
    table_rows, table_cases = run_cases(
        crossing, Variant("", meta["planners"], True, None, options, rsn), base_dir=Path(cases_file).parent
    )
    for row in table_rows:
        totals = meta["scanned_totals"][row["planner"]]
        assert totals["disambiguation"] == row["disambiguation_successes"]
        assert totals["arrival"] == row["arrival_successes"]
    for case in meta["cases"]:
        want = {(r["planner"]): r for r in table_cases if r["case"] == case["id"]}
        for planner, out in case["planners"].items():
            assert out["disambiguation"] == want[planner]["disambiguation"]
            if out["route"]:
                start = np.asarray(out["route"][0])
                assert np.linalg.norm(start - np.asarray(case["source"])) < 16  # snapped onto the centreline


def test_notebooks_are_committed_without_outputs():
    assert {p.stem for p in NOTEBOOKS} >= {"phantom", *FIGURE_NOTEBOOKS}
    for path in NOTEBOOKS:
        code = [c for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code"]
        assert code and all(not c.outputs and c.execution_count is None for c in code), path.name


@pytest.mark.parametrize("name", sorted(FIGURE_NOTEBOOKS))
def test_figure_notebook_runs_on_the_bundles_and_writes_its_pictures(name, bundles, tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("ANGIONAV_FIGURE_DATA", str(bundles))
    monkeypatch.setenv("ANGIONAV_FIG_DIR", str(tmp_path))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    path = REPO / "notebooks" / f"{name}.ipynb"
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(
        nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    for png in FIGURE_NOTEBOOKS[name]:
        assert (tmp_path / png).stat().st_size > 1000, png
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "run `python figures.py` first" not in text
    if name == "segmentation_comparison":
        dice = F.load_bundle(bundles / "segmentation_phantom.npz")["dice"]
        assert f"{100 * dice[0, 0]:.1f}" in text  # the printed per-image Dice is the bundle's
    if name == "planner_comparison":
        assert "rule select=disagree" in text


def test_figures_cli_skips_what_is_absent(tmp_path):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "figures",
            overrides=[
                f"out_dir={tmp_path}",
                f"segmentation.runs={tmp_path / 'none*'}",
                "graphs.enabled=false",
                "~routes.cases.arcade",
                f"routes.cases.phantom={tmp_path / 'x.jsonl'}",
            ],
        )
    from omegaconf import OmegaConf

    assert F.write_figure_data(OmegaConf.to_container(cfg, resolve=True)) == []
