"""Every ``experiment=`` composes, and every ``model=`` with each ``ablation=`` that applies to it composes and
instantiates (tiny sizes): a renamed key, a broken interpolation or a wrong ``_target_`` fails here, not hours
into a run."""

from __future__ import annotations

import pytest
import torch
from conftest import REPO
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from omegaconf import OmegaConf

import angionav.config  # noqa: F401
from angionav.segmentation.blocks import ASPP, CoordAttention, SimAM, SqueezeExcitation

CONF = REPO / "conf"
EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
ABLATIONS = sorted(p.stem for p in (CONF / "ablation").glob("*.yaml"))
SEGMENTATION_MODELS = sorted(
    p.stem for p in (CONF / "model").glob("*.yaml") if "segmentation" in OmegaConf.load(p).model._target_
)
GRAPH_MODELS = sorted(
    p.stem for p in (CONF / "model").glob("*.yaml") if "reasoning" in OmegaConf.load(p).model._target_
)
TINY = [
    "scale.image_size=64",
    "scale.unet_width=4",
    "scale.deeplab_encoder=resnet18",
    "scale.transunet.resnet_layers=[1,1,1]",
    "scale.transunet.resnet_channels=[16,32,64]",
    "scale.transunet.stem_channels=8",
    "scale.transunet.norm_groups=4",
    "scale.transunet.vit_depth=1",
    "scale.transunet.vit_dim=32",
    "scale.transunet.heads=2",
    "scale.transunet.head_channels=16",
    "scale.transunet.decoder_channels=[16,8,8,4]",
    "scale.swinunet.embed_dim=12",
    "scale.swinunet.depths=[1,1,1,1]",
    "scale.swinunet.num_heads=[1,1,2,2]",
    "scale.swinunet.window_size=4",
]
# Which module each model ablation removes from SCAR-UNet (no_aux removes the auxiliary head's parameters).
REMOVES = {"no_se": SqueezeExcitation, "no_coordatt": CoordAttention, "no_simam": SimAM, "no_aspp": ASPP}


def make(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("train", overrides=overrides)


def applies(model: str, ablation: str) -> bool:
    """An ablation applies when every model key it switches off is an option of the model."""
    model_keys = set(OmegaConf.load(CONF / "model" / f"{model}.yaml").model)
    return set(OmegaConf.load(CONF / "ablation" / f"{ablation}.yaml").get("model", {})) <= model_keys


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes_and_resolves(name):
    cfg = make([f"experiment={name}"])
    resolved = OmegaConf.to_container(cfg, resolve=True)
    own = OmegaConf.load(CONF / "experiment" / f"{name}.yaml")
    for key, value in own.items():
        if key in ("defaults", "hydra") or OmegaConf.is_interpolation(own, key):
            continue
        if not isinstance(value, (dict, list)) and not OmegaConf.is_config(value):
            assert resolved[key] == value, key  # the experiment's own top-level settings win
    assert resolved["run_name"].startswith(resolved["model_name"])


CASES = [(m, a) for m in SEGMENTATION_MODELS for a in [None, *ABLATIONS] if a is None or applies(m, a)]


@pytest.mark.parametrize("model, ablation", CASES, ids=[f"{m}-{a or 'full'}" for m, a in CASES])
def test_model_and_ablation_compose_and_instantiate(model, ablation):
    overrides = [f"model={model}", *TINY] + ([f"ablation={ablation}"] if ablation else [])
    cfg = make(overrides)
    net = instantiate(cfg.model)
    assert isinstance(net, torch.nn.Module) and sum(p.numel() for p in net.parameters()) > 0
    name = cfg.run_name
    assert name == (
        model
        if ablation in (None,)
        else f"{model}-{ablation}"
        if ablation != "dice_only"
        else f"{model}-no_hybrid_loss"
    )
    if model == "scarunet" and ablation in REMOVES:
        full = instantiate(make([f"model={model}", *TINY]).model)
        kind = REMOVES[ablation]
        assert any(isinstance(m, kind) for m in full.modules())
        assert not any(isinstance(m, kind) for m in net.modules())
    if model == "scarunet" and ablation == "no_aux":
        full = instantiate(make([f"model={model}", *TINY]).model)
        assert sum(p.numel() for p in net.parameters()) < sum(p.numel() for p in full.parameters())


def test_the_model_ablations_apply_to_scarunet_only():
    model_ablations = [a for a in ABLATIONS if OmegaConf.load(CONF / "ablation" / f"{a}.yaml").get("model")]
    assert model_ablations and all(applies("scarunet", a) for a in model_ablations)
    assert not any(applies(m, a) for m in SEGMENTATION_MODELS if m != "scarunet" for a in model_ablations)


@pytest.mark.parametrize("model", GRAPH_MODELS)
def test_graph_models_compose_and_instantiate(model):
    cfg = make(["task=graph", f"model={model}"])
    net = instantiate(cfg.model)
    assert isinstance(net, torch.nn.Module)
    assert cfg.model.conv == model
