"""Evaluate training runs into result tables: ``python evaluate.py table=table1 runs='runs/table1_cpu/*/*'``."""
import hydra
from omegaconf import DictConfig

import angionav.config  # noqa: F401  (registers resolvers before Hydra composes)


@hydra.main(version_base="1.3", config_path="conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    from angionav.evaluation.entry import main as evaluate

    evaluate(cfg)


if __name__ == "__main__":
    main()
