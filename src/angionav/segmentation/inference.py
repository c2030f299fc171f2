"""Segmentation inference: a trained network with the threshold and input size of its run."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from angionav.errors import ConfigError, one_line
from angionav.runs import open_run
from angionav.symmetry import TTA_CHOICES, symmetric_mean


def resolve_device(device: str | None) -> torch.device:
    """ "auto" -> cuda when available else cpu; anything else is passed to ``torch.device``.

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
        tile_size: None: whole-image inference; else overlapping ``tile_size`` tiles blended with a Gaussian
            weight (``monai.inferers.sliding_window_inference``, mode "gaussian", as nnU-Net), for images
            larger than memory allows; a multiple of ``size_multiple``.
        tile_overlap: fraction of a tile shared with its neighbour.
        tta: test-time augmentation, a key of ``angionav.symmetry.TTA_CHOICES``: "none"; "flips" (the mean
            probability over the image and its left-right, up-down and both flips: 4 passes); "dihedral" (the eight
            symmetries of the square, quarter turns too: 8 passes). The training augmentation has all of them.
    """

    net: torch.nn.Module  # or an onnx_runtime.OnnxNet (called the same way)
    threshold: float = 0.5
    input_size: int | None = None
    size_multiple: int = 1
    device: torch.device = torch.device("cpu")
    run_id: str = ""
    tile_size: int | None = None
    tile_overlap: float = 0.25
    tta: str = "none"

    @classmethod
    def from_run(
        cls,
        path: str | Path,
        device: str | None = "cpu",
        threshold: float | None = None,
        tile_size: int | None = None,
        runtime: str = "torch",
        tta: str | None = "none",
    ) -> Segmenter:
        """Load from a segmentation run folder, its ``.ckpt`` or a shipped model folder (``angionav.runs``);
        ``threshold`` overrides the run's tau. ``runtime``: "torch", or "onnxruntime" (CPU only; the folder's
        ``model.onnx``, else exported once in memory: ``angionav.onnx_runtime``); ``tta``: see the class (None:
        "none"). Raises ``RunError`` for a reasoning run, ``ConfigError`` for an unknown runtime or tta."""
        from angionav.onnx_runtime import RUNTIMES, OnnxNet

        runtime = str(runtime or "torch")
        if runtime not in RUNTIMES:
            raise ConfigError(f"runtime={runtime}: use one of {', '.join(RUNTIMES)}")
        tta = str(tta or "none")
        if tta not in TTA_CHOICES:
            raise ConfigError(f"tta={tta}: use one of {', '.join(TTA_CHOICES)}")
        dev = resolve_device(device)
        if runtime == "onnxruntime" and dev.type != "cpu":
            raise ConfigError(f"runtime=onnxruntime runs on the CPU only (device={device}): use runtime=torch")
        run = open_run(path, kind="segmentation", role="segmentation_run")
        net, cfg = run.network(dev), run.config
        tau = threshold if threshold is not None else OmegaConf.select(cfg, "module.threshold", default=0.5)
        size = OmegaConf.select(cfg, "data.image_size", default=None)
        depth = int(getattr(net, "depth", 0) or OmegaConf.select(cfg, "model.depth", default=0) or 0)
        multiple = 2**depth
        if tile_size is not None and (int(tile_size) <= 0 or int(tile_size) % multiple):
            raise ConfigError(f"tile_size={tile_size} must be a positive multiple of {multiple} for this model")
        if runtime == "onnxruntime":
            net = OnnxNet.for_run(net, run.dir, run.weights, int(size or 512), multiple)
        return cls(
            net,
            float(tau),
            None if size is None else int(size),
            multiple,
            dev,
            run.id,
            None if tile_size is None else int(tile_size),
            tta=tta,
        )

    def _net_probs(self, x: torch.Tensor) -> torch.Tensor:
        out = self.net(x)
        return torch.sigmoid(out["main"] if isinstance(out, dict) else out)

    def _probs(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 1, H, W) image batch -> probabilities, averaged over the ``tta`` symmetries (of each tile, when tiled)."""
        return symmetric_mean(self._net_probs, x, self.tta)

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
        probs = sliding_window_inference(
            x,
            (tile_size, tile_size),
            sw_batch_size=4,
            predictor=self._probs,
            overlap=self.tile_overlap if overlap is None else overlap,
            mode="gaussian",
            padding_mode="constant",
        )
        return probs[0, 0].float().cpu().numpy()

    def predict_mask(self, image: np.ndarray) -> np.ndarray:
        """(h, w) float image -> (h, w) bool mask, prob >= threshold."""
        return self.predict_probs(image) >= self.threshold

    def probs_at_image_size(self, image: np.ndarray, input_size: int | None = None) -> np.ndarray:
        """(H, W) image at its own size -> (H, W) probabilities at that size: the image is brought to the model
        grid (``input_size``, else the training size, else its own size rounded to ``size_multiple``) and the
        probabilities are resized back (as the pipeline does)."""
        from angionav.data.resize import Resize, plan_resize

        resize = plan_resize(image.shape, input_size if input_size is not None else self.input_size, self.size_multiple)
        probs = self.predict_probs(resize.image_to_model(image))
        return Resize(resize.model_shape, resize.original_shape).image_to_model(probs)
