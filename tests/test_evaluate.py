"""evaluate.py on real tiny training runs: discovery, reloading, agreement with training's val scores,
tables I / II / sweep / III, FPS bookkeeping, and the one-line errors a user sees."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import torch
import yaml
from conftest import REPO
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from angionav.evaluation import entry
from angionav.evaluation.segmentation_eval import evaluate_segmentation, write_segmentation_table
from angionav.evaluation.speed import compare_fps, device_name, measure_fps
from angionav.evaluation.tables import rate_cell, tabular_cells
from angionav.runs import RunError, find_runs, load_run, logged_metrics, open_run, read_overrides

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "NO_ALBUMENTATIONS_UPDATE": "1", "WANDB_MODE": "disabled"}
TINY = [
    "scale.image_size=64",
    "scale.unet_width=4",
    "scale.batch_size=2",
    "data.num_samples.train=4",
    "data.num_samples.val=2",
    "trainer.enable_progress_bar=false",
    "num_threads=1",
    "trainer.max_epochs=2",
]
FAST_FPS = ["fps.warmup=1", "fps.repeats=2", "fps.rounds=2", "device=cpu"]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    """A Hydra multirun of a tiny U-Net and a tiny SCAR-UNet: <sweep>/<run_name>/seed0/<job number>."""
    sweep_dir = tmp_path_factory.mktemp("runs") / "sweep"
    done = subprocess.run(
        [sys.executable, str(REPO / "train.py"), "-m", "model=unet,scarunet", *TINY, f"hydra.sweep.dir={sweep_dir}"],
        cwd=REPO,
        env=ENV,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return sweep_dir


@pytest.fixture(scope="module")
def rows(sweep):
    return evaluate_segmentation(sweep, fps=False)


def evaluate_cli(cwd: Path, *overrides: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(REPO / "evaluate.py"), *overrides, f"hydra.run.dir={cwd / 'hydra'}"],
        cwd=cwd,
        env=ENV,
        capture_output=True,
        text=True,
    )


def best_logged(run_dir: str | Path, key: str) -> float:
    """``key`` at the validation where val/dice peaked first: the epoch best.ckpt was saved at."""
    val = logged_metrics(run_dir).dropna(subset=["val/dice"]).reset_index(drop=True)
    return float(val.loc[val["val/dice"].idxmax(), key])


def test_find_runs_in_a_sweep_a_glob_and_a_run(sweep):
    runs = find_runs(sweep)
    # <run_name>-<config hash>/seed0/<job>: the folder names the run's config (docs/design.md)
    assert [r.relative_to(sweep).parts[0] for r in runs] == [
        f"{name}-{open_run(r).config_hash}" for name, r in zip(["scarunet", "unet"], runs)
    ]
    assert find_runs(str(sweep / "*" / "seed0" / "*")) == runs
    assert find_runs([runs[1], runs[0], runs[1]]) == [runs[1], runs[0]]  # as given, duplicates dropped
    assert read_overrides(runs[1])["model"] == "unet"


def test_find_runs_errors(tmp_path):
    with pytest.raises(RunError, match="no such run directory"):
        find_runs(tmp_path / "missing")
    with pytest.raises(RunError, match="no path matches the glob"):
        find_runs(str(tmp_path / "nothing*"))
    (tmp_path / "empty" / "checkpoints").mkdir(parents=True)  # checkpoints but no config: not a run
    with pytest.raises(RunError, match="no run directories"):
        find_runs(tmp_path / "empty")


def test_load_run_restores_the_checkpoint_weights(sweep):
    for run_dir in find_runs(sweep):
        cfg, module = load_run(run_dir)
        saved = torch.load(run_dir / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=True)["state_dict"]
        assert set(module.state_dict()) == set(saved)
        assert all(torch.equal(module.state_dict()[k], v) for k, v in saved.items())
        assert not module.training
        assert run_dir.relative_to(sweep).parts[0] == f"{cfg.run_name}-{open_run(run_dir).config_hash}"


def test_evaluate_reproduces_the_logged_val_scores(rows):
    """Same data, threshold and global aggregation as training's val/dice, at the best checkpoint."""
    assert len(rows) == 2
    for row in rows:
        for key in ("dice", "precision", "recall"):
            assert row[key] == pytest.approx(best_logged(row["run_dir"], f"val/{key}"), abs=1e-4), key
        assert row["n_images"] == 2 and row["split"] == "val" and row["dataset"] == "phantom"
        assert 0.0 <= row["cldice"] <= 1.0 and row["betti0"] >= 0 and row["hd95"] >= 0


