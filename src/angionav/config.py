"""OmegaConf resolvers used by ``conf/`` (registered once, on import of the entry points), and where ``conf/`` is."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from angionav.runs import config_hash


def conf_dir() -> Path:
    """The Hydra config directory: the repository's ``conf/`` in a source checkout, else the installed
    ``angionav.conf`` package (the same files, shipped with the wheel). Works from any working directory."""
    checkout = Path(__file__).resolve().parents[2] / "conf"  # src/angionav/config.py -> <repo>/conf
    if (checkout / "train.yaml").is_file():
        return checkout
    from importlib.resources import files

    return Path(str(files("angionav.conf")))


def run_name(model_name: str, ablations: DictConfig | dict | None) -> str:
    """``scarunet`` + ``{"simam": False, "se": False}`` -> ``scarunet-no_se-no_simam``."""
    off = sorted(k for k, v in (ablations or {}).items() if v is False)
    return "-".join([model_name, *(f"no_{k}" for k in off)])


def _config_hash(*, _root_: DictConfig) -> str:
    """``${config_hash:}``: the short hash of the whole config's identity part (``angionav.runs.config_hash``)."""
    return config_hash(_root_)


if not OmegaConf.has_resolver("config_hash"):
    OmegaConf.register_new_resolver("config_hash", _config_hash, use_cache=False)
if not OmegaConf.has_resolver("run_name"):
    OmegaConf.register_new_resolver("run_name", run_name)
