"""graph_to_data layout and batching; the cached VesselGraphDataset (hash-named folders, corrupt-cache rebuild)."""

from __future__ import annotations

import pickle
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from torch_geometric.loader import DataLoader

from angionav.graph import NODE_FEATURE_NAMES, build_vessel_graph
from angionav.graph import dataset as D
from angionav.graph.dataset import VesselGraphDataset
from angionav.graph.graph_data import feature_columns, graph_to_data, patch_feature_names

ARCADE = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "arcade"
TINY = {"size": 128}


def cross_graph():
    m = np.zeros((96, 96), np.uint8)
    cv2.line(m, (48, 8), (48, 88), 1, 5)
    cv2.line(m, (8, 48), (88, 48), 1, 5)
    cv2.line(m, (70, 48), (70, 90), 1, 5)  # a second junction at (48, 70)
    return build_vessel_graph(m.astype(bool))


def test_graph_to_data_layout_and_feature_groups() -> None:
    g = cross_graph()
    patches = np.arange(g.num_nodes * 4, dtype=np.float32).reshape(g.num_nodes, 4)
    d = graph_to_data(g, patch_features=patches, patch_names=patch_feature_names((32, 64), 2), name="x")
    n, e = g.num_nodes, g.num_edges
    assert d.x.shape == (n, len(NODE_FEATURE_NAMES) + 4) and d.num_nodes == n
    assert d.feature_names[-4:] == ["patch32_0", "patch32_1", "patch64_0", "patch64_1"]
    assert feature_columns(d.feature_names, "patches") == list(range(len(NODE_FEATURE_NAMES), d.x.shape[1]))
    geo = feature_columns(d.feature_names, "geometry")
    assert [d.feature_names[i] for i in geo] == list(NODE_FEATURE_NAMES)
    np.testing.assert_array_equal(d.x[:, -4:].numpy(), patches)
    np.testing.assert_allclose(d.x[:, 1].numpy(), g.node_features["max_diameter"], rtol=1e-6)
    # Directed edge k and k + E are the two directions of undirected edge k.
    assert d.edge_index.shape == (2, 2 * e) and d.edge_attr.shape[0] == 2 * e
    np.testing.assert_array_equal(d.edge_index[:, :e].T.numpy(), g.edges)
    np.testing.assert_array_equal(d.edge_index[:, e:].numpy(), d.edge_index[[1, 0], :e].numpy())
    np.testing.assert_array_equal(d.edge_id.numpy(), np.r_[np.arange(e), np.arange(e)])
    assert d.num_groups == len(g.groups) == 2
    members = {(int(a), int(b)) for a, b in d.group_index.T}
    assert members == {(nd, gi) for gi, grp in enumerate(g.groups) for nd in grp.nodes}
    assert d.transitions.shape == (6 + 3, 3)
    with pytest.raises(ValueError, match="feature group"):
        feature_columns(d.feature_names, "colour")


def test_batched_indices_point_into_the_batch() -> None:
    a, b = graph_to_data(cross_graph()), graph_to_data(build_vessel_graph(np.pad(np.ones((5, 40), bool), 20)))
    batch = next(iter(DataLoader([b, a], batch_size=2)))
    nb, eb, gb = b.num_nodes, b.edge_nodes.shape[0], b.num_groups
    second = batch.transitions[len(b.transitions) :]
    np.testing.assert_array_equal(second.numpy(), a.transitions.numpy() + [gb, eb, eb])
    np.testing.assert_array_equal(batch.edge_nodes[eb:].numpy(), a.edge_nodes.numpy() + nb)
    np.testing.assert_array_equal(batch.edge_id[len(b.edge_id) :].numpy(), a.edge_id.numpy() + eb)
    np.testing.assert_array_equal(
        batch.group_index[:, b.group_index.shape[1] :].numpy(), a.group_index.numpy() + [[nb], [gb]]
    )


def test_phantom_cache_is_named_by_config_reused_and_split_by_seed(tmp_path: Path, monkeypatch) -> None:
    ds = VesselGraphDataset(
        tmp_path, "phantom", "train", num_samples=2, patch_encoder="none", workers=1, phantom_cfg=TINY
    )
    assert len(ds) == 2 and ds.cache_dir.parent == tmp_path and ds.cache_dir.name.startswith("phantom_train_")
    first = ds[0]
    assert first.name == "phantom_0" and ds[1].name == "phantom_1"
    assert first.edge_y.shape == (first.edge_nodes.shape[0],) and first.node_y.shape == (first.num_nodes,)
    assert first.transition_y.shape == (first.transitions.shape[0],)
    # The same arguments load the cache without rebuilding.
    monkeypatch.setattr(VesselGraphDataset, "process", lambda self: pytest.fail("cache was rebuilt"))
    again = VesselGraphDataset(
        tmp_path, "phantom", "train", num_samples=2, patch_encoder="none", workers=1, phantom_cfg=TINY
    )
    assert torch.equal(again[0].x, first.x)
    monkeypatch.undo()
    # A changed setting is a different folder.
    other = VesselGraphDataset(
        tmp_path,
        "phantom",
        "train",
        num_samples=2,
        patch_encoder="none",
        workers=1,
        phantom_cfg=TINY,
        graph_cfg={"min_spur_length": 4.0},
    )
    assert other.cache_dir != ds.cache_dir
    test = VesselGraphDataset(
        tmp_path, "phantom", "test", num_samples=1, patch_encoder="none", workers=1, phantom_cfg=TINY
    )
    assert test[0].name == "phantom_100000"


