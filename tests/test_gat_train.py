"""python train.py task=graph: config composition, feature groups, GCN variant, and a fast_dev_run fit."""

from __future__ import annotations

import pytest
import torch
from conftest import REPO
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

import angionav.config  # noqa: F401
from angionav.reasoning.datamodule import GraphDataModule
from angionav.train import run

TINY = [
    "data.num_samples.train=2",
    "data.num_samples.val=1",
    "data.batch_size=2",
    "model.hidden=8",
    "trainer.enable_progress_bar=false",
    "num_threads=1",
]


def cfg_for(tmp_path, overrides):
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        return compose(
            "train",
            overrides=["task=graph", *TINY, f"run_dir={tmp_path}", f"data.cache_root={tmp_path / 'cache'}", *overrides],
        )


def test_task_graph_composes_the_gat_on_phantom_graphs(tmp_path):
    cfg = cfg_for(tmp_path, [])
    assert cfg.model._target_ == "angionav.reasoning.gat.GATReasoner" and cfg.model.conv == "gat"
    assert cfg.model.negative_slope == 0.2 and cfg.data.source == "phantom"
    assert cfg.module._target_ == "angionav.reasoning.module.GraphReasoningModule"
    assert cfg.monitor == "val/transition_acc" and cfg.monitor_mode == "max"
    assert cfg.data.features == {"use_geometry": True, "use_patches": True}


@pytest.mark.parametrize("features,expected", [("no_patches", (True, False)), ("no_geometry", (False, True))])
def test_feature_groups_reach_the_datamodule(tmp_path, features, expected):
    cfg = cfg_for(tmp_path, [f"features={features}"])
    dm = instantiate(cfg.data)
    assert (dm.features["use_geometry"], dm.features["use_patches"]) == expected


def test_fast_dev_run_fits_the_gat(tmp_path):
    metrics = run(cfg_for(tmp_path, ["trainer.fast_dev_run=true", "features=no_patches"]))
    assert torch.isfinite(torch.tensor(metrics["val/loss"]))


def test_gcn_variant_composes_and_runs(tmp_path):
    cfg = cfg_for(tmp_path, ["model=gcn", "trainer.fast_dev_run=true", "features=no_patches"])
    assert cfg.model.conv == "gcn"
    metrics = run(cfg)
    assert torch.isfinite(torch.tensor(metrics["val/loss"]))


def test_phantom_graphs_are_labelled_and_keep_the_chosen_features(tmp_path):
    dm = GraphDataModule(
        cache_root=str(tmp_path),
        num_samples={"train": 1, "val": 1},
        seed=7,
        features={"use_geometry": True, "use_patches": False},
    )
    assert dm.patch_encoder == "none"
    dm.setup()
    data = dm.datasets["train"][0]
    assert data.name == "phantom_7"
    assert data.edge_y.shape == (data.edge_nodes.shape[0],) and data.transition_y.shape == (data.transitions.shape[0],)
    assert data.x.shape == (data.num_nodes, len(data.feature_names))
    assert not any(n.startswith("patch") for n in data.feature_names)
    assert set(data.node_y.tolist()) <= {0, 1, 2, 3}


def test_the_graph_training_loader_resumes_mid_epoch(tmp_path):
    """The graph task's training loader is the resumable one (order from seed and epoch, its place in the
    epoch in checkpoints, the datamodule's state included), batching PyG graphs."""
    from lightning.fabric.utilities.types import _Stateful
    from torch_geometric.data import Batch

    def module() -> GraphDataModule:
        dm = GraphDataModule(
            cache_root=str(tmp_path),
            num_samples={"train": 4, "val": 1},
            batch_size=2,
            features={"use_geometry": True, "use_patches": False},
        )
        dm.setup()
        return dm

    dm = module()
    loader = dm.train_dataloader()
    assert isinstance(loader, _Stateful) and not isinstance(dm.val_dataloader(), _Stateful)
    loader.sampler.set_epoch(2)
    whole = [b.name for b in loader]
    assert len(whole) == 2 and sorted(sum(whole, [])) == [f"phantom_{i}" for i in range(4)]
    it = iter(loader)
    first = next(it)
    assert isinstance(first, Batch) and first.num_graphs == 2
    resumed = module()
    resumed.load_state_dict(dm.state_dict())
    assert [b.name for b in resumed.train_dataloader()] == whole[1:]