def test_load_run_errors(sweep, tmp_path):
    source = find_runs(sweep)[1]
    no_ckpt = tmp_path / "no_ckpt"
    (no_ckpt / "checkpoints").mkdir(parents=True)
    shutil.copy(source / "config.yaml", no_ckpt / "config.yaml")
    with pytest.raises(RunError, match="has no checkpoints/best.ckpt or checkpoints/last.ckpt"):
        load_run(no_ckpt)
    no_cfg = tmp_path / "no_cfg"
    shutil.copytree(source / "checkpoints", no_cfg / "checkpoints")
    with pytest.raises(RunError, match=r"no saved config \(config.yaml or .hydra/config.yaml\)"):
        load_run(no_cfg)
    wider = tmp_path / "wider"
    shutil.copytree(source, wider, ignore=shutil.ignore_patterns(".hydra"))
    cfg = OmegaConf.load(wider / "config.yaml")
    cfg.model.base_width = 8  # the config no longer describes the saved weights
    OmegaConf.save(cfg, wider / "config.yaml")
    with pytest.raises(RunError, match="best.ckpt does not fit the model in its config"):
        load_run(wider)


def test_load_run_from_hydra_config_alone(sweep, tmp_path):
    """Without train.py's resolved copy, Hydra's composed config (with its interpolations) is enough."""
    source = find_runs(sweep)[1]
    only_hydra = tmp_path / "only_hydra"
    shutil.copytree(source, only_hydra)
    (only_hydra / "config.yaml").unlink()
    cfg, module = load_run(only_hydra)
    assert cfg.run_name == "unet" and cfg.data.image_size == 64
    reference = load_run(source)[1].state_dict()
    assert all(torch.equal(v, reference[k]) for k, v in module.state_dict().items())


def test_real_arcade_val_through_a_data_override(sweep, arcade_root):
    """A phantom-trained run scored on two real ARCADE val images at the run's own image size."""
    override = {"source": "arcade", "root": str(arcade_root), "max_images": {"val": 2}}
    (row,) = evaluate_segmentation(find_runs(sweep)[1], data_override=override, fps=False)
    assert row["dataset"] == "arcade" and row["split"] == "val" and row["n_images"] == 2
    assert (row["height"], row["width"]) == (64, 64)
    assert 0.0 <= row["dice"] <= 1.0 and 0.0 <= row["cldice"] <= 1.0


def test_evaluate_cli_writes_table1(sweep, tmp_path):
    done = evaluate_cli(tmp_path, f"runs={sweep}", "table=table1", "out_dir=results", *FAST_FPS)
    assert done.returncode == 0, done.stderr[-3000:]
    table = pd.read_csv(tmp_path / "results" / "table1.csv")
    assert table["method"].tolist() == ["U-Net", "SCAR-UNet"]  # Table I's order, not the folders'
    for column in (
        "dice",
        "precision",
        "recall",
        "cldice",
        "betti0",
        "hd95",
        "fps",
        "fps_ratio",
        "dataset",
        "split",
        "seeds",
        "commit",
        "device",
    ):
        assert column in table.columns, column
    assert table["seeds"].tolist() == [1, 1] and set(table["split"]) == {"val"}
    assert table["device"][0].startswith("CPU")
    for _, got in table.iterrows():  # one seed each: the mean is that run's score, as training logged it
        assert got["dice"] == pytest.approx(best_logged(got["run_dir"], "val/dice"), abs=1e-4)
    assert table["fps_ratio"][0] == pytest.approx(1.0)
    assert table["fps_ratio"][1] == pytest.approx(table["fps"][1] / table["fps"][0])
    cells = tabular_cells((tmp_path / "results" / "table1.tex").read_text())
    assert len(cells) == 3 and cells[0][0] == "Method" and cells[0][-1] == "FPS / U-Net"
    assert [c[0] for c in cells[1:]] == ["U-Net", "SCAR-UNet"]


@pytest.mark.integration
def test_cli_errors_are_one_line(tmp_path):
    done = evaluate_cli(tmp_path, f"runs={tmp_path / 'nowhere'}", "fps.enabled=false")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"evaluate.py: error: no such run directory: {tmp_path / 'nowhere'}"]
    assert "Traceback" not in done.stderr + done.stdout