def test_corrupt_cache_is_rebuilt_with_a_warning(tmp_path: Path) -> None:
    kw = dict(num_samples=1, patch_encoder="none", workers=1, phantom_cfg=TINY)
    ds = VesselGraphDataset(tmp_path, "phantom", "val", **kw)
    reference = ds[0].x.clone()
    Path(ds.processed_paths[0]).write_bytes(b"not a torch file")
    with pytest.warns(UserWarning, match="unreadable"):
        rebuilt = VesselGraphDataset(tmp_path, "phantom", "val", **kw)
    assert torch.equal(rebuilt[0].x, reference) and rebuilt[0].name == "phantom_50000"


def test_pool_workers_send_graphs_as_plain_bytes(tmp_path: Path) -> None:
    # A tensor returned through the pool as it is holds a file descriptor open in the parent; thousands of graphs
    # exhausted the descriptor limit and hung the build. Workers send pickle bytes, which load to the same graph.
    ds = VesselGraphDataset(
        tmp_path, "phantom", "val", num_samples=1, patch_encoder="none", workers=1, phantom_cfg=TINY
    )
    sent = D.build_item_pickled(ds.jobs()[0])
    assert isinstance(sent, bytes)
    received = pickle.loads(sent)
    assert torch.equal(received.x, ds[0].x) and torch.equal(received.edge_index, ds[0].edge_index)


@pytest.mark.slow  # two spawned workers each import torch: ~30 s on a shared 2-core machine
def test_parallel_build_matches_serial_build(tmp_path: Path) -> None:
    kw = dict(num_samples=2, patch_encoder="none", phantom_cfg=TINY)
    serial = VesselGraphDataset(tmp_path / "a", "phantom", "train", workers=1, **kw)
    parallel = VesselGraphDataset(tmp_path / "b", "phantom", "train", workers=2, **kw)
    for i in range(2):
        assert torch.equal(serial[i].x, parallel[i].x) and torch.equal(serial[i].transition_y, parallel[i].transition_y)


def test_bad_arguments_say_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="source"):
        VesselGraphDataset(tmp_path, "cimat")
    with pytest.raises(ValueError, match="needs data_root"):
        VesselGraphDataset(tmp_path, "arcade")
    with pytest.raises(ValueError, match="unknown graph settings"):
        VesselGraphDataset(tmp_path, graph_cfg={"closing": 3})
    with pytest.raises(ValueError, match="never share seeds"):
        VesselGraphDataset(tmp_path, num_samples=10, seed=49_995)
    with pytest.raises(ValueError, match="needs patch_weights"):
        VesselGraphDataset(tmp_path, patch_encoder="segmentation")
    with pytest.raises(ValueError, match="patch_encoder 'vgg' unknown"):
        VesselGraphDataset(tmp_path, patch_encoder="vgg")
    assert D.cache_key({"a": 1}) != D.cache_key({"a": 2})


@pytest.mark.real_data
def test_arcade_dataset_labels_segments(tmp_path: Path) -> None:
    if not (ARCADE / "syntax" / "val").is_dir():
        pytest.skip(f"ARCADE data not found at {ARCADE} (../shared/data/arcade from the repo root)")
    ds = VesselGraphDataset(tmp_path, "arcade", "val", num_samples=2, patch_encoder="none", workers=1, data_root=ARCADE)
    assert len(ds) == 2 and ds[0].name.startswith("arcade_val_")
    d = ds[0]
    assert (d.edge_vessel >= 0).float().mean() > 0.9  # skeleton edges lie inside the segment polygons
    assert d.edge_y.float().mean() > 0.9 and d.transitions.shape[0] == d.transition_y.shape[0]


