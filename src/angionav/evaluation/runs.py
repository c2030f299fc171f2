"""Training run directories: find them (a run, a glob, a sweep) and rebuild their models from their own config.

A run directory holds ``config.yaml`` (the resolved config train.py saved) and/or ``.hydra/config.yaml``
(Hydra's composed config), ``.hydra/overrides.yaml``, ``checkpoints/{best,last}.ckpt`` and
``csv/version_*/metrics.csv``. The model is never re-chosen here: it is whatever the run's config says.
"""
from __future__ import annotations

import glob
import re
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

import angionav.config  # noqa: F401  (registers the resolvers an unresolved .hydra/config.yaml uses)
from angionav.errors import AngionavError

if TYPE_CHECKING:  # lightning is slow to import; a bad path should fail fast
    from lightning import LightningModule

CONFIG_FILES = ("config.yaml", ".hydra/config.yaml")
"""Where a run's config is looked for, in order: the resolved copy first, Hydra's composed one second."""


class RunError(AngionavError, RuntimeError):
    """A run directory is missing, incomplete or unreadable; the message names the path."""


def config_path(run_dir: Path) -> Path | None:
    """The run's config file, or None when ``run_dir`` is not a run directory."""
    for name in CONFIG_FILES:
        if (run_dir / name).is_file():
            return run_dir / name
    return None


def is_run_dir(path: Path) -> bool:
    """A directory with a saved config and a ``checkpoints/`` folder."""
    return path.is_dir() and config_path(path) is not None and (path / "checkpoints").is_dir()


def _natural_key(path: Path) -> list:
    # Sweep subfolders 2, 10 sort as numbers, not as text.
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(path))]


def _runs_below(root: Path) -> list[Path]:
    if is_run_dir(root):
        return [root]
    if not root.is_dir():
        return []
    found: list[Path] = []
    for child in sorted(root.iterdir(), key=_natural_key):
        if child.is_dir() and not child.name.startswith("."):
            found.extend(_runs_below(child))
    return found


def find_runs(paths: str | Path | Sequence[str | Path]) -> list[Path]:
    """Run directories named by ``paths``: run directories, globs, or folders (sweeps) holding runs.

    A folder that is not itself a run is searched recursively (a Hydra multirun's numbered or named
    subfolders). Order: as given, each folder's runs in natural order; duplicates dropped.
    Raises ``RunError`` for a path that matches nothing or when no run is found at all.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    runs: list[Path] = []
    for entry in paths:
        text = str(entry)
        if glob.has_magic(text):
            matches = [Path(m) for m in sorted(glob.glob(text), key=lambda m: _natural_key(Path(m)))]
            if not matches:
                raise RunError(f"no path matches the glob '{text}'")
        else:
            if not Path(text).exists():
                raise RunError(f"no such run directory: {text}")
            matches = [Path(text)]
        for match in matches:
            runs.extend(r for r in _runs_below(match) if r not in runs)
    if not runs:
        raise RunError(f"no run directories (a config.yaml and checkpoints/) found in: {', '.join(map(str, paths))}")
    return runs


def load_config(run_dir: str | Path) -> DictConfig:
    """The run's saved config, resolved (interpolations are evaluated now)."""
    run_dir = Path(run_dir)
    path = config_path(run_dir)
    if path is None:
        raise RunError(f"{run_dir} has no config.yaml or .hydra/config.yaml: not a training run directory")
    try:
        cfg = OmegaConf.load(path)
        OmegaConf.resolve(cfg)
    except OmegaConfBaseException as err:
        raise RunError(f"cannot read {path}: {str(err).splitlines()[0]}") from err
    return cfg


def read_overrides(run_dir: str | Path) -> dict[str, str]:
    """The command-line overrides of the run (``.hydra/overrides.yaml``) as {key: value text}; {} if none.

    ``model=unet`` -> {"model": "unet"}; ``+x=1`` / ``~x`` keep their prefix in the key.
    """
    path = Path(run_dir) / ".hydra" / "overrides.yaml"
    if not path.is_file():
        return {}
    overrides = {}
    for item in OmegaConf.to_container(OmegaConf.load(path)) or []:
        key, _, value = str(item).partition("=")
        overrides[key] = value
    return overrides


def checkpoint_path(run_dir: str | Path, checkpoint: str = "best") -> Path:
    """``checkpoints/<checkpoint>.ckpt`` of the run (``best`` or ``last``), or a file path as given."""
    candidate = Path(checkpoint)
    path = candidate if candidate.suffix == ".ckpt" else Path(run_dir) / "checkpoints" / f"{checkpoint}.ckpt"
    if not path.is_file():
        raise RunError(f"checkpoint not found: {path}")
    return path


def build_module(cfg: DictConfig) -> LightningModule:
    """The run's LightningModule with a freshly built net, exactly as train.py builds it (untrained)."""
    from angionav.train import build_module as build

    return build(cfg)


def load_run(run_dir: str | Path, checkpoint: str = "best") -> tuple[DictConfig, LightningModule]:
    """Rebuild a run's module from its own config and load ``checkpoint``'s weights (on CPU, eval mode).

    Returns (cfg, module). Raises ``RunError`` when the config or checkpoint is missing or the weights
    do not fit the model the config describes.
    """
    run_dir = Path(run_dir)
    cfg = load_config(run_dir)
    ckpt = checkpoint_path(run_dir, checkpoint)
    module = build_module(cfg)
    try:
        state = torch.load(ckpt, map_location="cpu", weights_only=False)["state_dict"]
        module.load_state_dict(state)
    except (KeyError, RuntimeError, EOFError, OSError) as err:
        first_line = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise RunError(f"cannot load {ckpt} into the model of {config_path(run_dir)}: {first_line}") from err
    return cfg, module.eval()


def logged_metrics(run_dir: str | Path) -> pd.DataFrame:
    """The run's CSV-logger metrics, one row per logging step.

    A resumed run logs into a new ``csv/version_*``; all versions are concatenated in order.
    """
    versions = sorted((Path(run_dir) / "csv").glob("version_*/metrics.csv"), key=_natural_key)
    if not versions:
        raise RunError(f"{run_dir} has no csv/version_*/metrics.csv")
    return pd.concat([pd.read_csv(v) for v in versions], ignore_index=True)
