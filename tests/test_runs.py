"""angionav.runs: one way to find, identify and load runs and shipped models; crafted checkpoints refused by every
entry point; run kinds checked; non-finite weights refused; export to a shipped model folder and back."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import REPO
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from test_bad_input import assert_one_line_error, run_plan
from test_pipeline import cross_image, darkness_run, tiny_scarunet_run

import angionav.config  # noqa: F401  (resolvers)
from angionav.errors import RunError
from angionav.runs import config_diff, config_hash, export_run, find_runs, load_weights_file, open_run


class Payload:
    """Unpickling this runs ``touch <marker>``: what a crafted checkpoint does to a weights_only=False load."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def reasoning_run(root: Path, features: str = "no_patches") -> Path:
    """A tiny untrained GAT saved as a graph-task run (task: graph), geometry features only."""
    from angionav.reasoning.gat import GATReasoner

    model = {"_target_": "angionav.reasoning.gat.GATReasoner", "hidden": 8, "heads": 2}
    root.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(
        OmegaConf.create(
            {
                "task": "graph",
                "model": model,
                "features": {"use_geometry": True, "use_patches": False},
                "data": {"patch_encoder": "none", "graph": {}},
            }
        ),
        root / "config.yaml",
    )
    (root / "checkpoints").mkdir(exist_ok=True)
    torch.manual_seed(0)
    net = GATReasoner(hidden=8, heads=2)
    net(_toy_data())  # lazy input size
    torch.save(
        {"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}, "global_step": 7},
        root / "checkpoints" / "best.ckpt",
    )
    return root


def _toy_data():
    from test_gat import tiny_data

    return tiny_data()


def poison(run: Path, marker: Path, name: str = "best.ckpt") -> Path:
    """Replace a run's checkpoint by one that also carries a pickled payload (the weights stay valid)."""
    ckpt = run / "checkpoints" / name
    blob = torch.load(ckpt, map_location="cpu", weights_only=True)
    blob["callbacks"] = {"evil": Payload(marker)}
    torch.save(blob, ckpt)
    return ckpt


@pytest.fixture
def image_file(tmp_path: Path) -> Path:
    import cv2

    image, _ = cross_image()
    path = tmp_path / "cross.png"
    cv2.imwrite(str(path), (image * 255).astype(np.uint8))
    return path


def test_open_run_accepts_a_run_folder_its_ckpt_and_a_shipped_folder(tmp_path):
    run = darkness_run(tmp_path / "seg")
    a, b = open_run(run), open_run(run / "checkpoints" / "best.ckpt")
    assert a.dir == b.dir == run and a.weights == b.weights == run / "checkpoints" / "best.ckpt"
    assert a.kind == "segmentation" and not a.shipped
    assert a.state_dict()["weight"].item() == -40.0
    shipped = export_run(run, tmp_path / "models" / "dark", command="python train.py model=dark")
    model = open_run(shipped)
    assert model.shipped and model.weights.name == "model.pt" and open_run(shipped / "model.pt").dir == shipped
    assert torch.load(shipped / "model.pt", weights_only=True)["weight"].dtype == torch.float16
    assert model.state_dict()["weight"].dtype == torch.float32 and model.state_dict()["weight"].item() == -40.0
    card = (shipped / "README.md").read_text()
    assert "python train.py model=dark" in card and model.config_hash == a.config_hash and a.config_hash in card
    assert find_runs(tmp_path) == [shipped, run] or set(find_runs(tmp_path)) == {shipped, run}


def test_shipped_model_predicts_as_its_run(tmp_path):
    from angionav.segmentation.inference import Segmenter

    run = tiny_scarunet_run(tmp_path / "seg")
    shipped = export_run(run, tmp_path / "models" / "tiny")
    image, _ = cross_image()
    p_run = Segmenter.from_run(run).predict_probs(image)
    p_model = Segmenter.from_run(shipped).predict_probs(image)
    assert np.abs(p_run - p_model).max() < 1e-2  # fp16 weights: close, not equal
    assert Segmenter.from_run(shipped).input_size == 64 and Segmenter.from_run(shipped).run_id.endswith("tiny")


def test_export_card_has_steps_and_val_metrics(tmp_path):
    run = darkness_run(tmp_path / "seg")
    csv = run / "csv" / "version_0"
    csv.mkdir(parents=True)
    (csv / "metrics.csv").write_text("step,val/dice,train/loss\n9,0.5,1.0\n19,0.75,0.5\n")
    torch.save(
        {**torch.load(run / "checkpoints" / "best.ckpt", weights_only=True), "global_step": 19},
        run / "checkpoints" / "best.ckpt",
    )
    card = (export_run(run, tmp_path / "m") / "README.md").read_text()
    assert "| val/dice | 0.7500 |" in card and "| steps | 19 |" in card and "train/loss" not in card
    assert OmegaConf.load(tmp_path / "m" / "config.yaml").steps == 19


def test_crafted_checkpoint_is_refused_by_every_entry_point(tmp_path, image_file, capsys):
    """A pickled payload in best.ckpt / last.ckpt never runs: open_run, plan, evaluate, figures and train resume
    each refuse it with one line."""
    from angionav.evaluation import entry
    from angionav.evaluation.figure_data import load_segmentation_runs
    from angionav.train import run as train_run

    marker = tmp_path / "PWNED"
    seg = darkness_run(tmp_path / "runs" / "seg")
    poison(seg, marker)
    with pytest.raises(RunError, match="pickled objects other than weights"):
        open_run(seg).state_dict()
    # plan.py
    code, err = run_plan(
        [
            f"image={image_file}",
            "source=[6,32]",
            "target=[49,6]",
            "planner=dijkstra",
            f"out_dir={tmp_path / 'out'}",
            f"segmentation_run={seg}",
        ],
        capsys,
    )
    assert_one_line_error(code, err, "pickled objects other than weights", "best.ckpt")
    # evaluate.py (Table I)
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "evaluate", overrides=["table=table1", f"runs={seg}", f"out_dir={tmp_path / 'res'}", "fps.enabled=false"]
        )
    with pytest.raises(SystemExit) as stop:
        entry.main(cfg)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.count("error:") == 1 and "pickled objects other than weights" in err
    # figures.py
    with pytest.raises(RunError, match="pickled objects other than weights"):
        load_segmentation_runs(seg)
    # the reasoning side (plan.py's reasoning_run, Table III)
    from angionav.reasoning.loading import Reasoner

    gat = reasoning_run(tmp_path / "runs" / "gat")
    poison(gat, marker)
    with pytest.raises(RunError, match="pickled objects other than weights"):
        Reasoner.from_run(gat)
    # train.py ckpt_path=last
    resume = tmp_path / "runs" / "resume"
    (resume / "checkpoints").mkdir(parents=True)
    torch.save({"state_dict": {}, "loops": Payload(marker)}, resume / "checkpoints" / "last.ckpt")
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[f"run_dir={resume}", "ckpt_path=last"])
    with pytest.raises(RunError, match="pickled objects other than weights"):
        train_run(cfg)
    assert not marker.exists()
    # the same file loaded the unsafe way would have run the payload: the test's payload is real
    torch.load(seg / "checkpoints" / "best.ckpt", weights_only=False)
    assert marker.exists()