def test_cache_key_follows_the_arcade_root_and_the_bytes_of_patch_weights(tmp_path: Path, monkeypatch) -> None:
    """Other ARCADE data or other weights under the same file name rebuild; a renamed copy of the same weights
    reuses the cache (the key hashes the weights' content, not their name)."""
    built = []

    def fake_process(self):  # building real ARCADE graphs with a ResNet is not what is tested here
        built.append(self.cache_dir.name)
        self.save([graph_to_data(cross_graph())], self.processed_paths[0])

    monkeypatch.setattr(VesselGraphDataset, "process", fake_process)
    weights = tmp_path / "resnet18.pt"
    torch.save({"w": torch.zeros(3)}, weights)

    def make(root: Path = tmp_path / "arcade_a", patch_weights: Path = weights) -> VesselGraphDataset:
        return VesselGraphDataset(
            tmp_path / "cache",
            "arcade",
            "val",
            num_samples=1,
            patch_encoder="resnet18",
            data_root=root,
            workers=1,
            patch_weights=patch_weights,
        )

    first = make()
    assert make().cache_dir == first.cache_dir and len(built) == 1  # same inputs: reused
    assert make(root=tmp_path / "arcade_b").cache_dir != first.cache_dir and len(built) == 2
    torch.save({"w": torch.ones(3)}, weights)  # new weights, same file name
    new_weights = make()
    assert new_weights.cache_dir != first.cache_dir and len(built) == 3
    copy = tmp_path / "renamed.pt"
    copy.write_bytes(weights.read_bytes())
    assert make(patch_weights=copy).cache_dir == new_weights.cache_dir and len(built) == 3
    assert D.file_digest(copy) == D.file_digest(weights) != D.file_digest(tmp_path / "absent.pt")


def test_predicted_mask_graphs_are_the_pipelines_and_labelled_from_the_truth(tmp_path: Path) -> None:
    """masks="predicted": the graph plan.py plans on (the shipped 128 px phantom segmenter, gap edges on), labelled
    from the phantom's 3D truth; its cache is not the ground-truth one and follows the weights' bytes."""
    from angionav.data.phantom.generate import generate_phantom
    from angionav.graph.gaps import GapSettings, find_gap_bridges
    from angionav.graph.labels import label_phantom
    from angionav.pipeline import Pipeline
    from angionav.segmentation.inference import Segmenter

    run = Path(__file__).resolve().parents[1] / "models" / "phantom_scarunet"
    kw = dict(num_samples=1, seed=4001, patch_encoder="none", workers=1, phantom_cfg=TINY)
    truth = VesselGraphDataset(tmp_path, "phantom", "train", **kw)
    pred = VesselGraphDataset(tmp_path, "phantom", "train", masks="predicted", segmentation_run=run, **kw)
    assert pred.cache_dir != truth.cache_dir and pred[0].name == "phantom_4001_predicted"
    no_gaps = VesselGraphDataset(
        tmp_path, "phantom", "train", masks="predicted", segmentation_run=run, gaps={"enabled": False}, **kw
    )
    assert no_gaps.cache_dir != pred.cache_dir
    copy = tmp_path / "copy"
    copy.mkdir()
    for f in run.iterdir():
        (copy / f.name).write_bytes(f.read_bytes())
    assert VesselGraphDataset(
        tmp_path, "phantom", "train", masks="predicted", segmentation_run=copy, **kw
    ).cache_dir == (pred.cache_dir)  # the same weights under another name: the same cache

    sample = generate_phantom(4001, TINY)
    pipe = Pipeline(Segmenter.from_run(run), {}, planner="dijkstra", gaps={})
    data = pred[0]
    ends = data.edge_nodes[0].tolist()  # both ends of one edge: one mask piece, on the mask
    rc = data.pos[ends].numpy()
    result = pipe.plan(sample.image, rc[0, ::-1].tolist(), rc[1, ::-1].tolist())
    seg = Segmenter.from_run(run)
    probs = seg.predict_probs(sample.image)
    bridges = find_gap_bridges(probs >= seg.threshold, probs, GapSettings(), 1)
    assert result.gap_edges == len(bridges) > 0  # this phantom's predicted mask has breaks to bridge
    assert np.array_equal(result.graph.edges, data.edge_nodes.numpy())
    assert np.allclose(result.graph.node_rc, data.pos.numpy())
    labels = label_phantom(result.graph, sample)
    assert np.array_equal(labels.transition_label, data.transition_y.numpy())
    assert np.array_equal(labels.edge_valid, data.edge_y.numpy())
    with pytest.raises(ValueError, match="needs segmentation_run"):
        VesselGraphDataset(tmp_path, "phantom", "train", masks="predicted", **kw)
    with pytest.raises(ValueError, match="masks"):
        VesselGraphDataset(tmp_path, "phantom", "train", masks="segmented", **kw)


def test_datamodule_adds_predicted_mask_graphs_to_each_split(tmp_path: Path) -> None:
    from angionav.reasoning.datamodule import GraphDataModule

    run = str(Path(__file__).resolve().parents[1] / "models" / "phantom_scarunet")
    dm = GraphDataModule(
        cache_root=str(tmp_path),
        num_samples={"train": 2, "val": 1},
        features={"use_geometry": True, "use_patches": False},
        phantom=TINY,
        predicted_masks={"num_samples": {"train": 1, "val": 0}, "seed": 4001, "segmentation_run": run},
    )
    dm.setup()
    assert [d.name for d in dm.datasets["train"]] == ["phantom_0", "phantom_1", "phantom_4001_predicted"]
    assert [d.name for d in dm.datasets["val"]] == ["phantom_50000"]
