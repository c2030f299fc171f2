"""Config composition: every Table II ablation is a Hydra choice that composes and records itself."""

from __future__ import annotations

import pytest
from conftest import REPO
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import angionav.config  # noqa: F401

ABLATIONS = {
    "no_coordatt": ("model", "use_coordatt"),
    "no_simam": ("model", "use_simam"),
    "no_se": ("model", "use_se"),
    "no_aspp": ("model", "use_aspp"),
    "no_aux": ("model", "aux"),
}


def make(overrides: list[str]):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return compose("train", overrides=overrides)


def test_default_is_full_scarunet_on_phantom():
    cfg = make([])
    assert cfg.data.source == "phantom" and cfg.model_name == "scarunet"
    assert all(cfg.model[key] for _, key in ABLATIONS.values())
    assert cfg.ablations == {} and cfg.run_name == "scarunet"
    assert (cfg.loss.w1, cfg.loss.w2, cfg.loss.w3, cfg.loss.w4) == (1.0, 0.5, 1.0, 0.5)
    assert (cfg.loss.alpha, cfg.loss.beta, cfg.loss.gamma) == (0.7, 0.3, 0.75)
    assert cfg.optimizer.lr == 1e-4 and cfg.optimizer.weight_decay == 1e-4


@pytest.mark.parametrize("name", sorted(ABLATIONS))
def test_each_ablation_flips_one_flag(name):
    cfg = make([f"ablation={name}"])
    group, key = ABLATIONS[name]
    assert cfg[group][key] is False
    others = [k for n, (_, k) in ABLATIONS.items() if n != name]
    assert all(cfg.model[k] for k in others)
    assert cfg.run_name == f"scarunet-{name}"


def test_dice_only_switches_off_focal_tversky():
    cfg = make(["ablation=dice_only"])
    assert cfg.loss.w2 == 0.0 and cfg.loss.w4 == 0.0 and cfg.loss.w1 == 1.0
    assert cfg.module.loss.w2 == 0.0  # the module receives the ablated loss
    assert cfg.ablations == {"hybrid_loss": False}


def test_ablations_compose_as_a_list():
    cfg = make(["ablation=[no_simam,no_se]"])
    assert not cfg.model.use_simam and not cfg.model.use_se and cfg.model.use_coordatt
    assert OmegaConf.to_container(cfg.ablations) == {"simam": False, "se": False}
    assert cfg.run_name == "scarunet-no_se-no_simam"


def test_paper_scale_matches_the_paper():
    cfg = make(["scale=paper"])
    assert cfg.data.image_size == 512 and cfg.data.batch_size == 16
    assert cfg.model.base_width * 2**cfg.model.depth == 1024  # ASPP context tensor channels


@pytest.mark.parametrize("data", ["phantom", "arcade", "cimat80"])
def test_every_dataset_takes_a_root(data):
    cfg = make([f"data={data}", "data.root=some/where"])
    assert cfg.data.root == "some/where"


def test_unknown_key_is_rejected():
    with pytest.raises(Exception, match="no_such_key"):
        make(["no_such_key=1"])
