"""Lightning datamodule over the cached, labelled vessel-graph datasets (``graph.dataset.VesselGraphDataset``).

Phantom splits use disjoint seed ranges (train from 0, val from 50000, evaluation cases from 100000, never
trained on); ARCADE splits are its own train / val images. The ``features`` group keeps the geometric
node features and/or the patch embeddings in ``x``.
"""

from __future__ import annotations

from collections.abc import Mapping

from torch.utils.data import DataLoader
from torch_geometric.loader.dataloader import Collater

from angionav.data.datamodule import ResumableTrainingData, make_loader
from angionav.reasoning.data import select_features


class GraphDataModule(ResumableTrainingData):
    """Train / val loaders of labelled VesselData graphs (PyG batches).

    The training loader resumes mid-epoch as the segmentation one does (``angionav.data.datamodule``): its
    order is a function of the run's seed (the global torch seed ``seed_everything`` set) and the epoch, and
    its place in the epoch is in checkpoints; every loader has its own generator, so none draws the global
    random state that dropout draws from.

    Args:
        source: "phantom" or "arcade". cache_root: where the graph caches live. data_root: ARCADE root.
        num_samples: {"train": n, "val": n} graphs (ARCADE: the first n images of each split; None = all).
        seed: first phantom seed inside each split's seed range.
        graph: graph-construction settings (``graph.dataset.DEFAULT_GRAPH_CFG`` keys).
        patch_encoder: "resnet18", "segmentation" or "none"; patch_weights: local ResNet-18 weights (None: random,
            warned), or for "segmentation" the segmentation run or model folder whose trained encoder embeds them.
        features: {"use_geometry": bool, "use_patches": bool}.
        batch_size, num_workers: DataLoader settings; build_workers: processes that build a missing cache.
        phantom: PhantomConfig fields.
        predicted_masks: more graphs, of phantom masks a segmentation run predicts (``graph.dataset``,
            ``masks="predicted"``), added to each split: ``num_samples`` {"train": n, "val": n} (0: none),
            ``seed`` (first seed in each split's range; keep it clear of the seeds the segmenter trained on),
            ``segmentation_run``, ``gaps`` (``graph.gaps.GapSettings`` keys; empty: plan.py's defaults).
    """

    def __init__(
        self,
        source: str = "phantom",
        cache_root: str = "data/cache",
        data_root: str | None = None,
        num_samples: Mapping | None = None,
        seed: int = 0,
        graph: Mapping | None = None,
        patch_encoder: str = "resnet18",
        patch_weights: str | None = None,
        features: Mapping | None = None,
        batch_size: int = 8,
        num_workers: int = 0,
        build_workers: int = 1,
        phantom: Mapping | None = None,
        predicted_masks: Mapping | None = None,
    ) -> None:
        super().__init__()
        self.source, self.cache_root, self.data_root = source, cache_root, data_root
        self.num_samples = dict(num_samples or {"train": 64, "val": 16})
        self.seed, self.graph = int(seed), dict(graph or {})
        self.features = dict(features or {"use_geometry": True, "use_patches": True})
        self.patch_encoder = patch_encoder if self.features.get("use_patches", True) else "none"
        self.patch_weights, self.phantom = patch_weights, dict(phantom or {})
        self.batch_size, self.num_workers, self.build_workers = batch_size, num_workers, build_workers
        self.predicted = dict(predicted_masks or {})
        self.datasets: dict[str, list] = {}

    def _dataset(self, split: str, num_samples, seed: int, **masks):
        from angionav.graph.dataset import VesselGraphDataset

        return VesselGraphDataset(
            root=self.cache_root,
            source=self.source,
            split=split,
            num_samples=num_samples,
            seed=seed,
            graph_cfg=self.graph,
            patch_encoder=self.patch_encoder,
            data_root=self.data_root,
            workers=self.build_workers,
            phantom_cfg=self.phantom,
            patch_weights=self.patch_weights,
            **masks,
        )

    def _build(self, split: str) -> list:
        parts = [self._dataset(split, self.num_samples.get(split), self.seed)]
        extra = int(dict(self.predicted.get("num_samples") or {}).get(split) or 0)
        if extra > 0:
            parts.append(
                self._dataset(
                    split,
                    extra,
                    int(self.predicted.get("seed", 0)),
                    masks="predicted",
                    segmentation_run=self.predicted.get("segmentation_run"),
                    gaps=dict(self.predicted.get("gaps") or {}),
                )
            )
        use_geometry = bool(self.features.get("use_geometry", True))
        use_patches = bool(self.features.get("use_patches", True))
        return [select_features(d, use_geometry, use_patches) for ds in parts for d in ds]

    def setup(self, stage: str | None = None) -> None:
        for split in ("train", "val"):
            if split not in self.datasets:
                self.datasets[split] = self._build(split)

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        data = self.datasets[split]
        return make_loader(data, self.batch_size, shuffle, None, self.num_workers, collate_fn=Collater(data))

    def train_dataloader(self) -> DataLoader:
        return self.resumable(self._loader("train", shuffle=True))

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)