def test_run_of_the_wrong_kind_is_one_line(tmp_path, image_file, capsys):
    seg, gat = darkness_run(tmp_path / "seg"), reasoning_run(tmp_path / "gat")
    code, err = run_plan(
        [
            f"image={image_file}",
            "source=[6,32]",
            "target=[49,6]",
            "planner=dijkstra",
            f"out_dir={tmp_path / 'out'}",
            f"segmentation_run={gat}",
        ],
        capsys,
    )
    assert_one_line_error(code, err, "is a reasoning run", "give it as reasoning_run")
    code, err = run_plan(
        [
            f"image={image_file}",
            "source=[6,32]",
            "target=[49,6]",
            "planner=gat",
            f"out_dir={tmp_path / 'out'}",
            f"segmentation_run={seg}",
            f"reasoning_run={seg}",
        ],
        capsys,
    )
    assert_one_line_error(code, err, "is a segmentation run", "give it as segmentation_run")
    assert open_run(gat, kind="graph").kind == "reasoning"


def test_non_finite_weights_are_refused(tmp_path, image_file, capsys):
    run = darkness_run(tmp_path / "seg")
    ckpt = run / "checkpoints" / "best.ckpt"
    blob = torch.load(ckpt, weights_only=True)
    blob["state_dict"]["net.bias"] = torch.tensor([float("nan")])
    torch.save(blob, ckpt)
    code, err = run_plan(
        [
            f"image={image_file}",
            "source=[6,32]",
            "target=[49,6]",
            "planner=dijkstra",
            f"out_dir={tmp_path / 'out'}",
            f"segmentation_run={run}",
        ],
        capsys,
    )
    assert_one_line_error(code, err, "NaN or Inf weights", "bias")