@pytest.mark.parametrize(
    "overrides, message",
    [
        ([], "no runs given"),
        (["runs=x", "table=table9"], "unknown table 'table9'"),
        (["runs=x", "split=train"], "unknown split 'train'"),
        (["runs=[{tmp}/a*]"], "no path matches the glob"),
    ],
)
def test_entry_refuses_bad_requests(tmp_path, capsys, overrides, message):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("evaluate", overrides=[o.format(tmp=tmp_path) for o in overrides])
    with pytest.raises(SystemExit) as exit_info:
        entry.main(cfg)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("evaluate.py: error:") and message in err[0]


def test_sweep_table_has_the_swept_settings_as_columns(rows, tmp_path):
    csv_path, tex_path = write_segmentation_table(rows, "sweep", tmp_path)
    table = pd.read_csv(csv_path)
    assert table[["run_name", "model"]].values.tolist() == [["scarunet", "scarunet"], ["unet", "unet"]]
    assert "scale.image_size" not in table.columns  # the same in every run: not swept
    cells = tabular_cells(tex_path.read_text())
    assert cells[0][:3] == ["Run", "model", "Seed"] and len(cells) == 3


def test_sweep_columns_are_resolved_settings_tied_weights_included(tmp_path):
    from angionav.evaluation.segmentation_eval import _sweep_params

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        params = [
            _sweep_params(compose("train", overrides=["experiment=loss_sweep_cpu", f"loss.w2={w}"]))
            for w in (0.25, 1.0, 0.5)
        ]
    assert [(p["loss.w2"], p["loss.w4"]) for p in params] == [(0.25, 0.25), (1.0, 1.0), (0.5, 0.5)]
    assert {p["scale.image_size"] for p in params} == {128}
    scores = {"dice": 0.7, "precision": 0.7, "recall": 0.7, "cldice": 0.7, "betti0": 1.0, "hd95": 9.0}
    rows = [{"run_name": "scarunet", "seed": 0, **scores, "_params": p} for p in params]
    table = pd.read_csv(write_segmentation_table(rows, "sweep", tmp_path)[0])
    assert list(table.columns[:3]) == ["run_name", "loss.w2", "loss.w4"]  # the same steps, lr, model: not swept
    assert table["loss.w4"].tolist() == [0.25, 0.5, 1.0]  # rows in the order of the swept values


def test_table2_orders_ablations_labels_them_and_aggregates_seeds(tmp_path):
    def row(ablations: str, seed: int, dice: float) -> dict:
        return {
            "run_name": "scarunet" + "".join(f"-no_{a}" for a in filter(None, ablations.split(","))),
            "model_name": "scarunet",
            "ablations": ablations,
            "seed": seed,
            "dataset": "arcade",
            "split": "val",
            "n_images": 200,
            "dice": dice,
            "precision": 0.9,
            "recall": 0.9,
            "dice_img": dice,
            "cldice": 0.8,
            "betti0": 1.0,
            "hd95": 3.0,
            "commit": "abc1234",
        }

    rows = [
        row("", 0, 0.93),
        row("simam", 0, 0.92),
        row("", 1, 0.91),
        row("coordatt", 0, 0.90),
        row("hybrid_loss", 0, 0.89),
    ]
    csv_path, tex_path = write_segmentation_table(rows, "table2", tmp_path)
    table = pd.read_csv(csv_path)
    assert table["method"].tolist() == [
        "w/o CoordAttention",
        "w/o SimAM",
        "w/o Hybrid Loss (Dice only)",
        "Full SCAR-UNet",
    ]
    full = table.iloc[-1]
    assert full["seeds"] == 2 and full["dice"] == pytest.approx(0.92)
    assert full["dice_std"] == pytest.approx(0.0141421, abs=1e-6)  # sample std of 0.93, 0.91
    cells = tabular_cells(tex_path.read_text())
    assert cells[0][0] == "Model Variant" and "FPS" not in cells[0]  # nothing was timed
    assert cells[-1][:2] == ["Full SCAR-UNet", r"92.0 $\pm$ 1.4"]


