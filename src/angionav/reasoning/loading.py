"""A trained reasoner rebuilt from its run directory, with the feature pipeline it was trained on."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from angionav.reasoning.data import select_features


@dataclass
class TrainedReasoner:
    """A GATReasoner and how to turn a VesselGraph into its input.

    Attributes:
        net: the reasoner (eval mode). use_geometry, use_patches: the run's feature groups.
        patch_sizes: patch sides (px) of the embedder; embedder: a graph.patches.PatchEmbedder or None.
    """

    net: torch.nn.Module
    use_geometry: bool = True
    use_patches: bool = False
    patch_sizes: tuple[int, ...] = (32, 64, 96)
    embedder: object | None = None

    def featurize(self, graph, image: np.ndarray | None = None):
        """VesselData of ``graph`` with the run's feature columns (patch embeddings need ``image``)."""
        from angionav.graph.graph_data import graph_to_data, patch_feature_names

        patches = names = None
        if self.use_patches:
            if image is None or self.embedder is None:
                raise ValueError("this reasoner uses patch embeddings: pass the image (and build it with patches)")
            patches = self.embedder.embed(image, graph.node_rc)
            names = patch_feature_names(self.patch_sizes, patches.shape[1] // len(self.patch_sizes))
        return select_features(graph_to_data(graph, patch_features=patches, patch_names=names),
                               self.use_geometry, self.use_patches)

    @classmethod
    def from_run(cls, run: str | Path, patch_weights: str | Path | None = None,
                 map_location: str = "cpu") -> "TrainedReasoner":
        """Rebuild from ``<run>/.hydra/config.yaml`` (or ``<run>/config.yaml``) and ``checkpoints/best.ckpt``;
        ``run`` may also be a .ckpt inside such a directory.

        Raises:
            FileNotFoundError: no config or no checkpoint, naming the paths looked at.
        """
        from hydra.utils import instantiate
        from omegaconf import OmegaConf

        run = Path(run)
        ckpt = run if run.suffix == ".ckpt" else run / "checkpoints" / "best.ckpt"
        root = ckpt.parent.parent if run.suffix == ".ckpt" else run
        configs = [root / ".hydra" / "config.yaml", root / "config.yaml"]
        config = next((c for c in configs if c.exists()), None)
        if config is None or not ckpt.exists():
            raise FileNotFoundError(f"reasoning run incomplete: need one of {[str(c) for c in configs]} and {ckpt}")
        cfg = OmegaConf.load(config)
        net = instantiate(cfg.model)
        state = torch.load(ckpt, map_location=map_location, weights_only=False)["state_dict"]
        net.load_state_dict({k[len("net."):]: v for k, v in state.items() if k.startswith("net.")})
        net.eval()
        features = OmegaConf.to_container(cfg.get("features") or {}, resolve=False)
        use_patches = bool(features.get("use_patches", True)) and cfg.data.get("patch_encoder", "none") != "none"
        graph_cfg = OmegaConf.to_container(cfg.data.get("graph") or {}, resolve=False)
        sizes = tuple(graph_cfg.get("patch_sizes", (32, 64, 96)))
        embedder = None
        if use_patches:
            from angionav.graph.patches import PatchEmbedder

            embedder = PatchEmbedder("resnet18", sizes, weights_path=patch_weights or cfg.data.get("patch_weights"))
        return cls(net=net, use_geometry=bool(features.get("use_geometry", True)), use_patches=use_patches,
                   patch_sizes=sizes, embedder=embedder)
