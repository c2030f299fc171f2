"""OmegaConf resolvers used by ``conf/`` (registered once, on import of the entry points)."""
from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

import angionav.settings  # noqa: F401  (Hydra ConfigStore: structured configs that conf/ builds on)


def run_name(model_name: str, ablations: DictConfig | dict | None) -> str:
    """``scarunet`` + ``{"simam": False, "se": False}`` -> ``scarunet-no_se-no_simam``."""
    off = sorted(k for k, v in (ablations or {}).items() if v is False)
    return "-".join([model_name, *(f"no_{k}" for k in off)])


if not OmegaConf.has_resolver("run_name"):
    OmegaConf.register_new_resolver("run_name", run_name)
