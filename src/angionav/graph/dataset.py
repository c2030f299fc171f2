"""Cached vessel-graph datasets (PyG ``InMemoryDataset``) built from the phantom or from ARCADE.

Cache folder: ``<root>/<source>_<split>_<hash>``, the hash covering the graph-construction config, the
source arguments (ARCADE: the resolved ``data_root``), the *content* hash of ``patch_weights`` and
``CODE_VERSION``, so a changed setting, other data or other weights can never load a stale graph. Splits are by
image: phantom splits use disjoint seed ranges (test seeds start at 100000, never trained on); ARCADE
splits are its own image splits.

A graph is built on the image's ground-truth mask (``masks="ground_truth"``) or, for the phantom, on the mask a
segmentation run predicts (``masks="predicted"``), repaired by the pipeline's gap edges over its breaks
(``angionav.graph.gaps``) so that the graph is the one ``plan.py`` plans on; the labels still come from the
phantom's 3D truth, so spurious edges are labelled invalid and edge validity becomes something to learn. The
hash then also covers the segmentation weights' content, its threshold and the gap settings.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import pickle
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from torch_geometric.data import InMemoryDataset
from tqdm import tqdm

from angionav.graph.build import build_vessel_graph
from angionav.graph.graph_data import VesselData, graph_to_data, patch_feature_names
from angionav.graph.labels import label_arcade, label_phantom

CODE_VERSION = "graph-v6"
"""Bump when graph construction, features or labels change meaning: every cache is then rebuilt."""

SOURCES = ("phantom", "arcade")
SPLITS = ("train", "val", "test")
MASKS = ("ground_truth", "predicted")
PATCH_ENCODERS = ("resnet18", "segmentation", "none")
"""Node patch embeddings of a cached dataset: an ImageNet-style ResNet-18 (random unless local weights are given),
a trained segmentation network's encoder (``patch_weights``: its run or model folder), or none."""
from angionav.data.phantom.config import PHANTOM_SEED_START as PHANTOM_SEED_BASE  # noqa: E402

DEFAULT_GRAPH_CFG: dict[str, Any] = {
    "closing_shape": "disk",
    "closing_radius": 1,
    "min_spur_length": 10.0,
    "cluster_max_length": 12.0,
    "skeleton_peel_px": 0.0,
    "patch_sizes": [32, 64, 96],
    "encoder": "resnet18",
    "spacing": "pixels",
}
"""Keys of ``conf/graph/default.yaml``; ``spacing``: "pixels" (all lengths in px, comparable across sources)
or "sample" (mm where the source knows its pixel spacing: the phantom; ARCADE stays in px)."""


def graph_settings(graph_cfg: Mapping[str, Any] | None) -> dict[str, Any]:
    """Defaults completed by ``graph_cfg``; unknown keys other than ``code_version`` raise ValueError."""
    cfg = dict(DEFAULT_GRAPH_CFG)
    extra = set(graph_cfg or {}) - set(cfg) - {"code_version"}
    if extra:
        raise ValueError(f"unknown graph settings {sorted(extra)}; valid: {sorted(cfg)}")
    cfg.update(graph_cfg or {})
    if cfg["spacing"] not in ("pixels", "sample"):
        raise ValueError(f"graph spacing {cfg['spacing']!r} unknown; valid: ['pixels', 'sample']")
    return cfg