@pytest.fixture()
def three_cases(tmp_path) -> Path:
    """The first three phantom planning cases (one image, apparent crossings on the route)."""
    lines = (REPO / "experiments" / "cases" / "phantom_test.jsonl").read_text().splitlines()[:3]
    path = tmp_path / "cases.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_table3_on_ground_truth_and_predicted_masks(sweep, three_cases, tmp_path, capsys):
    unet_run = find_runs(sweep)[1]
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                "table=table3",
                f"out_dir={tmp_path / 'results'}",
                f"table3.cases={{phantom: {three_cases}}}",
                "table3.planners=[dijkstra,heuristic]",
                "table3.masks=[ground_truth,predicted]",
                "table3.sanity=false",
                "table3.ceilings=false",
                f"table3.segmentation_run={unet_run}",
                "table3.tta=flips",
            ],
        )
    entry.main(cfg)
    table = pd.read_csv(tmp_path / "results" / "table3.csv")
    # The predicted rows name the segmenter's test-time augmentation, and so does the caption.
    assert table["segmentation_tta"].fillna("").tolist() == ["", "", "flips", "flips"]
    assert "segmentation test-time augmentation flips" in (tmp_path / "results" / "table3.tex").read_text()
    per_case = pd.read_csv(tmp_path / "results" / "table3_cases.csv")
    assert table[["masks", "planner"]].values.tolist() == [
        ["ground_truth", "dijkstra"],
        ["ground_truth", "heuristic"],
        ["predicted", "dijkstra"],
        ["predicted", "heuristic"],
    ]
    assert set(table["dataset"]) == {"phantom"} and set(table["cases"]) == {3} and "commit" in table.columns
    for _, row in table.iterrows():  # each row counts its own per-case results
        mine = per_case[(per_case["masks"] == row["masks"]) & (per_case["planner"] == row["planner"])]
        assert len(mine) == 3
        for metric in ("disambiguation", "arrival"):
            assert row[f"{metric}_successes"] == mine[metric].sum()
            assert row[metric] == rate_cell(int(mine[metric].sum()), 3)
    cells = tabular_cells((tmp_path / "results" / "table3.tex").read_text())
    assert len(cells) == 5 and cells[0][0] == "Method"


def test_table3_predicted_masks_with_one_segmenter_per_dataset(sweep, three_cases, monkeypatch):
    """A {dataset: run} mapping: each case set is segmented by its own run (each run loaded once), each row names it,
    and its counts are those of that run alone."""
    import angionav.evaluation.table3 as T

    scar_run, unet_run = find_runs(sweep)[:2]
    loaded = []
    real = T.load_segmenter

    def recording(run, tta="none"):
        loaded.append(run)
        return real(run, tta)

    monkeypatch.setattr(T, "load_segmenter", recording)
    cases = {"phantom": three_cases, "other": three_cases, "again": three_cases}
    rows, _ = T.evaluate_table3(
        cases,
        ["dijkstra"],
        masks=["predicted"],
        segmentation_run={"phantom": unet_run, "other": scar_run, "again": unet_run},
        sanity=False,
        ceilings=False,
    )
    assert sorted(map(str, loaded)) == sorted([str(unet_run), str(scar_run)])
    unet, scar = open_run(unet_run), open_run(scar_run)
    assert [(r["dataset"], r["segmentation_run"], r["segmentation_config_hash"]) for r in rows] == [
        ("phantom", unet.id, unet.config_hash),
        ("other", scar.id, scar.config_hash),
        ("again", unet.id, unet.config_hash),
    ]
    for dataset, run in (("phantom", unet_run), ("other", scar_run)):
        alone, _ = T.evaluate_table3(
            {dataset: three_cases},
            ["dijkstra"],
            masks=["predicted"],
            segmentation_run=run,
            sanity=False,
            ceilings=False,
        )
        mine = next(r for r in rows if r["dataset"] == dataset)
        assert (alone[0]["disambiguation_successes"], alone[0]["arrival_successes"]) == (
            mine["disambiguation_successes"],
            mine["arrival_successes"],
        )


