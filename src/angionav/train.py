"""Training entry: one Hydra config in, a fitted run directory out (checkpoints, CSV metrics, config)."""

from __future__ import annotations

import logging
import random
import shutil
from pathlib import Path

import lightning as L
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

import angionav.config  # noqa: F401  (registers resolvers)
from angionav.runs import (
    KINDS,
    RunError,
    _load_into,
    build_module,
    config_diff,
    config_hash,
    git_commit,
    load_weights_file,
    open_run,
)

log = logging.getLogger(__name__)


def run_dir_of(cfg: DictConfig) -> Path:
    """The Hydra output directory of this run, or ``cfg.run_dir`` when composed without Hydra's runtime."""
    if cfg.get("run_dir"):
        return Path(cfg.run_dir)
    return Path(HydraConfig.get().runtime.output_dir)


class RNGState(L.Callback):
    """Puts the global random-number states of a run into its checkpoints and restores them on resume: torch
    (CPU and CUDA), numpy's legacy global state and Python's ``random``, the generators the model and the loop
    draw from in the training process (dropout, for one).

    The data draw from nothing a checkpoint would have to carry: the training loader's order and every item's
    augmentation are functions of ``(seed, epoch, index)`` (``ResumableRandomSampler`` and
    ``SeededAugmentation`` in ``angionav.data.datamodule``), and its place in the epoch is the loader's own
    state, which Lightning checkpoints too. So a run resumed from any checkpoint, mid-epoch or at an epoch's end,
    draws the same batches, augmentations and dropout as the uninterrupted run, with any ``data.num_workers``.
    Every value is a tensor, int, str or list, so ``weights_only=True`` loads it.
    """

    def __init__(self) -> None:
        self._pending: dict | None = None

    def state_dict(self) -> dict:
        version, mt, gauss = random.getstate()[0], random.getstate()[1], random.getstate()[2]
        np_state = np.random.get_state()  # noqa: NPY002 (the legacy global generator is the state to keep)
        return {
            "torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            "numpy": {
                "key": torch.from_numpy(np_state[1].astype(np.int64)),
                "name": np_state[0],
                "pos": int(np_state[2]),
                "has_gauss": int(np_state[3]),
                "cached": float(np_state[4]),
            },
            "python": {"version": version, "state": list(mt), "gauss": gauss},
        }

    def load_state_dict(self, state_dict: dict) -> None:
        self._pending = state_dict

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Restore after everything that seeds (seed_everything, module and data setup) has run."""
        state, self._pending = self._pending, None
        if not state:
            return
        torch.set_rng_state(state["torch"])
        if state["cuda"] and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda"])
        n = state["numpy"]
        np.random.set_state((n["name"], n["key"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["cached"]))  # noqa: NPY002
        p = state["python"]
        random.setstate((p["version"], tuple(p["state"]), p["gauss"]))


def build_callbacks(cfg: DictConfig, run_dir: Path) -> list[L.Callback]:
    checkpoints = run_dir / "checkpoints"
    periodic = bool(cfg.checkpoint_every_n_steps)
    best = ModelCheckpoint(
        dirpath=checkpoints,
        filename="best",
        monitor=cfg.monitor,
        mode=cfg.monitor_mode,
        save_top_k=1,
        save_last=not periodic,
        enable_version_counter=False,
        auto_insert_metric_name=False,
    )
    # A step-based last.ckpt, so that a run killed mid-epoch loses little work (ckpt_path=last resumes it).
    last = (
        ModelCheckpoint(
            dirpath=checkpoints,
            every_n_train_steps=cfg.checkpoint_every_n_steps,
            save_top_k=0,
            save_last=True,
            enable_version_counter=False,
        )
        if periodic
        else None
    )
    extra = [instantiate(c) for c in (cfg.get("callbacks") or {}).values()]
    return [c for c in (best, last, RNGState(), *extra) if c is not None]


def build_logger(cfg: DictConfig, run_dir: Path):
    if not cfg.get("logger"):
        return False
    return instantiate(cfg.logger, save_dir=str(run_dir))


def check_same_config(cfg: DictConfig, run_dir: Path) -> None:
    """Refuse (one line, naming the differing keys) a folder whose ``config.yaml`` is another config's, unless
    ``overwrite=true``."""
    saved = run_dir / "config.yaml"
    if saved.is_file() and not cfg.get("overwrite"):
        differ = config_diff(OmegaConf.load(saved), cfg)
        if differ:
            shown = ", ".join(differ[:8]) + (f" (+{len(differ) - 8} more)" if len(differ) > 8 else "")
            raise RunError(
                f"{run_dir} holds a run of another config (differs in {shown}): choose another run_dir "
                "or pass overwrite=true to replace it"
            )


def prepare_run_dir(cfg: DictConfig, run_dir: Path) -> str | None:
    """Check ``run_dir`` against this config before training; returns the checkpoint to resume (or None).

    - a finished run (``done.yaml``) of the same config is never trained over: ``run`` skips it
      (``overwrite=true`` trains it again from scratch);
    - a folder holding another config's run is refused, naming the differing keys;
    - checkpoints of an unfinished run are resumed only with ``ckpt_path=last``, else refused;
    - the checkpoint to resume is loaded with ``weights_only=True`` first (a pickled object is refused).

    Raises:
        RunError: one line, naming the folder and what to do.
    """
    ckpts = run_dir / "checkpoints"
    check_same_config(cfg, run_dir)
    if cfg.get("overwrite"):
        for stale in (ckpts, run_dir / "csv"):
            if stale.is_dir():
                shutil.rmtree(stale)
        (run_dir / "done.yaml").unlink(missing_ok=True)
        return None
    last = ckpts / "last.ckpt"
    if cfg.get("ckpt_path") == "last":
        if not last.is_file():
            log.info("ckpt_path=last but no checkpoint in %s yet: starting from scratch", ckpts)
            return None
        load_weights_file(last)  # refuses a crafted checkpoint before Lightning unpickles it
        return str(last)
    if cfg.get("ckpt_path"):
        load_weights_file(cfg.ckpt_path)
        return str(cfg.ckpt_path)
    if any(ckpts.glob("*.ckpt")):
        raise RunError(
            f"{run_dir} already holds checkpoints of an unfinished run: resume it with ckpt_path=last, "
            "or pass overwrite=true to train again from scratch"
        )
    return None


def warm_start(module: L.LightningModule, cfg: DictConfig) -> None:
    """Load the network weights of ``cfg.init_weights`` (a run folder, a ``.ckpt`` or a shipped ``models/<name>``).

    Only the network: the optimizer, the schedule and the step count start afresh. The run given must be of this
    task and build the same network (same ``model`` config), else a one-line :class:`RunError`.
    """
    source = open_run(cfg.init_weights, kind=KINDS.get(cfg.task, cfg.task), role="init_weights")
    want = OmegaConf.to_container(cfg.model, resolve=True)
    have = OmegaConf.to_container(source.config.model, resolve=True) if "model" in source.config else None
    if have != want:
        diff = config_diff({"model": have or {}}, {"model": want})
        raise RunError(f"init_weights={cfg.init_weights} was trained with another model: {', '.join(diff[:5])}")
    _load_into(module.net, source.state_dict(), source.weights)
    log.info("warm start: network weights from %s (%s steps)", source.id, source.step())


def run(cfg: DictConfig) -> dict[str, float]:
    """Fit ``cfg.module`` on ``cfg.data``; returns the final callback metrics (floats).

    A finished run of the same config (``done.yaml`` in its folder) is skipped with a log line and its saved
    metrics are returned; see :func:`prepare_run_dir` for what else is refused.
    """
    torch.set_num_threads(cfg.get("num_threads") or torch.get_num_threads())
    run_dir = run_dir_of(cfg)
    done = run_dir / "done.yaml"
    if done.is_file() and not cfg.get("overwrite"):
        check_same_config(cfg, run_dir)  # a different config in the folder is still an error
        log.warning("run %s is already finished (%s): skipped; pass overwrite=true to train it again", run_dir, done)
        return {k: float(v) for k, v in OmegaConf.to_container(OmegaConf.load(done)).get("metrics", {}).items()}
    ckpt_path = prepare_run_dir(cfg, run_dir)
    L.seed_everything(cfg.seed, workers=True)
    run_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
    chash = config_hash(cfg)
    OmegaConf.save({"commit": git_commit(), "config_hash": chash}, run_dir / "commit.yaml")

    datamodule = instantiate(cfg.data)
    module = build_module(cfg)
    if cfg.get("init_weights") and ckpt_path is None:
        warm_start(module, cfg)
    logger = build_logger(cfg, run_dir)
    if logger:  # the resolved config, as the logger's hyperparameters (hparams.yaml for the CSV logger)
        logger.log_hyperparams({**OmegaConf.to_container(cfg, resolve=True), "config_hash": chash})
    trainer = L.Trainer(
        **OmegaConf.to_container(cfg.trainer, resolve=True),
        default_root_dir=str(run_dir),
        callbacks=build_callbacks(cfg, run_dir),
        logger=logger,
    )
    trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    log.info(
        "run %s finished at step %d: %s",
        cfg.run_name,
        trainer.global_step,
        {k: round(v, 4) for k, v in metrics.items() if k.startswith("val/")},
    )
    result = {**metrics, "global_step": float(trainer.global_step)}
    if not trainer.interrupted:
        OmegaConf.save({"global_step": trainer.global_step, "config_hash": chash, "metrics": result}, done)
    return result
