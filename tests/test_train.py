"""Training runs end to end: fast_dev_run for every ablation, same seed -> same metrics, kill and resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
import torch
from conftest import REPO
from hydra import compose, initialize_config_dir

import angionav.config  # noqa: F401
from angionav.train import run

TINY = [
    "scale.image_size=64",
    "scale.unet_width=4",
    "scale.batch_size=2",
    "data.num_samples.train=4",
    "data.num_samples.val=2",
    "trainer.enable_progress_bar=false",
    "num_threads=1",
]


def train(tmp_path, overrides: list[str]) -> dict[str, float]:
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[*TINY, f"run_dir={tmp_path}", *overrides])
    return run(cfg)


@pytest.mark.parametrize(
    "ablation", ["[]", "no_coordatt", "no_simam", "no_se", "no_aspp", "dice_only", "no_aux", "[no_simam,no_se]"]
)
def test_fast_dev_run_every_ablation(tmp_path, ablation):
    metrics = train(tmp_path, [f"ablation={ablation}", "trainer.fast_dev_run=true"])
    assert torch.isfinite(torch.tensor(metrics["val/loss"]))


def test_run_directory_records_config_and_checkpoints(tmp_path):
    train(tmp_path, ["ablation=no_se", "trainer.max_epochs=1"])
    saved = (tmp_path / "config.yaml").read_text()
    assert "se: false" in saved and "use_se: false" in saved and "run_name: scarunet-no_se" in saved
    assert (tmp_path / "checkpoints" / "best.ckpt").exists() and (tmp_path / "checkpoints" / "last.ckpt").exists()


def test_same_seed_same_metrics(tmp_path):
    first = train(tmp_path / "a", ["trainer.max_epochs=2", "seed=3"])
    second = train(tmp_path / "b", ["trainer.max_epochs=2", "seed=3"])
    assert first["val/dice"] == second["val/dice"] and first["val/loss"] == second["val/loss"]


@pytest.mark.integration
def test_missing_dataset_is_one_line_error(tmp_path):
    """train.py on a dataset root that does not exist: one `error:` line naming the path, exit 2."""
    missing = tmp_path / "no_arcade_here"
    done = subprocess.run(
        [
            sys.executable,
            str(REPO / "train.py"),
            "data=arcade",
            f"data.root={missing}",
            "trainer.fast_dev_run=true",
            f"hydra.run.dir={tmp_path / 'run'}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=1500,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and str(missing) in errors[0]


def _final(run_dir) -> tuple[dict[str, float], dict[str, torch.Tensor], int]:
    """A finished run's saved metrics, last.ckpt's weights and its global step."""
    from omegaconf import OmegaConf

    ckpt = torch.load(run_dir / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    return dict(OmegaConf.load(run_dir / "done.yaml").metrics), ckpt["state_dict"], ckpt["global_step"]


STEP_LIMIT = ["trainer.max_steps=24", "trainer.max_epochs=-1"]


@pytest.mark.slow  # four tiny training processes
@pytest.mark.integration
@pytest.mark.parametrize(
    "setting",
    [
        pytest.param(STEP_LIMIT, id="whole-images"),
        # random crops, and workers that fetch ahead: a pass made eagerly before Lightning's set_epoch drew the
        # finished epoch again after the epoch-end resume (state dicts 0.016 apart)
        pytest.param([*STEP_LIMIT, "scale.crop_size=32", "data.num_workers=2"], id="random-crops-2-workers"),
        # an epoch limit, as the default trainer config: estimated_stepping_batches made the training loader
        # before the restore and Lightning dropped its place (Lightning #20550), so the epoch began again
        pytest.param(["trainer.max_epochs=6", "trainer.max_steps=-1", "scale.crop_size=32"], id="epoch-limit-crops"),
        # the GAT on phantom vessel graphs: was a plain shuffled PyG loader that restarted its epoch on a resume
        pytest.param([*STEP_LIMIT, "task=graph", "data.batch_size=2"], id="graph"),
    ],
)
def test_resume_after_sigkill_equals_the_uninterrupted_run(tmp_path, setting):
    """SIGKILL mid-epoch, resume with ckpt_path=last, SIGKILL again after an epoch-end checkpoint, resume to the
    end: the same val metrics and every tensor of the state dict (parameters and buffers, BatchNorm running
    statistics included) as a run never interrupted. The checkpoints carry the global torch, numpy and Python
    random states and the training loader's place in its epoch (in the loop state and the datamodule's); the
    order and augmentation of every item are functions of (seed, epoch, index). With the paper's augmentation
    on (the default data config), whole images or random crops, with or without workers, a step or an epoch
    limit; and the graph task."""
    # 8 images, batches of 2: 4 steps an epoch, 24 steps; last.ckpt every 3 steps; validation after epochs 2, 4, 6
    overrides = [
        *TINY,
        "data.num_samples.train=8",
        *setting,
        "checkpoint_every_n_steps=3",
        "trainer.check_val_every_n_epoch=2",
        f"paths.cache={tmp_path / 'cache'}",  # the graph case's labelled graphs
    ]
    train_py, killer = str(REPO / "train.py"), str(REPO / "tests" / "train_killed_at_step.py")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}

    def train_cmd(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, *args], cwd=REPO, env=env, capture_output=True, text=True, timeout=1500)

    whole, killed = tmp_path / "whole", tmp_path / "killed"
    done = train_cmd(train_py, *overrides, f"hydra.run.dir={whole}")
    assert done.returncode == 0, done.stderr[-2000:]
    last = killed / "checkpoints" / "last.ckpt"
    # killed after step 10: last.ckpt is step 9, one batch into the third epoch
    dead = train_cmd(killer, "10", *overrides, f"hydra.run.dir={killed}")
    assert dead.returncode == -signal.SIGKILL, dead.stderr[-2000:]
    assert torch.load(last, map_location="cpu", weights_only=True)["global_step"] == 9
    # resumed, killed after step 13: last.ckpt is step 12, the end of the third epoch
    dead = train_cmd(killer, "13", *overrides, f"hydra.run.dir={killed}", "ckpt_path=last")
    assert dead.returncode == -signal.SIGKILL, dead.stderr[-2000:]
    assert torch.load(last, map_location="cpu", weights_only=True)["global_step"] == 12
    assert not (killed / "done.yaml").exists()
    resumed = train_cmd(train_py, *overrides, f"hydra.run.dir={killed}", "ckpt_path=last")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "not resumable" not in resumed.stderr  # Lightning's warning for a plain DataLoader resumed mid-epoch

    (m_whole, w_whole, step_whole), (m_killed, w_killed, step_killed) = _final(whole), _final(killed)
    assert step_whole == step_killed == 24
    # Before augmentation was reseeded per item, the nested training Compose's generators escaped the checkpoint:
    # val metrics agreed within 1e-5 while BatchNorm running means differed by 0.053. Now the runs are equal.
    for key in ("val/loss", "val/transition_acc" if "task=graph" in setting else "val/dice"):
        assert m_killed[key] == pytest.approx(m_whole[key], abs=1e-6, rel=0), key
    assert w_whole.keys() == w_killed.keys()
    assert any("running_mean" in name for name in w_whole)  # the buffers are compared too
    for name, value in w_whole.items():
        torch.testing.assert_close(w_killed[name], value, atol=1e-6, rtol=0, msg=name)


def test_ckpt_path_last_refuses_another_configs_run_naming_the_keys(tmp_path):
    """An unfinished run of lr=1e-3 is not resumed by a command with lr=3e-3; the error names optimizer.lr."""
    from angionav.errors import RunError

    train(tmp_path, ["trainer.max_epochs=1", "optimizer.lr=1e-3"])
    (tmp_path / "done.yaml").unlink()
    saved = (tmp_path / "config.yaml").read_text()
    with pytest.raises(RunError, match=r"another config \(differs in optimizer.lr\)"):
        train(tmp_path, ["trainer.max_epochs=1", "optimizer.lr=3e-3", "ckpt_path=last"])
    assert (tmp_path / "config.yaml").read_text() == saved  # the other run's config is left as it was


@pytest.mark.integration  # one train.py process that stops before building anything
def test_train_py_refusal_is_one_line_naming_the_keys(tmp_path):
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[*TINY, "optimizer.lr=1e-3", f"run_dir={tmp_path}"])
    OmegaConf.save(cfg, tmp_path / "config.yaml", resolve=True)
    done = subprocess.run(
        [
            sys.executable,
            str(REPO / "train.py"),
            *TINY,
            "optimizer.lr=3e-3",
            "ckpt_path=last",
            f"hydra.run.dir={tmp_path}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=1500,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "differs in optimizer.lr)" in errors[0], done.stderr[-2000:]
    assert not (tmp_path / "checkpoints").exists()


def test_a_finished_run_is_skipped_and_another_config_refused(tmp_path):
    from angionav.errors import RunError

    first = train(tmp_path, ["trainer.max_epochs=1"])
    stamp = (tmp_path / "checkpoints" / "last.ckpt").stat().st_mtime_ns
    again = train(tmp_path, ["trainer.max_epochs=1"])
    assert (
        again["val/loss"] == first["val/loss"] and (tmp_path / "checkpoints" / "last.ckpt").stat().st_mtime_ns == stamp
    )
    with pytest.raises(RunError, match=r"another config \(differs in optimizer.lr\)"):
        train(tmp_path, ["trainer.max_epochs=1", "optimizer.lr=0.5"])
    (tmp_path / "done.yaml").unlink()  # an unfinished run: resumed only on request
    with pytest.raises(RunError, match="resume it with ckpt_path=last"):
        train(tmp_path, ["trainer.max_epochs=1"])
    hparams = list((tmp_path / "csv").glob("version_*/hparams.yaml"))
    assert hparams and "config_hash" in hparams[0].read_text() and "optimizer" in hparams[0].read_text()
