"""Write the figure data the notebooks read: ``python figures.py`` (see conf/figures.yaml)."""
import hydra
from omegaconf import DictConfig, OmegaConf

import angionav.config  # noqa: F401  (registers resolvers before Hydra composes)


@hydra.main(version_base="1.3", config_path="conf", config_name="figures")
def main(cfg: DictConfig) -> None:
    from angionav.evaluation.figure_data import write_figure_data

    for path in write_figure_data(OmegaConf.to_container(cfg, resolve=True)):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
