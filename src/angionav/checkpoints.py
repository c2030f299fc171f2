"""Trained models for the pipeline, rebuilt from a run directory's own saved config and checkpoint.

A run directory (see docs/design.md) holds ``.hydra/config.yaml`` (or ``config.yaml``) and
``checkpoints/best.ckpt``. Users may name the run directory or the ``.ckpt`` file inside it. The network
is rebuilt with ``hydra.utils.instantiate(cfg.model)``, never re-chosen here. Every failure is a
:class:`~angionav.errors.CheckpointError` with a one-line message.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from angionav.errors import CheckpointError, ConfigError, one_line


def resolve_device(device: str | None) -> torch.device:
    """"auto" -> cuda when available else cpu; anything else is passed to ``torch.device``.

    Raises:
        ConfigError: not a device name, or CUDA asked for where there is none.
    """
    if device in (None, "", "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except RuntimeError as exc:
        raise ConfigError(f"device: {one_line(exc)} (use cpu, cuda or auto)") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device={device} but no CUDA GPU is available here (use device=cpu or device=auto)")
    return dev


def find_run(path: str | Path) -> tuple[Path, Path, DictConfig]:
    """(run_dir, checkpoint file, saved config) of a run directory or of a ``.ckpt`` inside one.

    Raises:
        CheckpointError: the path, the checkpoint or the saved config is missing or unreadable.
    """
    p = Path(path)
    if not p.exists():
        raise CheckpointError(f"checkpoint not found: {p} (train one with train.py, or run python -m angionav.demo)")
    if p.is_dir():  # a run folder, or a shipped model folder (models/<name>/model.pt + config.yaml)
        run_dir, ckpt = p, next((c for c in (p / "model.pt", p / "checkpoints" / "best.ckpt",
                                             p / "checkpoints" / "last.ckpt") if c.is_file()), None)
        if ckpt is None:
            raise CheckpointError(f"run directory {p} has no model.pt, checkpoints/best.ckpt or checkpoints/last.ckpt")
    else:
        ckpt, run_dir = p, p.parent.parent if p.parent.name == "checkpoints" else p.parent
    cfg_file = next((c for c in (run_dir / ".hydra" / "config.yaml", run_dir / "config.yaml") if c.is_file()), None)
    if cfg_file is None:
        raise CheckpointError(f"no saved config (.hydra/config.yaml or config.yaml) in run directory {run_dir}")
    try:
        cfg = OmegaConf.load(cfg_file)
    except Exception as exc:  # yaml and omegaconf raise several types
        raise CheckpointError(f"saved config {cfg_file} is unreadable ({one_line(exc)})") from None
    return run_dir, ckpt, cfg


def load_network(path: str | Path, device: torch.device) -> tuple[torch.nn.Module, DictConfig, Path]:
    """Rebuild ``cfg.model`` of a run and load the trained weights (the Lightning module's ``net.`` entries).

    Returns:
        (network in eval mode on ``device``, the run's config, the checkpoint file).
    """
    from hydra.utils import instantiate

    run_dir, ckpt, cfg = find_run(path)
    if "model" not in cfg:
        raise CheckpointError(f"saved config of {run_dir} has no 'model' section")
    try:
        blob = torch.load(ckpt, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise CheckpointError(f"checkpoint {ckpt} is corrupt or not a PyTorch checkpoint ({one_line(exc)})") from None
    state = blob.get("state_dict", blob) if isinstance(blob, dict) else None
    if not isinstance(state, dict) or not state:
        raise CheckpointError(f"checkpoint {ckpt} holds no model weights (state_dict)")
    if any(k.startswith("net.") for k in state):
        state = {k[4:]: v for k, v in state.items() if k.startswith("net.")}
    try:
        net = instantiate(cfg.model)
    except Exception as exc:
        raise CheckpointError(f"cannot rebuild the model of {run_dir} from its config ({one_line(exc)})") from None
    try:
        net.load_state_dict(state)
    except RuntimeError as exc:
        raise CheckpointError(f"checkpoint {ckpt} does not fit the model in its config ({one_line(exc)})") from None
    return net.to(device).eval(), cfg, ckpt


@dataclass
class Segmenter:
    """A trained segmentation network with the threshold and input size it was trained with.

    Attributes:
        net: network returning logits (B, 1, h, w) or {"main", "aux"}.
        threshold: tau, mask = prob >= tau.
        input_size: square side of its training images (the model grid), or None to keep the image size.
        size_multiple: the network's size divisor (2**depth).
        tile_size: None: whole-image inference; else overlapping ``tile_size`` tiles blended with a Gaussian
            weight (``monai.inferers.sliding_window_inference``, mode "gaussian", as nnU-Net), for images
            larger than the memory allows; a multiple of ``size_multiple``.
        tile_overlap: fraction of a tile shared with its neighbour.
    """

    net: torch.nn.Module
    threshold: float = 0.5
    input_size: int | None = None
    size_multiple: int = 1
    device: torch.device = torch.device("cpu")
    tile_size: int | None = None
    tile_overlap: float = 0.25

    @classmethod
    def from_run(cls, path: str | Path, device: str | None = "cpu", threshold: float | None = None,
                 tile_size: int | None = None) -> Segmenter:
        """Load from a segmentation run directory, its checkpoint or a shipped model folder
        (``models/<name>``); ``threshold`` overrides the run's tau."""
        dev = resolve_device(device)
        net, cfg, _ = load_network(path, dev)
        tau = threshold if threshold is not None else OmegaConf.select(cfg, "module.threshold", default=0.5)
        size = OmegaConf.select(cfg, "data.image_size", default=None)
        depth = int(getattr(net, "depth", 0) or OmegaConf.select(cfg, "model.depth", default=0) or 0)
        multiple = 2**depth
        if tile_size is not None and (int(tile_size) <= 0 or int(tile_size) % multiple):
            raise ConfigError(f"tile_size={tile_size} must be a positive multiple of {multiple} for this model")
        return cls(net, float(tau), None if size is None else int(size), multiple, dev,
                   None if tile_size is None else int(tile_size))

    def _probs(self, x: torch.Tensor) -> torch.Tensor:
        out = self.net(x)
        return torch.sigmoid(out["main"] if isinstance(out, dict) else out)

    @torch.no_grad()
    def predict_probs(self, image: np.ndarray) -> np.ndarray:
        """(h, w) float image in [0, 1] -> (h, w) float32 vessel probabilities (whole image, or Gaussian-blended
        tiles when ``tile_size`` is set and the image is larger than one tile)."""
        if self.tile_size is not None and max(image.shape) > self.tile_size:
            return self.predict_tiled(image, self.tile_size)
        x = torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))[None, None].to(self.device)
        return self._probs(x)[0, 0].float().cpu().numpy()

    @torch.no_grad()
    def predict_tiled(self, image: np.ndarray, tile_size: int, overlap: float | None = None) -> np.ndarray:
        """(h, w) image -> probabilities from Gaussian-blended ``tile_size`` tiles, whatever the image size."""
        from monai.inferers import sliding_window_inference

        x = torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))[None, None].to(self.device)
        probs = sliding_window_inference(x, (tile_size, tile_size), sw_batch_size=4, predictor=self._probs,
                                         overlap=self.tile_overlap if overlap is None else overlap, mode="gaussian",
                                         padding_mode="constant")
        return probs[0, 0].float().cpu().numpy()

    def predict_mask(self, image: np.ndarray) -> np.ndarray:
        """(h, w) float image -> (h, w) bool mask, prob >= threshold."""
        return self.predict_probs(image) >= self.threshold

    def probs_at_image_size(self, image: np.ndarray, input_size: int | None = None) -> np.ndarray:
        """(H, W) image at its own size -> (H, W) probabilities at that size: the image is brought to the model
        grid (``input_size``, else the training size, else its own size rounded to ``size_multiple``) and the
        probabilities are resized back (as the pipeline does)."""
        from angionav.data.resize import Resize, plan_resize

        resize = plan_resize(image.shape, input_size if input_size is not None else self.input_size,
                             self.size_multiple)
        probs = self.predict_probs(resize.image_to_model(image))
        return Resize(resize.model_shape, resize.original_shape).image_to_model(probs)


