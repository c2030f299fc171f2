"""A trained reasoner rebuilt from its run, with the graph settings and feature pipeline it was trained on."""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from angionav.errors import RunError, one_line
from angionav.reasoning.data import select_features
from angionav.runs import open_run

RANKER_FILE = "route_ranker.json"
"""File name of a reasoning model's route ranker (``planning.ranking``), beside its weights."""
VERIFIER_FILE = "route_verifier.pt"
"""File name of a reasoning model's route verifier (``planning.verifier``), beside its weights."""
CALIBRATION_FILE = "route_verifier_calibration.json"
"""File name of the verifier's fitted temperature (``ranking_data --calibrate``), beside it; without it 1."""
PLANNING_GRAPH_FILE = "planning_graph.json"
"""Graph settings a reasoning model plans on, over those it was trained with (chosen on validation after
training, e.g. ``{"graph": {"skeleton_peel_px": 1.0}}``); plan.py's and evaluate.py's ``graph.*`` still win."""


@dataclass
class Reasoner:
    """A GATReasoner and how to turn a VesselGraph into its input.

    Attributes:
        net: the reasoner (eval mode). use_geometry, use_patches: the run's feature groups.
        patch_sizes: patch sides (px) of the embedder; embedder: a graph.patches.PatchEmbedder or None.
        graph_cfg: the graph-construction settings its training graphs were built with
            (``graph.dataset.DEFAULT_GRAPH_CFG`` keys), updated by the ``planning_graph.json`` beside it (settings
            chosen for planning after training); graphs built for this model are built so.
        run_id: ``angionav.runs.Run.id`` of the model (provenance), or "" when built in code.
        ranker: the ``planning.ranking.RouteRanker`` fitted to this model's scores (``route_ranker.json`` in the
            run or model folder, used by the ``gat_ranked`` planner), or None.
        verifier: the ``planning.verifier.RouteVerifier`` fitted to this model's scores (``route_verifier.pt``
            beside it, used by the ``gat_verified`` planner), or None.
    """

    net: torch.nn.Module
    use_geometry: bool = True
    use_patches: bool = False
    patch_sizes: tuple[int, ...] = (32, 64, 96)
    embedder: object | None = None
    graph_cfg: dict = field(default_factory=dict)
    run_id: str = ""
    ranker: object | None = None
    verifier: object | None = None

    @property
    def device(self) -> torch.device:
        return next(self.net.parameters()).device

    def build_graph(self, mask: np.ndarray, spacing: tuple[float, float], image: np.ndarray | None = None):
        """VesselGraph built as the training graphs were (same closing, pruning, clusters and length units:
        ``spacing`` is replaced by (1, 1) when the run measured in pixels)."""
        from angionav.graph import build_vessel_graph
        from angionav.graph.dataset import build_kwargs, graph_settings

        cfg = graph_settings(self.graph_cfg)
        used = spacing if cfg["spacing"] == "sample" else (1.0, 1.0)
        return build_vessel_graph(mask, used, image=image, **build_kwargs(cfg))

    def featurize(self, graph, image: np.ndarray | None = None):
        """VesselData of ``graph`` with the run's feature columns (patch embeddings need ``image``)."""
        from angionav.graph.graph_data import graph_to_data, patch_feature_names

        patches = names = None
        if self.use_patches:
            if image is None or self.embedder is None:
                raise ValueError("this reasoner uses patch embeddings: pass the image (and build it with patches)")
            patches = self.embedder.embed(image, graph.node_rc)
            names = patch_feature_names(self.patch_sizes, patches.shape[1] // len(self.patch_sizes))
        return select_features(
            graph_to_data(graph, patch_features=patches, patch_names=names), self.use_geometry, self.use_patches
        ).to(self.device)

    graph_data = featurize

    @classmethod
    def from_run(
        cls,
        path: str | Path,
        device: str | None = "cpu",
        patch_weights: str | Path | None = None,
        choosers: bool = True,
    ) -> Reasoner:
        """Rebuild from a reasoning run folder, its ``.ckpt`` or a shipped model folder (``angionav.runs``).

        ``patch_weights``: the patch embedder's weights (default: the run's own): local ResNet-18 weights, or for a
        run trained with ``data.patch_encoder=segmentation`` the segmentation run or model folder it names.
        ``choosers``: also load the route ranker and verifier beside the weights (False when fitting new ones:
        a file left by an older version is then not read).
        Raises:
            angionav.errors.RunError: missing, unreadable, non-finite or non-reasoning run (one line).
        """
        from angionav.segmentation.inference import resolve_device

        run = open_run(path, kind="reasoning", role="reasoning_run")
        cfg, dev = run.config, resolve_device(device)
        net = run.network(dev)
        features = dict(OmegaConf.to_container(cfg.features, resolve=True)) if cfg.get("features") else {}
        use_patches = bool(features.get("use_patches", True)) and cfg.data.get("patch_encoder", "none") != "none"
        graph_cfg = dict(OmegaConf.to_container(cfg.data.graph, resolve=True)) if cfg.data.get("graph") else {}
        sizes = tuple(graph_cfg.get("patch_sizes", (32, 64, 96)))
        embedder = None
        if use_patches:
            from angionav.graph.dataset import patch_embedder

            encoder = str(cfg.data.get("patch_encoder", "resnet18"))
            try:
                embedder = patch_embedder(encoder, sizes, patch_weights or cfg.data.get("patch_weights"))
            except (FileNotFoundError, ValueError, RunError) as exc:
                raise RunError(f"reasoning run {run.dir} is incomplete ({one_line(exc)})") from None
        ranker = None
        ranker_path = Path(run.dir) / RANKER_FILE
        if choosers and ranker_path.is_file():
            from angionav.planning.ranking import RouteRanker

            try:
                ranker = RouteRanker.load(ranker_path)
            except (OSError, ValueError, KeyError) as exc:
                raise RunError(f"reasoning run {run.dir} has an unreadable {RANKER_FILE} ({one_line(exc)})") from None
        verifier = None
        verifier_path = Path(run.dir) / VERIFIER_FILE
        if choosers and verifier_path.is_file():
            from angionav.planning.verifier import RouteVerifier

            try:
                verifier = RouteVerifier.load(verifier_path)
            except (OSError, ValueError, KeyError, RuntimeError, pickle.UnpicklingError) as exc:
                raise RunError(f"reasoning run {run.dir} has an unreadable {VERIFIER_FILE} ({one_line(exc)})") from None
            calibration = Path(run.dir) / CALIBRATION_FILE
            if calibration.is_file():
                try:
                    verifier.temperature = float(json.loads(calibration.read_text())["temperature"])
                    if not verifier.temperature > 0:
                        raise ValueError(f"temperature {verifier.temperature} is not positive")
                except (OSError, ValueError, KeyError, TypeError) as exc:
                    raise RunError(
                        f"reasoning run {run.dir} has an unreadable {CALIBRATION_FILE} ({one_line(exc)})"
                    ) from None
        planning_graph = Path(run.dir) / PLANNING_GRAPH_FILE
        if planning_graph.is_file():
            from angionav.graph.dataset import build_kwargs, graph_settings

            try:
                chosen = dict(json.loads(planning_graph.read_text())["graph"])
                build_kwargs(graph_settings({**graph_cfg, **chosen}))  # unknown keys, bad values: refused
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise RunError(
                    f"reasoning run {run.dir} has an unreadable {PLANNING_GRAPH_FILE} ({one_line(exc)})"
                ) from None
            graph_cfg.update(chosen)
        return cls(
            net=net,
            use_geometry=bool(features.get("use_geometry", True)),
            use_patches=use_patches,
            patch_sizes=sizes,
            embedder=embedder,
            graph_cfg=graph_cfg,
            run_id=run.id,
            ranker=ranker,
            verifier=verifier,
        )
