"""Segmentation inference: a trained network with the threshold and input size of its run."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from angionav.errors import ConfigError, one_line
from angionav.runs import open_run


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


@dataclass
class Segmenter:
    """A trained segmentation network with the threshold and input size it was trained with.

    Attributes:
        net: network returning logits (B, 1, h, w) or {"main", "aux"}.
        threshold: tau, mask = prob >= tau.
        input_size: square side of its training images (the model grid), or None to keep the image size.
        size_multiple: the network's size divisor (2**depth).
        run_id: ``angionav.runs.Run.id`` of the model (provenance), or "" when built in code.
    """

    net: torch.nn.Module
    threshold: float = 0.5
    input_size: int | None = None
    size_multiple: int = 1
    device: torch.device = torch.device("cpu")
    run_id: str = ""

    @classmethod
    def from_run(cls, path: str | Path, device: str | None = "cpu", threshold: float | None = None) -> Segmenter:
        """Load from a segmentation run folder, its ``.ckpt`` or a shipped model folder (``angionav.runs``);
        ``threshold`` overrides the run's tau. Raises ``RunError`` for a reasoning run."""
        dev = resolve_device(device)
        run = open_run(path, kind="segmentation", role="segmentation_run")
        net, cfg = run.network(dev), run.config
        tau = threshold if threshold is not None else OmegaConf.select(cfg, "module.threshold", default=0.5)
        size = OmegaConf.select(cfg, "data.image_size", default=None)
        depth = int(getattr(net, "depth", 0) or OmegaConf.select(cfg, "model.depth", default=0) or 0)
        return cls(net, float(tau), None if size is None else int(size), 2**depth, dev, run.id)

    @torch.no_grad()
    def predict_probs(self, image: np.ndarray) -> np.ndarray:
        """(h, w) float image in [0, 1] -> (h, w) float32 vessel probabilities."""
        x = torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))[None, None].to(self.device)
        out = self.net(x)
        logits = out["main"] if isinstance(out, dict) else out
        return torch.sigmoid(logits)[0, 0].float().cpu().numpy()

    def predict_mask(self, image: np.ndarray) -> np.ndarray:
        """(h, w) float image -> (h, w) bool mask, prob >= threshold."""
        return self.predict_probs(image) >= self.threshold
