"""Training runs end to end: fast_dev_run for every ablation, same seed -> same metrics, kill and resume."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
import torch
from hydra import compose, initialize_config_dir

import angionav.config  # noqa: F401
from angionav.train import run
from conftest import REPO

TINY = ["scale.image_size=64", "scale.unet_width=4", "scale.batch_size=2", "data.num_samples.train=4",
        "data.num_samples.val=2", "trainer.enable_progress_bar=false", "num_threads=1"]


def train(tmp_path, overrides: list[str]) -> dict[str, float]:
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[*TINY, f"run_dir={tmp_path}", *overrides])
    return run(cfg)


@pytest.mark.parametrize("ablation", ["[]", "no_coordatt", "no_simam", "no_se", "no_aspp", "dice_only", "no_aux",
                                      "[no_simam,no_se]"])
def test_fast_dev_run_every_ablation(tmp_path, ablation):
    metrics = train(tmp_path, [f"ablation={ablation}", "trainer.fast_dev_run=true"])
    assert torch.isfinite(torch.tensor(metrics["val/loss"]))
    assert 0.0 <= metrics["val/dice"] <= 1.0


def test_run_directory_records_config_and_checkpoints(tmp_path):
    train(tmp_path, ["ablation=no_se", "trainer.max_epochs=1"])
    saved = (tmp_path / "config.yaml").read_text()
    assert "se: false" in saved and "use_se: false" in saved and "run_name: scarunet-no_se" in saved
    assert (tmp_path / "checkpoints" / "best.ckpt").exists() and (tmp_path / "checkpoints" / "last.ckpt").exists()


def test_same_seed_same_metrics(tmp_path):
    first = train(tmp_path / "a", ["trainer.max_epochs=2", "seed=3"])
    second = train(tmp_path / "b", ["trainer.max_epochs=2", "seed=3"])
    assert first["val/dice"] == second["val/dice"] and first["val/loss"] == second["val/loss"]


def test_killed_run_resumes_to_the_same_step(tmp_path):
    """Kill training mid-way, resume with ckpt_path=last, and finish at max_steps."""
    args = [sys.executable, str(REPO / "train.py"), *TINY, "data.num_samples.train=8", "trainer.max_steps=60",
            "trainer.max_epochs=-1", "checkpoint_every_n_steps=5", "trainer.check_val_every_n_epoch=5",
            f"hydra.run.dir={tmp_path}"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    last = tmp_path / "checkpoints" / "last.ckpt"
    proc = subprocess.Popen(args, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    step_at_kill = 0
    while time.time() < deadline and proc.poll() is None:
        if last.exists():
            try:
                step_at_kill = torch.load(last, map_location="cpu", weights_only=False)["global_step"]
            except Exception:  # being written
                step_at_kill = 0
            if step_at_kill >= 10:
                proc.send_signal(signal.SIGKILL)
                break
        time.sleep(0.05)
    proc.wait()
    assert 10 <= step_at_kill < 60, "the run should have been killed mid-way"
    done = subprocess.run([*args, "ckpt_path=last"], cwd=REPO, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert torch.load(last, map_location="cpu", weights_only=False)["global_step"] == 60


def test_missing_dataset_is_one_line_error(tmp_path):
    """train.py on a dataset root that does not exist: one `error:` line naming the path, exit 2."""
    missing = tmp_path / "no_arcade_here"
    done = subprocess.run([sys.executable, str(REPO / "train.py"), "data=arcade", f"data.root={missing}",
                           "trainer.fast_dev_run=true", f"hydra.run.dir={tmp_path / 'run'}"],
                          cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and str(missing) in errors[0]


def _final_val_loss(run_dir) -> float:
    from omegaconf import OmegaConf

    return float(OmegaConf.load(run_dir / "done.yaml").metrics["val/loss"])


@pytest.mark.slow  # three tiny training processes
def test_resume_after_sigkill_equals_the_uninterrupted_run(tmp_path):
    """SIGKILL after an epoch-end checkpoint, resume with ckpt_path=last: the same final val/loss as a run that was
    never interrupted (the checkpoint carries torch, numpy, Python and albumentations random states)."""
    common = [sys.executable, str(REPO / "train.py"), *TINY, "data.num_samples.train=8", "trainer.max_steps=24",
              "trainer.max_epochs=-1", "checkpoint_every_n_steps=4", "trainer.check_val_every_n_epoch=2"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    whole = tmp_path / "whole"
    done = subprocess.run([*common, f"hydra.run.dir={whole}"], cwd=REPO, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    killed = tmp_path / "killed"
    last = killed / "checkpoints" / "last.ckpt"
    proc = subprocess.Popen([*common, f"hydra.run.dir={killed}"], cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline, step_at_kill = time.time() + 300, 0
    while time.time() < deadline and proc.poll() is None:
        if last.exists():
            try:
                step_at_kill = torch.load(last, map_location="cpu", weights_only=True)["global_step"]
            except Exception:  # being written
                step_at_kill = 0
            if step_at_kill >= 8:
                proc.send_signal(signal.SIGKILL)
                break
        time.sleep(0.05)
    proc.wait()
    assert not (killed / "done.yaml").exists(), "the run should have been killed mid-way"
    resumed = subprocess.run([*common, f"hydra.run.dir={killed}", "ckpt_path=last"], cwd=REPO, env=env,
                             capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert torch.load(last, map_location="cpu", weights_only=True)["global_step"] == 24
    assert _final_val_loss(killed) == pytest.approx(_final_val_loss(whole), abs=1e-6)


def test_a_finished_run_is_skipped_and_another_config_refused(tmp_path):
    from angionav.errors import RunError

    first = train(tmp_path, ["trainer.max_epochs=1"])
    stamp = (tmp_path / "checkpoints" / "last.ckpt").stat().st_mtime_ns
    again = train(tmp_path, ["trainer.max_epochs=1"])
    assert again["val/loss"] == first["val/loss"] and (tmp_path / "checkpoints" / "last.ckpt").stat().st_mtime_ns == stamp
    with pytest.raises(RunError, match=r"another config \(differs in optimizer.lr\)"):
        train(tmp_path, ["trainer.max_epochs=1", "optimizer.lr=0.5"])
    (tmp_path / "done.yaml").unlink()  # an unfinished run: resumed only on request
    with pytest.raises(RunError, match="resume it with ckpt_path=last"):
        train(tmp_path, ["trainer.max_epochs=1"])
    hparams = list((tmp_path / "csv").glob("version_*/hparams.yaml"))
    assert hparams and "config_hash" in hparams[0].read_text() and "optimizer" in hparams[0].read_text()
