"""Sweeps on existing engines: the Optuna search config runs trials that optimise val/dice, the joblib launcher runs
jobs side by side, and the SLURM (submitit) launcher composes. Tiny phantom runs only."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import REPO
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from angionav.runs import find_runs, logged_metrics

pytestmark = [pytest.mark.slow, pytest.mark.integration]

ENV = {**os.environ, "OMP_NUM_THREADS": "1", "NO_ALBUMENTATIONS_UPDATE": "1", "WANDB_MODE": "disabled"}
TINY = [
    "scale.image_size=64",
    "scale.unet_width=4",
    "scale.batch_size=2",
    "data.num_samples.train=4",
    "data.num_samples.val=2",
    "trainer.enable_progress_bar=false",
    "num_threads=1",
    "trainer.max_epochs=1",
]


def train(*overrides: str) -> subprocess.CompletedProcess:
    done = subprocess.run(
        [sys.executable, str(REPO / "train.py"), *overrides],
        cwd=REPO,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def test_optuna_search_runs_trials_and_reports_the_best_val_dice(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper")
    train("hparams_search=scarunet_optuna", "hydra.sweeper.n_trials=2", *TINY, f"hydra.sweep.dir={tmp_path}")
    trials = find_runs(tmp_path)
    assert len(trials) == 2
    sampled = [OmegaConf.load(t / "config.yaml") for t in trials]
    for cfg in sampled:  # each trial drew its own weights and lr inside the search space
        assert 0.0 <= cfg.loss.w2 <= 1.0 and 0.0 <= cfg.loss.w4 <= 1.0 and 1e-5 <= cfg.optimizer.lr <= 1e-3
    assert sampled[0].loss.w2 != sampled[1].loss.w2
    results = OmegaConf.load(tmp_path / "optimization_results.yaml")
    final_dice = [float(logged_metrics(t).dropna(subset=["val/dice"])["val/dice"].iloc[-1]) for t in trials]
    assert results.best_value == pytest.approx(max(final_dice), abs=1e-6)  # the objective is the run's val/dice


def test_joblib_launcher_runs_jobs_side_by_side(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    done = train("-m", "hydra/launcher=local_parallel", "seed=0,1", *TINY, f"hydra.sweep.dir={tmp_path}")
    assert "Joblib.Parallel" in done.stdout + done.stderr
    assert len(find_runs(tmp_path)) == 2


def test_slurm_launcher_composes_for_the_paper_scale_experiment():
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(
            "train",
            overrides=["hydra/launcher=slurm", "hydra.launcher.partition=gpu", "experiment=table1", "trainer=gpu"],
            return_hydra_config=True,
        )
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher") and launcher.partition == "gpu" and launcher.gpus_per_node == 1
    assert cfg.trainer.accelerator == "gpu" and cfg.scale.name == "paper"