def build_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The ``build_vessel_graph`` keyword arguments in a graph config."""
    return {
        "closing_radius": int(cfg["closing_radius"]),
        "closing_shape": str(cfg["closing_shape"]),
        "min_spur_length": float(cfg["min_spur_length"]),
        "cluster_max_length": float(cfg["cluster_max_length"]),
        "skeleton_peel_px": float(cfg["skeleton_peel_px"]),
    }


def file_digest(path: str | Path) -> str:
    """sha256 of a file's bytes (what a cache key must follow: a renamed copy of the same weights is the same,
    new weights under the old name are not); ``missing:<path>`` when it does not exist."""
    path = Path(path)
    if not path.is_file():
        return f"missing:{path}"
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def cache_key(payload: Mapping[str, Any]) -> str:
    """12-hex-digit hash of a JSON-able mapping plus CODE_VERSION."""
    text = json.dumps({"payload": payload, "code_version": CODE_VERSION}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


_embedder = None  # one ((encoder, weights), PatchEmbedder) per worker process
_segmenter = None  # one (weights path, Segmenter) per worker process


def patch_embedder(encoder: str, patch_sizes, weights: str | Path | None):
    """The ``graph.patches.PatchEmbedder`` of a cached dataset's ``patch_encoder`` and ``patch_weights``:
    "resnet18" (``weights`` a local torchvision state dict, or None: a seeded random projection) or
    "segmentation" (``weights`` a segmentation run or shipped model folder: its network's ``encode``, pooled)."""
    from angionav.graph.patches import PatchEmbedder

    if encoder == "segmentation":
        from angionav.segmentation.inference import Segmenter

        if weights is None:
            raise ValueError("patch_encoder 'segmentation' needs patch_weights: a segmentation run or model folder")
        net = Segmenter.from_run(weights).net
        if not hasattr(net, "encode"):
            raise ValueError(f"patch_weights {weights}: its network ({type(net).__name__}) has no encode()")
        return PatchEmbedder("segmentation", tuple(patch_sizes), segmentation_encoder=net)
    return PatchEmbedder("resnet18", tuple(patch_sizes), weights_path=weights)


def patch_weights_digest(encoder: str, weights: str | None) -> str | None:
    """What a cache key holds of ``patch_weights``: the content hash of the ResNet-18 file, or of the segmentation
    run's weights (a renamed copy is the same, new weights under the old name are not)."""
    if weights is None or encoder == "none":
        return None
    if encoder == "segmentation":
        from angionav.runs import open_run

        return file_digest(open_run(weights, kind="segmentation", role="patch_weights").weights)
    return file_digest(weights)


def _embed(image: np.ndarray, node_rc: np.ndarray, cfg: Mapping[str, Any], encoder: str, weights) -> np.ndarray:
    global _embedder
    if _embedder is None or _embedder[0] != (encoder, weights):
        torch.set_num_threads(1)
        _embedder = ((encoder, weights), patch_embedder(encoder, cfg["patch_sizes"], weights))
    return _embedder[1].embed(image, node_rc)


def predicted_mask(
    image: np.ndarray, segmentation_run: str, gaps: Mapping[str, Any] | None, closing_radius: int
) -> np.ndarray:
    """The mask ``plan.py`` plans on for ``image``: the segmentation run's probabilities at its threshold, with
    the gap edges over the mask's breaks painted in (``graph.gaps.find_gap_bridges``; no point extensions, which
    depend on a query). ``image`` must already be on the segmenter's grid (its ``input_size``)."""
    global _segmenter
    from angionav.graph import gaps as G
    from angionav.segmentation.inference import Segmenter

    if _segmenter is None or _segmenter[0] != segmentation_run:
        _segmenter = (segmentation_run, Segmenter.from_run(segmentation_run))
    seg = _segmenter[1]
    if seg.input_size is not None and tuple(image.shape) != (seg.input_size, seg.input_size):
        raise ValueError(
            f"predicted-mask graphs need images on the segmenter's grid ({seg.input_size} px), got {image.shape}"
        )
    probs = seg.predict_probs(image)
    mask = probs >= seg.threshold
    settings = G.GapSettings.from_dict(gaps)
    if not settings.enabled:
        return mask
    bridges = G.find_gap_bridges(mask, probs, settings, closing_radius)
    return G.paint(mask, bridges, settings.paint_radius)[0]


def build_item(job: dict[str, Any]) -> VesselData:
    """One cached graph: load the image, build its graph, label it, embed its nodes (runs in workers)."""
    cfg = job["cfg"]
    if job["source"] == "phantom":
        from angionav.data.phantom.generate import generate_phantom

        sample = generate_phantom(job["seed"], job["phantom_cfg"])
        image, name = sample.image, f"phantom_{job['seed']}"
        spacing = sample.spacing if cfg["spacing"] == "sample" else (1.0, 1.0)
        mask = sample.mask
        if job.get("masks", "ground_truth") == "predicted":
            mask = predicted_mask(image, job["segmentation_run"], job["gaps"], int(cfg["closing_radius"]))
            name += "_predicted"
        graph = build_vessel_graph(mask, spacing, image=image, **build_kwargs(cfg))
        labels = label_phantom(graph, sample)
    else:
        from angionav.data.arcade import SYNTAX_NAMES, SYNTAX_PARENT, load_arcade_sample

        sample = load_arcade_sample(job["data_root"], job["arcade_split"], job["name"])
        image, name = sample.image, f"arcade_{job['arcade_split']}_{sample.name}"
        graph = build_vessel_graph(sample.mask, (1.0, 1.0), image=image, **build_kwargs(cfg))
        labels = label_arcade(graph, sample.segment_map, SYNTAX_NAMES, SYNTAX_PARENT)
    patches, names = None, None
    if job["patch_encoder"] != "none":
        patches = _embed(image, graph.node_rc, cfg, job["patch_encoder"], job["patch_weights"])
        names = patch_feature_names(cfg["patch_sizes"], patches.shape[1] // len(cfg["patch_sizes"]))
    return graph_to_data(graph, labels, patches, names, name=name)


def build_item_pickled(job: dict[str, Any]) -> bytes:
    """``build_item``, returned as plain pickle bytes (what the build pool's workers send back).

    A tensor sent back through a pool as it is travels as a shared-memory file descriptor that the parent holds
    open for as long as the tensor lives; a cache of a few thousand graphs then exhausts the parent's descriptor
    limit and the pool's result thread dies ("received 0 items of ancdata"), hanging the build. Bytes hold no
    descriptor.
    """
    return pickle.dumps(build_item(job), protocol=pickle.HIGHEST_PROTOCOL)


def _worker_init() -> None:
    torch.set_num_threads(1)


class VesselGraphDataset(InMemoryDataset):
    """Vessel graphs of one source and split, cached on disk (see module docstring).

    Args:
        root: cache root; the dataset lives in ``<root>/<source>_<split>_<hash>/processed``.
        source: "phantom" or "arcade".
        split: "train", "val" or "test".
        num_samples: phantom images to generate; for ARCADE the first ``num_samples`` images by number
            (None: all).
        seed: first phantom seed inside the split's seed range.
        graph_cfg: graph-construction settings (``DEFAULT_GRAPH_CFG`` keys).
        patch_encoder: one of ``PATCH_ENCODERS`` (None: ``graph_cfg["encoder"]``).
        data_root: ARCADE root (the folder holding ``syntax/``); required for ARCADE.
        workers: processes used to build the cache (1: in this process).
        phantom_cfg: ``generate_phantom`` config (dict).
        patch_weights: for "resnet18", a local ResNet-18 state dict (None: random, with a warning); for
            "segmentation", the segmentation run or model folder whose encoder embeds the patches.
        masks: "ground_truth", or "predicted" (phantom only): graphs of the masks ``segmentation_run`` predicts,
            with gap edges as the pipeline's (``gaps``: ``graph.gaps.GapSettings`` keys; None: its defaults,
            which are plan.py's).
        segmentation_run: segmentation run folder or shipped model (``masks="predicted"`` only).
    """

    def __init__(
        self,
        root: str | Path = "data/cache",
        source: str = "phantom",
        split: str = "train",
        num_samples: int | None = 100,
        seed: int = 0,
        graph_cfg: Mapping[str, Any] | None = None,
        patch_encoder: str | None = None,
        data_root: str | Path | None = None,
        workers: int = 2,
        phantom_cfg: Mapping[str, Any] | None = None,
        patch_weights: str | Path | None = None,
        masks: str = "ground_truth",
        segmentation_run: str | Path | None = None,
        gaps: Mapping[str, Any] | None = None,
    ) -> None:
        if source not in SOURCES:
            raise ValueError(f"source {source!r} unknown; valid: {list(SOURCES)}")
        if masks not in MASKS:
            raise ValueError(f"masks {masks!r} unknown; valid: {list(MASKS)}")
        if masks == "predicted" and source != "phantom":
            raise ValueError("masks='predicted' is built for the phantom only (its labels come from the 3D truth)")
        if masks == "predicted" and segmentation_run is None:
            raise ValueError("masks='predicted' needs segmentation_run (a segmentation run folder or shipped model)")
        if split not in SPLITS:
            raise ValueError(f"split {split!r} unknown; valid: {list(SPLITS)}")
        self.cfg = graph_settings(graph_cfg)
        encoder = self.cfg["encoder"] if patch_encoder is None else patch_encoder
        if encoder not in PATCH_ENCODERS:
            raise ValueError(f"patch_encoder {encoder!r} unknown; valid: {list(PATCH_ENCODERS)}")
        if encoder == "segmentation" and patch_weights is None:
            raise ValueError("patch_encoder 'segmentation' needs patch_weights: a segmentation run or model folder")
        if source == "arcade" and data_root is None:
            raise ValueError("source='arcade' needs data_root (the folder that holds syntax/)")
        if source == "phantom" and num_samples is None:
            raise ValueError("source='phantom' needs num_samples")
        if source == "phantom" and (seed < 0 or seed + num_samples > PHANTOM_SEED_BASE["val"]):
            raise ValueError("phantom seed + num_samples must stay below 50000 so splits never share seeds")
        self.source, self.split, self.workers = source, split, max(1, int(workers))
        self.num_samples, self.seed, self.patch_encoder = num_samples, int(seed), encoder
        self.data_root = None if data_root is None else str(data_root)
        self.phantom_cfg = dict(phantom_cfg or {})
        self.patch_weights = None if patch_weights is None else str(patch_weights)
        self.masks = masks
        self.segmentation_run = None if segmentation_run is None else str(segmentation_run)
        self.gaps = None
        predicted = {}
        if masks == "predicted":
            from dataclasses import asdict

            from angionav.graph.gaps import GapSettings
            from angionav.runs import open_run

            self.gaps = asdict(GapSettings.from_dict(gaps))
            run = open_run(self.segmentation_run, kind="segmentation", role="segmentation_run")
            predicted = {
                "masks": masks,
                "segmentation_weights": file_digest(run.weights),
                "threshold": OmegaConf.select(run.config, "module.threshold", default=0.5),
                "gaps": self.gaps,
            }
        key = cache_key(
            {
                **predicted,
                "graph_cfg": self.cfg,
                "source": source,
                "split": split,
                "num_samples": num_samples,
                "seed": self.seed if source == "phantom" else None,
                "patch_encoder": encoder,
                "phantom_cfg": self.phantom_cfg if source == "phantom" else None,
                "data_root": str(Path(self.data_root).resolve()) if source == "arcade" else None,
                "patch_weights": patch_weights_digest(encoder, self.patch_weights),
            }
        )
        self.cache_dir = Path(root) / f"{source}_{split}_{key}"
        super().__init__(str(self.cache_dir))
        try:
            self.load(self.processed_paths[0], data_cls=VesselData)
        except Exception as err:  # an unreadable cache: rebuild rather than fail
            warnings.warn(
                f"graph cache {self.processed_paths[0]} is unreadable ({type(err).__name__}: {err}); rebuilding it",
                stacklevel=2,
            )
            Path(self.processed_paths[0]).unlink(missing_ok=True)
            self.process()
            self.load(self.processed_paths[0], data_cls=VesselData)

    @property
    def raw_file_names(self) -> list[str]:
        return []

    @property
    def processed_file_names(self) -> list[str]:
        return ["graphs.pt"]

    def download(self) -> None:
        """Nothing to download: images are generated (phantom) or read from ``data_root`` (ARCADE)."""

    def jobs(self) -> list[dict[str, Any]]:
        """One build job per image of this split."""
        common = {
            "source": self.source,
            "cfg": self.cfg,
            "patch_encoder": self.patch_encoder,
            "patch_weights": self.patch_weights,
        }
        if self.source == "phantom":
            base = PHANTOM_SEED_BASE[self.split] + self.seed
            if self.masks == "predicted":
                common.update(masks=self.masks, segmentation_run=self.segmentation_run, gaps=self.gaps)
            return [{**common, "seed": base + i, "phantom_cfg": self.phantom_cfg} for i in range(self.num_samples)]
        from angionav.data.arcade import list_arcade_names

        names = sorted(list_arcade_names(self.data_root, self.split), key=lambda s: (len(s), s))
        names = names if self.num_samples is None else names[: self.num_samples]
        return [{**common, "name": n, "data_root": self.data_root, "arcade_split": self.split} for n in names]

    def process(self) -> None:
        jobs = self.jobs()
        desc = f"graphs {self.source}/{self.split}"
        if self.workers == 1 or len(jobs) <= 1:
            data_list = [build_item(j) for j in tqdm(jobs, desc=desc)]
        else:
            with mp.get_context("spawn").Pool(self.workers, initializer=_worker_init) as pool:
                items = tqdm(pool.imap(build_item_pickled, jobs), total=len(jobs), desc=desc)
                data_list = [pickle.loads(b) for b in items]
        self.save(data_list, self.processed_paths[0])