@pytest.mark.parametrize(
    "segmentation_run, message",
    [
        ("{phantom: RUN, arcade: RUN}", "segmentation_run names datasets without cases: arcade"),
        ("{other: RUN}", "needs table3.segmentation_run"),
    ],
)
def test_table3_refuses_a_segmenter_mapping_that_does_not_fit_the_cases(
    sweep, three_cases, capsys, segmentation_run, message
):
    run = find_runs(sweep)[0]
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                "table=table3",
                "table3.planners=[dijkstra]",
                "table3.masks=[ground_truth,predicted]",
                f"table3.cases.phantom={three_cases}",
                f"+table3.cases.other={three_cases}",
                f"table3.segmentation_run={segmentation_run.replace('RUN', str(run))}",
            ],
        )
    with pytest.raises(SystemExit):
        entry.main(cfg)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["table3.masks=[ground_truth]", "table3.reasoning_run=null"], "the gat planners need table3.reasoning_run"),
        (
            ["table3.planners=[dijkstra]", "table3.masks=[ground_truth,predicted]"],
            "masks=predicted needs table3.segmentation_run",
        ),
        (
            ["table3.planners=[dijkstra]", "table3.cases={phantom: 'phantom-seeds:0'}"],
            "a seed case set is phantom-seeds:FIRST:COUNT",
        ),
        (
            ["table3.planners=[dijkstra]", "table3.masks=[ground_truth]", "table3.cases={phantom: nowhere.jsonl}"],
            "case file not found: nowhere.jsonl",
        ),
        (["table3.planners=[astar]", "table3.masks=[ground_truth]"], "unknown planners ['astar']"),
        (["table3.planners=[dijkstra]", "table3.cases.phantom=null"], "table3.cases is empty"),
    ],
)
def test_table3_refuses_incomplete_requests(capsys, overrides, message):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=[
                "table=table3",
                f"table3.cases={{phantom: {REPO}/experiments/cases/phantom_test.jsonl}}",
                *overrides,
            ],
        )
    with pytest.raises(SystemExit):
        entry.main(cfg)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


class Recorder(torch.nn.Module):
    def __init__(self, name: str, log: list[str]) -> None:
        super().__init__()
        self.name, self.log = name, log

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        self.log.append(self.name)
        return x


def test_compare_fps_interleaves_rounds_and_takes_ratios():
    log: list[str] = []
    models = {n: Recorder(n, log) for n in ("unet", "scarunet", "other")}
    result = compare_fps(models, (1, 1, 8, 8), warmup=2, repeats=3, rounds=3)
    warm = ["unet"] * 2 + ["scarunet"] * 2 + ["other"] * 2
    order = [["unet", "scarunet", "other"], ["scarunet", "other", "unet"], ["other", "unet", "scarunet"]]
    assert log == warm + [n for r in order for n in r for _ in range(3)]
    assert result["unet"]["ratio"] == 1.0
    assert result["other"]["ratio"] == pytest.approx(result["other"]["fps"] / result["unet"]["fps"])
    assert result["scarunet"]["fps"] == pytest.approx(1000.0 / result["scarunet"]["ms"])
    assert torch.isnan(torch.tensor(compare_fps({"a": models["other"]}, (1, 1, 8, 8), 0, 1, 1)["a"]["ratio"]))


def test_measure_fps_units():
    # sleep lasts at least its argument, so 5 ms per forward is a floor, not a timing claim.
    result = measure_fps(lambda x: time.sleep(0.005), input_size=(4, 1, 8, 8), warmup=1, repeats=3)
    assert result["ms"] >= 5.0
    assert result["fps"] == pytest.approx(4 * 1000.0 / result["ms"])  # batch 4: images per second
    assert result["device_name"] == device_name("cpu") and result["device_name"].startswith("CPU")
    with pytest.raises(ValueError, match="repeats >= 1"):
        measure_fps(lambda x: x, repeats=0)


@pytest.mark.slow
def test_a_trained_run_with_mixed_predictions_agrees(tmp_path):
    """40 steps: predictions that are neither all vessel nor all background, at best and at last."""
    from angionav.train import run

    overrides = [
        "model=unet",
        "scale.image_size=64",
        "scale.unet_width=8",
        "model.depth=3",
        "scale.batch_size=4",
        "data.num_samples.train=16",
        "data.num_samples.val=4",
        "trainer.max_epochs=10",
        "optimizer.lr=0.003",
        "scheduler=none",
        "augment@data.augment=none",
        "trainer.enable_progress_bar=false",
        "num_threads=1",
        f"run_dir={tmp_path}",
    ]
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        run(compose("train", overrides=overrides))
    val = logged_metrics(tmp_path).dropna(subset=["val/dice"]).reset_index(drop=True)
    (best,) = evaluate_segmentation(tmp_path, fps=False, checkpoint="best")
    (last,) = evaluate_segmentation(tmp_path, fps=False, checkpoint="last")
    assert any(0.0 < r["precision"] < 1.0 and 0.0 < r["recall"] < 1.0 for r in (best, last)), (
        "the tiny run learned nothing non-trivial; give it more steps so that this test means something"
    )
    for key in ("dice", "precision", "recall"):
        assert best[key] == pytest.approx(best_logged(tmp_path, f"val/{key}"), abs=1e-4), key
        assert last[key] == pytest.approx(float(val[f"val/{key}"].iloc[-1]), abs=1e-4), key


