"""Train a model: ``python train.py model=scarunet ablation=no_simam`` (see conf/train.yaml)."""
import hydra
from omegaconf import DictConfig

import angionav.config  # noqa: F401  (registers resolvers before Hydra composes)


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    from angionav.train import run

    metrics = run(cfg)
    return metrics.get(cfg.monitor)  # the value an Optuna sweep optimises


if __name__ == "__main__":
    main()
