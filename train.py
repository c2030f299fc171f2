"""Train a model: ``python train.py model=scarunet ablation=no_simam`` (see conf/train.yaml)."""
import sys

import hydra
from omegaconf import DictConfig

import angionav.config  # noqa: F401  (registers resolvers before Hydra composes)
import angionav.data.phantom.config  # noqa: F401  (Hydra ConfigStore: schema/phantom, PhantomConfig's defaults)
from angionav.errors import AngionavError
from angionav.settings import check_ablations


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    from angionav.train import run

    try:
        check_ablations(cfg)  # model=unet ablation=no_simam: one line, before anything is built
        metrics = run(cfg)
    except AngionavError as err:  # a user's mistake (missing data, bad path): one line, no traceback
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    return metrics.get(cfg.monitor)  # the value an Optuna sweep optimises


if __name__ == "__main__":
    main()