def test_table3_leaves_out_bad_case_lines_and_unloadable_cases_and_runs_the_rest(three_cases, tmp_path, capsys):
    """A case line that is not JSON, one that lacks a key and a case whose image is missing each give one stderr line
    naming it; the good cases still make the table (its counts are theirs alone), and the table's config file lists
    what was left out."""
    good = three_cases.read_text().splitlines()[:2]
    missing = json.loads(good[0])
    missing.update(id="no-image", image="nowhere.png")
    path = tmp_path / "mixed.jsonl"
    path.write_text("\n".join([good[0], '{"id": "cut", "image"', '{"id": "nokey", "image": "x.png"}',
                               json.dumps(missing), good[1]]) + "\n")  # fmt: skip
    out = tmp_path / "results"

    def table(cases: Path) -> pd.DataFrame:
        with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
            cfg = compose(
                "evaluate",
                overrides=["table=table3", "table3.planners=[dijkstra]", "table3.masks=[ground_truth]",
                           "table3.ceilings=false", f"table3.cases={{phantom: {cases}}}", f"out_dir={out}"],
            )  # fmt: skip
        entry.main(cfg)
        return pd.read_csv(out / "table3.csv")

    mixed = table(path)
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("evaluate.py:")]
    assert err == [
        "evaluate.py: skipped mixed.jsonl line 2: not valid JSON (Expecting ':' delimiter)",
        "evaluate.py: skipped mixed.jsonl line 3: missing required key 'source'",
        f"evaluate.py: skipped case no-image: image file not found: {tmp_path / 'nowhere.png'}",
    ]
    assert len(yaml.safe_load((out / "table3_config.yaml").read_text())["skipped"]) == 3
    clean = tmp_path / "clean.jsonl"
    clean.write_text("\n".join(good) + "\n")
    alone = table(clean)
    assert "evaluate.py:" not in capsys.readouterr().err
    assert "skipped" not in yaml.safe_load((out / "table3_config.yaml").read_text())
    assert (mixed["cases"] == 2).all()
    timing = ["commit", "plan_ms_median"]
    pd.testing.assert_frame_equal(mixed.drop(columns=timing), alone.drop(columns=timing))


def test_case_sets_refuse_bad_lines_unless_asked_to_skip_them(tmp_path):
    from angionav.evaluation.table3 import PlanningRequestError, read_case_set

    good = (REPO / "experiments" / "cases" / "phantom_test.jsonl").read_text().splitlines()[0]
    path = tmp_path / "cases.jsonl"
    path.write_text(good + "\nnot json\n")
    with pytest.raises(PlanningRequestError, match=r"cases.jsonl:2: not valid JSON"):
        read_case_set(path)
    skipped: list[str] = []
    assert [c.id for c in read_case_set(path, skipped)] == [json.loads(good)["id"]]
    assert skipped == ["cases.jsonl line 2: not valid JSON (Expecting value)"]
    path.write_text("not json\n{}\n")
    with pytest.raises(PlanningRequestError, match=r"no valid case in .*line 1: not valid JSON.*and 1 more"):
        read_case_set(path, [])


def test_table3_without_a_case_to_tabulate_is_one_line(three_cases, tmp_path, capsys):
    """A file whose cases pass no apparent crossing leaves no row: one line says why (it was a traceback)."""
    case = json.loads(three_cases.read_text().splitlines()[0])
    case["crossings"] = []
    path = tmp_path / "plain.jsonl"
    path.write_text(json.dumps(case) + "\n")
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "evaluate",
            overrides=["table=table3", "table3.planners=[dijkstra]", "table3.masks=[ground_truth]",
                       f"table3.cases={{phantom: {path}}}", f"out_dir={tmp_path}"],
        )  # fmt: skip
    with pytest.raises(SystemExit):
        entry.main(cfg)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no case to tabulate" in err[0] and "all_routes=true" in err[0]
