"""train.py init_weights=...: a warm start loads the network weights of a run or shipped model, nothing else."""

from __future__ import annotations

import pytest
import torch
from conftest import REPO
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import angionav.config  # noqa: F401
from angionav.runs import RunError, build_module, export_run
from angionav.train import warm_start

TINY = ["scale.image_size=64", "scale.unet_width=4", "trainer.enable_progress_bar=false", "num_threads=1"]


def _cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return compose("train", overrides=[*TINY, *overrides])


def _source_run(root, cfg):
    """A 'trained' run of ``cfg``: its resolved config and a best.ckpt of seeded random weights."""
    torch.manual_seed(123)
    module = build_module(cfg)
    root.mkdir(parents=True)
    OmegaConf.save(cfg, root / "config.yaml", resolve=True)
    (root / "checkpoints").mkdir()
    torch.save({"state_dict": module.state_dict(), "global_step": 40}, root / "checkpoints" / "best.ckpt")
    return root, module


def test_warm_start_loads_the_network_of_a_run_and_of_its_shipped_folder(tmp_path):
    cfg = _cfg()
    run_dir, source = _source_run(tmp_path / "run", cfg)
    shipped = export_run(run_dir, tmp_path / "models" / "tiny")
    for init, atol in ((run_dir, 0.0), (shipped, 1e-2)):  # the shipped weights are fp16
        torch.manual_seed(0)
        fresh = build_module(cfg)
        before = {k: v.clone() for k, v in fresh.net.state_dict().items()}
        warm_start(fresh, OmegaConf.merge(cfg, {"init_weights": str(init)}))
        after = fresh.net.state_dict()
        moved = [k for k in after if after[k].is_floating_point() and not torch.equal(after[k], before[k])]
        assert moved  # the weights changed ...
        for k, v in source.net.state_dict().items():  # ... to the source's
            torch.testing.assert_close(after[k].float(), v.float(), atol=atol, rtol=0)


def test_warm_start_from_another_model_or_task_is_a_one_line_error(tmp_path):
    run_dir, _ = _source_run(tmp_path / "run", _cfg())
    wider = _cfg("scale.unet_width=8")
    with pytest.raises(RunError, match="trained with another model") as err:
        warm_start(build_module(wider), OmegaConf.merge(wider, {"init_weights": str(run_dir)}))
    assert "\n" not in str(err.value) and "model." in str(err.value)
    with pytest.raises(RunError, match="not found"):
        warm_start(build_module(wider), OmegaConf.merge(wider, {"init_weights": str(tmp_path / "nothing")}))
