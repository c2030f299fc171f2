"""Training entry: one Hydra config in, a fitted run directory out (checkpoints, CSV metrics, config)."""
from __future__ import annotations

import logging
from pathlib import Path

import lightning as L
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig, OmegaConf

import angionav.config  # noqa: F401  (registers resolvers)

log = logging.getLogger(__name__)


def run_dir_of(cfg: DictConfig) -> Path:
    """The Hydra output directory of this run, or ``cfg.run_dir`` when composed without Hydra's runtime."""
    if cfg.get("run_dir"):
        return Path(cfg.run_dir)
    return Path(HydraConfig.get().runtime.output_dir)


def build_callbacks(cfg: DictConfig, run_dir: Path) -> list[L.Callback]:
    checkpoints = run_dir / "checkpoints"
    periodic = bool(cfg.checkpoint_every_n_steps)
    best = ModelCheckpoint(dirpath=checkpoints, filename="best", monitor=cfg.monitor, mode=cfg.monitor_mode,
                           save_top_k=1, save_last=not periodic, enable_version_counter=False,
                           auto_insert_metric_name=False)
    # A step-based last.ckpt, so that a run killed mid-epoch loses little work (ckpt_path=last resumes it).
    last = ModelCheckpoint(dirpath=checkpoints, every_n_train_steps=cfg.checkpoint_every_n_steps, save_top_k=0,
                           save_last=True, enable_version_counter=False) if periodic else None
    extra = [instantiate(c) for c in (cfg.get("callbacks") or {}).values()]
    return [c for c in (best, last, *extra) if c is not None]


def build_logger(cfg: DictConfig, run_dir: Path):
    if not cfg.get("logger"):
        return False
    return instantiate(cfg.logger, save_dir=str(run_dir))


def build_module(cfg: DictConfig) -> L.LightningModule:
    """The run's LightningModule around a freshly built (untrained) ``cfg.model``."""
    net = instantiate(cfg.model)
    scheduler = instantiate(cfg.scheduler) if cfg.get("scheduler") else None
    return instantiate(cfg.module, net=net, optimizer=instantiate(cfg.optimizer), scheduler=scheduler)


def git_commit() -> str:
    """Short commit of the code that trains (``+dirty`` with uncommitted changes), or ``unknown``."""
    from angionav.evaluation.tables import git_commit as commit_of

    return commit_of(Path(__file__).resolve().parent)


def run(cfg: DictConfig) -> dict[str, float]:
    """Fit ``cfg.module`` on ``cfg.data``; returns the final callback metrics (floats)."""
    torch.set_num_threads(cfg.get("num_threads") or torch.get_num_threads())
    L.seed_everything(cfg.seed, workers=True)
    run_dir = run_dir_of(cfg)
    run_dir.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, run_dir / "config.yaml", resolve=True)
    OmegaConf.save({"commit": git_commit()}, run_dir / "commit.yaml")

    datamodule = instantiate(cfg.data)
    module = build_module(cfg)
    trainer = L.Trainer(**OmegaConf.to_container(cfg.trainer, resolve=True), default_root_dir=str(run_dir),
                        callbacks=build_callbacks(cfg, run_dir), logger=build_logger(cfg, run_dir))
    ckpt_path = cfg.get("ckpt_path")
    if ckpt_path == "last" and not (run_dir / "checkpoints" / "last.ckpt").exists():
        log.info("ckpt_path=last but no checkpoint in %s yet: starting from scratch", run_dir / "checkpoints")
        ckpt_path = None
    elif ckpt_path == "last":
        ckpt_path = str(run_dir / "checkpoints" / "last.ckpt")
    trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path)
    metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
    log.info("run %s finished at step %d: %s", cfg.run_name, trainer.global_step,
             {k: round(v, 4) for k, v in metrics.items() if k.startswith("val/")})
    return {**metrics, "global_step": float(trainer.global_step)}