@dataclass
class Reasoner:
    """A trained graph reasoner (GAT) with the graph settings and features of its training run.

    Attributes:
        trained: ``angionav.reasoning.loading.TrainedReasoner`` (network, feature groups, patch embedder).
        graph_cfg: the run's graph settings (``angionav.graph.dataset.DEFAULT_GRAPH_CFG`` keys); graphs the
            pipeline builds for this model must be built the same way.
    """

    trained: object
    graph_cfg: dict

    @classmethod
    def from_run(cls, path: str | Path, device: str | None = "cpu", patch_weights: str | Path | None = None) -> Reasoner:
        """Load from a reasoning run directory or its ``.ckpt``; ``patch_weights``: local ResNet-18 weights."""
        from angionav.reasoning.loading import TrainedReasoner

        run_dir, ckpt, cfg = find_run(path)
        dev = resolve_device(device)
        try:
            trained = TrainedReasoner.from_run(ckpt, patch_weights=patch_weights, map_location=str(dev))
        except FileNotFoundError as exc:
            raise CheckpointError(f"reasoning run {run_dir} is incomplete ({one_line(exc)})") from None
        except RuntimeError as exc:  # load_state_dict and torch.load report shape and format problems so
            raise CheckpointError(f"checkpoint {ckpt} does not fit the model in its config or is corrupt "
                                  f"({one_line(exc)})") from None
        except Exception as exc:  # unpickling a damaged file raises many types
            raise CheckpointError(f"checkpoint {ckpt} is corrupt or not a PyTorch checkpoint ({one_line(exc)})") \
                from None
        trained.net.to(dev)
        node = OmegaConf.select(cfg, "data.graph", default=None)
        graph_cfg = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else {}
        return cls(trained, dict(graph_cfg))

    def graph_data(self, graph, image: np.ndarray):
        """The model input (VesselData) of ``graph``; patch embeddings are cut from ``image`` (h, w)."""
        return self.trained.featurize(graph, image)

    def score(self, graph, data):
        """``angionav.planning.GraphScores`` of ``graph`` from the model."""
        from angionav.planning import score_graph

        device = next(self.trained.net.parameters()).device
        return score_graph(self.trained.net, graph, data.to(device))