def test_patch_only_features_without_patches_is_a_clear_error():
    from test_gat import tiny_data

    from angionav.reasoning.data import select_features

    with pytest.raises(ValueError, match="none of them patch embeddings"):
        select_features(tiny_data(), use_geometry=False, use_patches=True)
    kept = select_features(tiny_data(), use_geometry=True, use_patches=False)
    assert kept.x.shape == (6, 7) and kept.feature_names == [f"f{k}" for k in range(7)]


def test_trained_run_loads_and_scores_a_graph_the_planner_uses(tmp_path):
    """train -> load the run -> score a phantom graph -> plan with gat_transitions."""
    import numpy as np

    from angionav.data.phantom.generate import generate_phantom
    from angionav.planning import plan_route, score_graph
    from angionav.reasoning.loading import Reasoner

    run(cfg_for(tmp_path, ["trainer.max_epochs=1", "features=no_patches", "checkpoint_every_n_steps=1"]))
    rsn = Reasoner.from_run(tmp_path)
    assert not rsn.use_patches and rsn.use_geometry
    sample = generate_phantom(100000)
    graph = rsn.build_graph(sample.mask, sample.spacing, sample.image)
    assert graph.spacing == (1.0, 1.0)  # trained in pixel units, so scored in pixel units
    scores = score_graph(rsn.net, graph, rsn.featurize(graph, sample.image))
    assert scores.edge_prob.shape == (graph.num_edges,) and ((scores.edge_prob > 0) & (scores.edge_prob < 1)).all()
    assert scores.node_type_prob.shape == (graph.num_nodes, 4)
    np.testing.assert_allclose(scores.node_type_prob.sum(1), 1.0, rtol=1e-6)
    route = sample.routes[0]
    planned = plan_route(graph, route.path_rc[0], route.path_rc[-1], planner="gat_transitions", scores=scores)
    assert all(d["probability"] is not None for d in planned.decisions)


def test_a_run_on_segmentation_encoder_patches_plans_with_the_same_features(tmp_path):
    """data.patch_encoder=segmentation: the nodes' patches are embedded by a trained segmenter's encoder (the
    shipped 128 px phantom SCAR-UNet), cached, trained on, and rebuilt the same way when the run is loaded."""
    import numpy as np

    from angionav.data.phantom.generate import generate_phantom
    from angionav.errors import RunError
    from angionav.graph.dataset import VesselGraphDataset
    from angionav.reasoning.loading import Reasoner
    from angionav.segmentation.inference import Segmenter

    seg = str(REPO / "models" / "phantom_scarunet")
    over = ["trainer.max_epochs=1", "data.patch_encoder=segmentation", f"data.patch_weights={seg}"]
    run(cfg_for(tmp_path, over))
    rsn = Reasoner.from_run(tmp_path)
    assert rsn.use_patches and rsn.embedder.encoder_name == "segmentation"
    dataset = VesselGraphDataset(
        tmp_path / "cache", "phantom", "train", num_samples=2, patch_encoder="segmentation", patch_weights=seg
    )
    cached = dataset[0]
    context = Segmenter.from_run(seg).net.context_channels
    assert sum(n.startswith("patch") for n in cached.feature_names) == 3 * context  # 3 sizes x the context's width
    sample = generate_phantom(0)
    graph = rsn.build_graph(sample.mask, sample.spacing, sample.image)
    data = rsn.featurize(graph, sample.image)
    patches = [i for i, n in enumerate(cached.feature_names) if n.startswith("patch")]
    np.testing.assert_allclose(data.x[:, -len(patches) :].numpy(), cached.x[:, patches].numpy(), rtol=1e-5, atol=1e-5)
    none = VesselGraphDataset(tmp_path / "cache", "phantom", "train", num_samples=2, patch_encoder="none")
    assert none.cache_dir != dataset.cache_dir
    with pytest.raises(RunError, match="is incomplete .*checkpoint not found"):
        Reasoner.from_run(tmp_path, patch_weights=str(tmp_path / "no_such_segmenter"))
