"""Hydra entry points of the console scripts (``angionav-train``, ``angionav-evaluate``, ``angionav-figures``).

The root scripts ``train.py``, ``evaluate.py`` and ``figures.py`` call these same functions. The configs come from
:func:`angionav.config.conf_dir`, so the commands work from any folder (outputs go under the current one).
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig, OmegaConf

import angionav.data.phantom.config  # noqa: F401  (Hydra ConfigStore: schema/phantom, PhantomConfig's defaults)
from angionav.config import conf_dir
from angionav.errors import AngionavError

CONF = str(conf_dir())


@hydra.main(version_base="1.3", config_path=CONF, config_name="train")
def train(cfg: DictConfig) -> float | None:
    """Train a model: ``angionav-train model=scarunet ablation=no_simam`` (see conf/train.yaml)."""
    from angionav.settings import check_ablations
    from angionav.train import run

    try:
        check_ablations(cfg)  # model=unet ablation=no_simam: one line, before anything is built
        metrics = run(cfg)
    except AngionavError as err:  # a user's mistake (missing data, bad path): one line, no traceback
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    return metrics.get(cfg.monitor)  # the value an Optuna sweep optimises


@hydra.main(version_base="1.3", config_path=CONF, config_name="evaluate")
def evaluate(cfg: DictConfig) -> None:
    """Evaluate training runs into result tables: ``angionav-evaluate table=table1 runs='runs/table1_cpu/*/*'``."""
    from angionav.evaluation.entry import main as run_evaluation

    run_evaluation(cfg)


@hydra.main(version_base="1.3", config_path=CONF, config_name="figures")
def figures(cfg: DictConfig) -> None:
    """Write the figure data the notebooks read: ``angionav-figures`` (see conf/figures.yaml)."""
    from angionav.evaluation.figure_data import write_figure_data

    for path in write_figure_data(OmegaConf.to_container(cfg, resolve=True)):
        print(f"wrote {path}")