def test_damaged_and_missing_files(tmp_path):
    bad = tmp_path / "x.ckpt"
    bad.write_bytes(b"\x00garbage")
    with pytest.raises(RunError, match="corrupt or not a PyTorch checkpoint"):
        load_weights_file(bad)
    with pytest.raises(RunError, match="checkpoint not found"):
        open_run(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunError, match="has no checkpoints/best.ckpt"):
        open_run(tmp_path / "empty")


def test_relative_model_paths_resolve_in_the_checkout_from_any_folder(tmp_path, monkeypatch):
    """``python <clone>/plan.py`` from another folder finds the clone's shipped models; a path that is nowhere
    is still refused, with a hint."""
    monkeypatch.chdir(tmp_path)
    run = open_run("models/phantom_gat", kind="reasoning")
    assert run.dir.resolve() == (REPO / "models" / "phantom_gat").resolve() and run.id == "models/phantom_gat"
    with pytest.raises(RunError, match=r"checkpoint not found: models/none \(relative to .*clone"):
        open_run("models/none")
    (tmp_path / "models" / "phantom_gat").mkdir(parents=True)  # a path that exists here is taken as it is
    with pytest.raises(RunError, match="has no checkpoints/best.ckpt"):
        open_run("models/phantom_gat")


def test_config_hash_tells_configs_apart_but_not_seeds():
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        a = compose("train", overrides=["optimizer.lr=1e-3"])
        b = compose("train", overrides=["optimizer.lr=3e-3"])
        a2 = compose("train", overrides=["optimizer.lr=1e-3", "seed=4", "num_threads=1"])
        hyd_a = compose("train", overrides=["optimizer.lr=1e-3"], return_hydra_config=True)
        hyd_b = compose("train", overrides=["optimizer.lr=3e-3"], return_hydra_config=True)
    assert config_hash(a) != config_hash(b) and config_hash(a) == config_hash(a2)
    assert config_diff(a, b) == ["optimizer.lr"] and config_diff(a, a2) == ["seed"]
    # the run folder carries the hash: two learning rates never share a folder, two seeds share the parent
    assert hyd_a.hydra.run.dir != hyd_b.hydra.run.dir
    assert hyd_a.hydra.run.dir.endswith(f"scarunet-{config_hash(a)}/seed0")


def test_export_command_line(tmp_path, capsys):
    from angionav.runs import main

    run = darkness_run(tmp_path / "seg")
    assert main(["export", str(run), str(tmp_path / "models" / "dark")]) == 0
    assert open_run(tmp_path / "models" / "dark").state_dict()["bias"].item() == 20.0
    assert main(["export", str(tmp_path / "nothing"), str(tmp_path / "x")]) == 2
    assert capsys.readouterr().err.startswith("error: checkpoint not found")


def test_export_keeps_values_beyond_fp16_range_in_fp32(tmp_path):
    run = tiny_scarunet_run(tmp_path / "seg")
    blob = torch.load(run / "checkpoints" / "best.ckpt", weights_only=True)
    key = next(k for k in blob["state_dict"] if k.endswith("running_var"))
    blob["state_dict"][key] = torch.full_like(blob["state_dict"][key], 1e5)  # > 65504: inf as fp16
    torch.save(blob, run / "checkpoints" / "best.ckpt")
    shipped = export_run(run, tmp_path / "models" / "big")
    state = torch.load(shipped / "model.pt", weights_only=True)
    name = key[len("net.") :]
    assert state[name].dtype == torch.float32 and float(state[name].max()) == 1e5
    assert all(v.dtype == torch.float16 for k, v in state.items() if v.is_floating_point() and k != name)
    assert open_run(shipped).state_dict()[name].max() == 1e5  # loads (finite) where fp16 would be inf
