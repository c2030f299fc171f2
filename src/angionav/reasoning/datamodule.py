"""Lightning datamodule of labelled vessel graphs (phantom 3D truth or ARCADE SYNTAX labels) for the reasoner.

Graphs are built from ground-truth masks with ``build_vessel_graph`` and labelled with ``label_phantom`` /
``label_arcade``. Phantom seeds: train from ``seeds.train``, val from ``seeds.val``; both must stay below
``planning.case_generation.TEST_SEED_START`` so evaluation images are never trained on.
"""
from __future__ import annotations

import warnings
from collections.abc import Mapping

import lightning as L
from torch_geometric.loader import DataLoader

from angionav.reasoning.data import ReasoningData, from_vessel_graph, select_features

TEST_SEED_START = 100000  # same value as planning.case_generation (reasoning does not import planning)


def phantom_graph(seed: int, phantom: Mapping | None = None, graph: Mapping | None = None) -> ReasoningData:
    """Labelled ReasoningData of phantom ``seed`` (ground-truth mask, image intensities in the features)."""
    from angionav.data.phantom.generate import generate_phantom
    from angionav.graph import build_vessel_graph
    from angionav.graph.labels import label_phantom

    s = generate_phantom(int(seed), dict(phantom or {}))
    g = build_vessel_graph(s.mask, s.spacing, image=s.image, **dict(graph or {}))
    return from_vessel_graph(g, label_phantom(g, s))


def arcade_graph(root, split: str, name: str, graph: Mapping | None = None) -> ReasoningData:
    """Labelled ReasoningData of one ARCADE image (mask = union of the segment polygons)."""
    from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT, load_arcade_sample
    from angionav.graph import build_vessel_graph
    from angionav.graph.labels import label_arcade

    s = load_arcade_sample(root, split, name)
    g = build_vessel_graph(s.mask, image=s.image, **dict(graph or {}))
    return from_vessel_graph(g, label_arcade(g, s.segment_map, SYNTAX_NAMES, SYNTAX_PARENT))


class GraphDataModule(L.LightningDataModule):
    """Train / val graph loaders.

    Args:
        source: "phantom" or "arcade". root: ARCADE root (``<root>/syntax/<split>``), unused for the phantom.
        num_samples: {"train": n, "val": n} graphs (ARCADE: the first n images of the train / val split).
        seeds: {"train": first seed, "val": first seed} for the phantom.
        batch_size, num_workers: DataLoader settings.
        features: {"use_geometry": bool, "use_patches": bool}, the feature groups kept in ``x``.
        graph: keyword arguments of ``build_vessel_graph``. phantom: PhantomConfig fields.
    """

    def __init__(self, source: str = "phantom", root: str | None = None, num_samples: Mapping | None = None,
                 seeds: Mapping | None = None, batch_size: int = 8, num_workers: int = 0,
                 features: Mapping | None = None, graph: Mapping | None = None, phantom: Mapping | None = None) -> None:
        super().__init__()
        if source not in ("phantom", "arcade"):
            raise ValueError(f"unknown graph source '{source}'; valid sources: phantom, arcade")
        if source == "arcade" and root is None:
            raise ValueError("the ARCADE graph source needs root= (the folder holding syntax/)")
        self.source, self.root = source, root
        self.num_samples = dict(num_samples or {"train": 64, "val": 16})
        self.seeds = dict(seeds or {"train": 0, "val": 50000})
        for split in ("train", "val"):
            last = self.seeds[split] + self.num_samples[split]
            if source == "phantom" and last > TEST_SEED_START:
                raise ValueError(f"{split} seeds {self.seeds[split]}..{last - 1} reach the evaluation seeds "
                                 f"(>= {TEST_SEED_START})")
        self.batch_size, self.num_workers = batch_size, num_workers
        self.features = dict(features or {"use_geometry": True, "use_patches": True})
        self.graph, self.phantom = dict(graph or {}), dict(phantom or {})
        self.datasets: dict[str, list[ReasoningData]] = {}

    def _build(self, split: str) -> list[ReasoningData]:
        n = int(self.num_samples[split])
        if self.source == "phantom":
            items = [phantom_graph(self.seeds[split] + k, self.phantom, self.graph) for k in range(n)]
        else:
            from angionav.data.arcade import list_arcade_names

            items = [arcade_graph(self.root, split, name, self.graph) for name in list_arcade_names(self.root, split)[:n]]
        use_geometry = bool(self.features.get("use_geometry", True))
        use_patches = bool(self.features.get("use_patches", True))
        has_patches = any(name.startswith("patch") for d in items for name in d.feature_names)
        if use_patches and not has_patches:
            if not use_geometry:
                raise ValueError("features keep only patch embeddings, but these graphs carry none")
            warnings.warn("no patch embeddings in these graphs: training on the geometric node features only",
                          stacklevel=2)
            use_patches = False
        return [select_features(d, use_geometry, use_patches) for d in items]

    def setup(self, stage: str | None = None) -> None:
        for split in ("train", "val"):
            if split not in self.datasets:
                self.datasets[split] = self._build(split)

    def train_dataloader(self) -> DataLoader:
        return DataLoader(self.datasets["train"], batch_size=self.batch_size, shuffle=True,
                          num_workers=self.num_workers)

    def val_dataloader(self) -> DataLoader:
        return DataLoader(self.datasets["val"], batch_size=self.batch_size, num_workers=self.num_workers)
