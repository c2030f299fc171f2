"""One source of truth for settings: the graph and paths groups, the phantom's defaults and seed ranges, the
ablations a model supports, and scale as the one place the training input size is written."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

import angionav.config  # noqa: F401  (resolvers and the ConfigStore)
from angionav.data.phantom.config import PHANTOM_SEED_START, PhantomConfig
from angionav.errors import ConfigError
from angionav.graph.dataset import DEFAULT_GRAPH_CFG
from angionav.settings import GraphSchema, check_ablations

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"


def _compose(name: str, overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(name, overrides=overrides)


def test_graph_defaults_are_one_set() -> None:
    yaml = OmegaConf.to_container(OmegaConf.load(CONF / "graph" / "default.yaml"))
    schema = {k: v for k, v in dataclasses.asdict(GraphSchema()).items() if k != "code_version"}
    assert yaml == DEFAULT_GRAPH_CFG == schema


def test_graph_group_reaches_train_figures_and_plan_without_plus() -> None:
    train = _compose("train", ["task=graph", "graph.closing_radius=3"])
    assert OmegaConf.to_container(train.data, resolve=True)["graph"]["closing_radius"] == 3
    figures = _compose("figures", ["graph.closing_radius=3"])
    assert OmegaConf.to_container(figures.graphs, resolve=True)["graph_kwargs"]["closing_radius"] == 3
    assert _compose("evaluate", ["graph.closing_radius=3"]).graph.closing_radius == 3
    from angionav.pipeline import Pipeline

    plan = _compose(
        "plan", ["graph.closing_radius=3", "segmentation_run=null", "reasoning_run=null", "planner=dijkstra"]
    )
    pipe = Pipeline.from_config(plan)
    assert pipe.graph_cfg["closing_radius"] == 3 and pipe.graph_cfg["min_spur_length"] == 10.0
    assert (
        Pipeline.from_config(_compose("plan", ["segmentation_run=null", "planner=dijkstra"])).graph_cfg
        == DEFAULT_GRAPH_CFG
    )


def test_table3_gaps_are_plan_py_gaps() -> None:
    """Table III's pipelines repair a predicted mask as plan.py does by default (one set of gap settings)."""
    from angionav.graph.gaps import GapSettings

    plan = OmegaConf.to_container(_compose("plan", []).gaps, resolve=True)
    table3 = OmegaConf.to_container(_compose("evaluate", []).table3.gaps, resolve=True)
    assert GapSettings.from_dict(table3) == GapSettings.from_dict(plan)
    assert plan["enabled"] and not plan["given_masks"]  # so ground-truth masks are planned on as given


def test_paths_group_sets_every_data_root() -> None:
    arcade = _compose("train", ["data=arcade", "paths.arcade=/data/arc"])
    assert arcade.data.root == "/data/arc"
    graph = _compose("train", ["task=graph", "data=graph_arcade", "paths.arcade=/data/arc", "paths.cache=/c"])
    assert graph.data.data_root == "/data/arc" and graph.data.cache_root == "/c"
    assert _compose("train", ["data=cimat80", "paths.cimat80=/d/c"]).data.root == "/d/c"
    assert _compose("plan", ["paths.arcade=/data/arc"]).arcade_root == "/data/arc"
    assert _compose("evaluate", ["paths.arcade=/data/arc"]).table3.arcade_root == "/data/arc"


def test_phantom_defaults_come_from_the_dataclass_only() -> None:
    text = (CONF / "data" / "phantom.yaml").read_text()
    assert "detector_size_mm" not in text and "vignetting" not in text
    cfg = _compose("train", ["data.phantom.difficulty=0.8"])
    expected = {
        k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(PhantomConfig()).items() if k != "size"
    }
    got = OmegaConf.to_container(cfg.data.phantom)
    assert got == {**expected, "difficulty": 0.8}
    PhantomConfig(**got)  # and it builds


def test_phantom_seed_ranges_are_written_once() -> None:
    assert PHANTOM_SEED_START == {"train": 0, "val": 50_000, "test": 100_000}
    hits = []
    for path in (REPO / "src").rglob("*.py"):
        for line in path.read_text().splitlines():
            code = line.split("#")[0]
            if re.search(r"[=:]\s*\(?(50_?000|100_?000)\b", code):  # an assignment, default or dict entry
                hits.append((str(path.relative_to(REPO)), line.strip()))
    assert [f for f, _ in hits] == ["src/angionav/data/phantom/config.py"], hits
    assert "PHANTOM_SEED_START" in hits[0][1], hits
    from angionav.data.datamodule import PHANTOM_SEED_OFFSETS
    from angionav.demo import TEST_SEED
    from angionav.graph.dataset import PHANTOM_SEED_BASE
    from angionav.planning.case_generation import TEST_SEED_START

    assert PHANTOM_SEED_OFFSETS is PHANTOM_SEED_START and PHANTOM_SEED_BASE is PHANTOM_SEED_START
    assert TEST_SEED == TEST_SEED_START == PHANTOM_SEED_START["test"]


@pytest.mark.parametrize(
    "model, ablation, ok",
    [
        ("scarunet", "no_simam", True),
        ("scarunet", "[no_coordatt,no_se,no_aspp,no_aux]", True),
        ("scarunet", "dice_only", True),
        ("unet", "dice_only", True),
        ("unet", "no_simam", False),
        ("attention_unet", "no_aspp", False),
        ("transunet", "no_aux", False),
    ],
)
def test_ablations_are_checked_against_the_model(model: str, ablation: str, ok: bool) -> None:
    cfg = _compose("train", [f"model={model}", f"ablation={ablation}"])
    if ok:
        check_ablations(cfg)
        return
    with pytest.raises(ConfigError) as err:
        check_ablations(cfg)
    msg = str(err.value)
    assert f"model={model}" in msg and "its ablations: dice_only" in msg and "\n" not in msg
    if model == "unet":
        assert "ablation=no_simam does not apply" in msg and "no_se" not in msg.split("its ablations:")[1]


def test_scale_is_the_one_place_of_the_training_input_size() -> None:
    for data in ("phantom", "arcade", "cimat80"):
        assert (
            OmegaConf.to_container(OmegaConf.load(CONF / "data" / f"{data}.yaml"))["image_size"]
            == "${scale.image_size}"
        )
        assert _compose("train", [f"data={data}", "scale=paper"]).data.image_size == 512
    for path in CONF.rglob("*.yaml"):
        if path.parent.name in ("scale", "experiment"):
            continue
        text = path.read_text()
        assert not re.search(r"^\s*(image_size|img_size):\s*\d", text, re.MULTILINE), path
